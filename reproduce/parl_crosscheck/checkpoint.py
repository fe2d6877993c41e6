"""The PARL run's ``resume.npz``: what an unfinished run needs to go on bit for bit.

The driver writes it every ``checkpoint_every`` episodes (``settings.checkpoint_every``), at
an episode's end: the driver resets the env every episode, so there the env's state is
its RNG alone. One data-only file of numpy arrays and plain values
(``reproduce/store/datafile.py``: an npz loaded without pickle, so resuming a downloaded or
shared folder cannot run code), written atomically, holds every agent's networks, Adam
states (keyed by Paddle's parameter names, which a fresh process building the agents in
the same order gives again) and replay memory, the driver's counters (``save``), and the
RNG states of the env, ``random``, ``numpy`` and Paddle's CPU generator.

Paddle's CPU generator is an ``std::mt19937_64`` whose state Paddle 2.6.2 does not export:
``paddle.get_rng_state()`` / ``set_rng_state()`` restore it within a process, but a pickled
``GeneratorState`` holds only (device, seed, offset) and unpickles to the freshly seeded
engine. So the driver counts the outputs drawn since the agents were built
(``UniformDraws``: each element of ``paddle.uniform`` takes one output; the Gumbel noise
is PARL's MADDPG's only random op), and a resume builds the agents from the seed again and
draws as many (``advance``: about 6.3e8 at the end of a 25,000-episode run, ~15 s). The
next outputs, stored with the count, are compared after that, so a miscount refuses to
resume instead of diverging.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import paddle
from paddle.base import core

from ..store import datafile
from ..store.atomic import atomic_write_bytes
from .runfolder import LEGACY_RESUME, RESUME

FORMAT = 1
_RPM = ("obs", "action", "reward", "next_obs", "terminal")
_CHUNK = 1 << 24  # outputs per paddle.uniform call while advancing (64 MB of float32)
_PEEK = 4  # outputs compared after advancing


class UniformDraws:
    """Counts the outputs of Paddle's CPU generator drawn through ``paddle.uniform`` while
    entered (``with``); the draws themselves are unchanged."""

    def __init__(self, count: int = 0):
        self.count = int(count)
        self._original = None

    def __enter__(self) -> UniformDraws:
        self._original = original = paddle.uniform

        def uniform(shape, dtype=None, min=-1.0, max=1.0, seed=0, name=None):  # noqa: A002
            out = original(shape, dtype=dtype, min=min, max=max, seed=seed, name=name)
            if seed == 0:  # a non-zero seed draws from an engine of its own
                self.count += int(np.prod(out.shape))
            return out

        paddle.uniform = uniform
        return self

    def __exit__(self, *exc) -> None:
        paddle.uniform = self._original


def peek(n: int = _PEEK) -> list[int]:
    """The CPU generator's next ``n`` outputs, leaving it where it was."""
    gen = core.default_cpu_generator()
    state = gen.get_state()
    out = [int(gen.random()) for _ in range(n)]
    gen.set_state(state)
    return out


def advance(draws: int) -> None:
    """Draw ``draws`` outputs of the CPU generator (as that many ``paddle.uniform``
    elements)."""
    left = int(draws)
    while left > 0:
        n = min(left, _CHUNK)
        paddle.uniform([n], dtype="float32", min=0.0, max=1.0)
        left -= n


def _arrays(state_dict: dict) -> dict:
    return {k: v.numpy() if hasattr(v, "numpy") else v for k, v in state_dict.items()}


def agent_state(agent) -> dict:
    alg, rpm = agent.alg, agent.rpm
    size = rpm.size()
    return {
        "model": _arrays(alg.model.state_dict()),
        "target_model": _arrays(alg.target_model.state_dict()),
        "actor_optimizer": _arrays(alg.actor_optimizer.state_dict()),
        "critic_optimizer": _arrays(alg.critic_optimizer.state_dict()),
        "global_train_step": int(agent.global_train_step),
        "rpm": {
            **{f: getattr(rpm, f)[:size] for f in _RPM},
            "max_size": rpm.max_size,
            "curr_size": rpm._curr_size,
            "curr_pos": rpm._curr_pos,
        },
    }


