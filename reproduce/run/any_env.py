"""Any PettingZoo ``ParallelEnv`` as the vector env the training loop steps
(``reproduce/run/loop.py``): one world, arrays in and out.

``MODULE:FACTORY`` names the env (``mpe2.simple_spread_v3:parallel_env``); ``FACTORY(**kwargs)``
must return a ``ParallelEnv``. MODULE is imported with the current folder on the path (as
``python -m`` does), so an env of one's own in the working folder works too.

The learner acts with a Gumbel-softmax sample of each agent's logits (as PARL's MADDPG),
which drives ``Box(0, 1, (n,))`` actions (the sample itself) and ``Discrete(n)`` ones (its
argmax); what else is refused is in ``action_kind``, ``obs_size``, ``ParallelVectorEnv``
and REPRODUCIBILITY.md ("Any PettingZoo env").

Seeding: every episode resets the env with a seed drawn from ``rng`` (a numpy
``Generator``), so the run's checkpoint, which saves ``rng``'s state, resumes the env
exactly (``RunState.checkpoint``).
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from typing import Any

import numpy as np
from gymnasium import spaces

SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


def load_factory(spec: str):
    """The callable ``FACTORY`` of ``MODULE:FACTORY``; ``ValueError`` naming what is wrong."""
    if not isinstance(spec, str) or not SPEC.match(spec):
        raise ValueError(f"--env must look like MODULE:FACTORY (e.g. "
                         f"mpe2.simple_spread_v3:parallel_env), got {spec!r}")  # fmt: skip
    module, name = spec.split(":")
    if os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())
    try:
        mod = importlib.import_module(module)
    except ImportError as err:
        raise ValueError(f"--env {spec}: cannot import {module!r} ({err})") from None
    factory = getattr(mod, name, None)
    if not callable(factory):
        raise ValueError(f"--env {spec}: {module} has no callable {name!r}")
    return factory


def _describe(space) -> str:
    """The space as gymnasium prints it (``Box(-1.0, 1.0, (2,), float32)``), with its class
    name in front where its own repr lacks it."""
    text, kind = repr(space), type(space).__name__
    return text if text.startswith(kind) else f"{kind} {text}"


def action_kind(space) -> tuple[str, int]:
    """(``box`` or ``discrete``, action size) of a supported action space; else ValueError."""
    if isinstance(space, spaces.Discrete):
        return "discrete", int(space.n)
    if (
        isinstance(space, spaces.Box)
        and len(space.shape) == 1
        and np.all(space.low == 0)
        and np.all(space.high == 1)
    ):
        return "box", int(space.shape[0])
    raise ValueError(
        f"action space {_describe(space)} is not supported: the learner acts with a "
        "Gumbel-softmax sample, which drives Box(0.0, 1.0, (n,)) (the sample itself) or "
        "Discrete(n) (its argmax)"
    )


def obs_size(space) -> int:
    if isinstance(space, spaces.Box):
        return int(np.prod(space.shape))
    raise ValueError(f"observation space {_describe(space)} is not supported: only Box (flattened)")


class ParallelVectorEnv:
    """A PettingZoo ``ParallelEnv`` with ``paper_env.VectorEnv``'s interface (``n_worlds``
    = 1): ``reset() -> [obs [1, obs_dim_i]]``, ``step(actions [1, A, act_dim] or a list of
    [1, act_dim_i]) -> obs, rewards [1, A], terminated, truncated [1, A], infos``."""

    n_worlds = 1

    def __init__(
        self,
        spec: str,
        kwargs: dict[str, Any] | None = None,
        seed: Any = None,
        max_cycles: int | None = None,
    ) -> None:
        factory = load_factory(spec)
        try:
            self.env = factory(**(kwargs or {}))
        except TypeError as err:  # an unknown keyword argument
            raise ValueError(f"--env {spec}: {err} (from --set env.KEY=VALUE)") from None
        env = self.env
        if not hasattr(env, "possible_agents") or not callable(getattr(env, "step", None)):
            raise ValueError(f"--env {spec} returned {type(env).__name__}, not a ParallelEnv")
        self.spec = spec
        self.agent_names = list(env.possible_agents)
        self.n_agents = len(self.agent_names)
        self.kinds, self.action_dims, self.obs_dims = [], [], []
        for name in self.agent_names:
            try:
                kind, size = action_kind(env.action_space(name))
                self.obs_dims.append(obs_size(env.observation_space(name)))
            except ValueError as err:
                raise ValueError(f"--env {spec}: agent {name!r}: {err}") from None
            self.kinds.append(kind)
            self.action_dims.append(size)
        self._dtypes = [env.action_space(n).dtype for n in self.agent_names]
        self._starts = [int(getattr(env.action_space(n), "start", 0)) for n in self.agent_names]
        own = getattr(env.unwrapped, "max_cycles", None)
        self.max_cycles = max_cycles or own
        if not isinstance(self.max_cycles, int) or self.max_cycles < 1:
            raise ValueError(f"--env {spec}: the env has no max_cycles attribute; give the "
                             "episode length with --set max_cycles=N")  # fmt: skip
        self.continuous = all(k == "box" for k in self.kinds)
        self.rng = np.random.default_rng(seed)
        self._t = 0

    def reset(self) -> list[np.ndarray]:
        obs, _ = self.env.reset(seed=int(self.rng.integers(2**31 - 1)))
        self._t = 0
        return self._obs(obs, "reset")

    def step(self, actions):
        per_agent = (
            [actions[0, i, :d] for i, d in enumerate(self.action_dims)]
            if isinstance(actions, np.ndarray)
            else [a[0] for a in actions]
        )
        act = {}
        for name, kind, a, dtype, start in zip(
            self.agent_names, self.kinds, per_agent, self._dtypes, self._starts, strict=True
        ):
            act[name] = start + int(np.argmax(a)) if kind == "discrete" else a.astype(dtype)
        obs, rew, term, trunc, infos = self.env.step(act)
        self._t += 1
        out = self._obs(obs, f"step {self._t}")
        names = self.agent_names
        rewards = np.array([[float(rew[n]) for n in names]], dtype=np.float64)
        terminated = np.array([[bool(term[n]) for n in names]])
        truncated = np.array([[bool(trunc[n]) for n in names]])
        if self._t < self.max_cycles and (terminated | truncated).any():
            gone = [n for n, d in zip(names, (terminated | truncated)[0], strict=True) if d]
            raise RuntimeError(
                f"--env {self.spec}: {gone} ended at step {self._t} of max_cycles="
                f"{self.max_cycles}; the learner trains a fixed set of agents for episodes "
                "of a fixed length (give a shorter --set max_cycles=N)"
            )
        return out, rewards, terminated, truncated, infos

    def _obs(self, obs: dict, when: str) -> list[np.ndarray]:
        missing = [n for n in self.agent_names if n not in obs]
        if missing:
            raise RuntimeError(f"--env {self.spec}: no observation of {missing} at {when}; "
                               "the learner trains a fixed set of agents")  # fmt: skip
        return [
            np.asarray(obs[n], dtype=np.float32).reshape(1, d)
            for n, d in zip(self.agent_names, self.obs_dims, strict=True)
        ]

    def close(self) -> None:
        close = getattr(self.env, "close", None)
        if callable(close):
            close()