def load_agent(agent, state: dict, where: str) -> None:
    alg, rpm = agent.alg, agent.rpm
    for name in ("model", "target_model"):
        layer = getattr(alg, name)
        if set(state[name]) != set(layer.state_dict()):
            raise ValueError(f"{where}: the {name} of agent {agent.agent_index} differs")
        layer.set_state_dict(state[name])
    for name in ("actor_optimizer", "critic_optimizer"):
        opt = getattr(alg, name)
        params = [p.name for p in opt._parameter_list]
        strange = [k for k in state[name] if not any(k.startswith(p + "_") for p in params)]
        if strange:  # Paddle's names of another build order
            raise ValueError(f"{where}: {name} state {strange[:3]} of no parameter of agent "
                             f"{agent.agent_index} ({params[:3]} ...)")  # fmt: skip
        opt.set_state_dict(state[name])  # applied when Adam creates its accumulators
    r = state["rpm"]
    if r["max_size"] != rpm.max_size:
        raise ValueError(f"{where}: replay of {r['max_size']} rows, not {rpm.max_size}")
    for f in _RPM:
        getattr(rpm, f)[: r["curr_size"]] = r[f]
    rpm._curr_size, rpm._curr_pos = int(r["curr_size"]), int(r["curr_pos"])
    agent.global_train_step = int(state["global_train_step"])


def save(folder: Path, cfg: dict, agents, env, draws: UniformDraws, run: dict) -> None:
    """``resume.npz`` at an episode's end; ``run``: the driver's counters (``episode``,
    ``returns`` so far, ``learn_rounds``, ``env_steps``, ``loads``, ``wall_s``,
    ``resumes``, ``provenance``)."""
    state = {
        "format": FORMAT,
        "config_hash": cfg["config_hash"],
        **run,
        "returns": np.asarray(run["returns"], np.float64),
        "agents": [agent_state(a) for a in agents],
        "env_rng": env._vec.rng.bit_generator.state,  # what its next reset draws from
        "random": random.getstate(),
        "numpy": np.random.get_state(),  # noqa: NPY002 -- PARL's minibatch index
        "paddle": {"draws": draws.count, "next": peek()},
    }
    atomic_write_bytes(Path(folder) / RESUME, datafile.dumps(state))


def load(folder: Path, cfg: dict) -> dict | None:
    """The folder's resume state, or ``None`` where it has none; ``ValueError`` if it is
    corrupted or of another config."""
    path, legacy = Path(folder) / RESUME, Path(folder) / LEGACY_RESUME
    if legacy.exists():  # never unpickled: a pickle can run code when it is loaded
        raise ValueError(f"{legacy}: a pickled checkpoint of an older driver, which is not "
                         f"loaded (unpickling it could run code); delete it to restart the "
                         "run from scratch")  # fmt: skip
    if not path.exists():
        return None
    try:
        state = datafile.loads(path.read_bytes(), path)
    except ValueError as err:
        raise ValueError(f"{err}; delete it to restart the run from scratch") from err
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path} is not a resume file of this driver; delete it to restart")
    if state["config_hash"] != cfg["config_hash"]:
        raise ValueError(f"{path} is of config {state['config_hash']}, not "
                         f"{cfg['config_hash']}; move the run folder away")  # fmt: skip
    return state


def restore(state: dict, agents, env, path: Path) -> UniformDraws:
    """Put ``state`` into agents built from the seed (as the run built them) and the env,
    set the RNGs, and return the draw counter to go on with."""
    for agent, st in zip(agents, state["agents"], strict=True):
        load_agent(agent, st, str(path))
    env._vec.rng.bit_generator.state = state["env_rng"]
    random.setstate(state["random"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    advance(state["paddle"]["draws"])
    if peek() != state["paddle"]["next"]:
        n = state["paddle"]["draws"]
        raise ValueError(f"{path}: Paddle's generator is not where the run left it after "
                         f"{n:,} draws; delete the file to restart the run")  # fmt: skip
    return UniformDraws(state["paddle"]["draws"])
