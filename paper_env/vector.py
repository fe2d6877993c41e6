"""A vector env: ``N`` worlds of one scene stepped together, arrays in and out (for training).

All worlds run in lockstep (MPE episodes have a fixed length and never terminate), so
``reset`` resets every world; call it after ``truncated`` comes back true.

Random streams: one generator draws every world's resets and mutation draws, or (``streams
= S``) the worlds split into S equal blocks, each drawn by its own generator exactly as a
``VectorEnv`` of that block's size would draw it. S seeds trained in lockstep thus step in
one env and each world block gets the bits of its own single run (the physics is per world:
no reduction crosses worlds, ``tests/test_lockstep.py``).
"""

from __future__ import annotations

import numbers
from dataclasses import fields
from typing import Any

import numpy as np

from .config import make_config
from .core import WorldState, action_force, contact_forces, integrate
from .scenarios import build_scenario

SEED_OBJECTS = (np.random.SeedSequence, np.random.BitGenerator, np.random.Generator)


class VectorEnv:
    """``n_worlds`` copies of a scene.

    Args:
        scenario: ``prediction``, ``tracking``, ``simple_tag`` or ``simple_world_comm``.
        n_worlds: number of worlds ``W`` stepped by one call.
        config: a config object of that scenario, or a dict of overrides of its defaults.
        seed: seeds the env's ``numpy.random.Generator`` (all resets and mutation draws):
            ``None``, an integer >= 0 (numpy integers too), a sequence of them or a numpy
            ``SeedSequence``, ``BitGenerator`` or ``Generator``. With ``streams > 1``: a list
            of ``streams`` such seeds, one per world block (or None: unseeded blocks).
        streams: number of independent random streams ``S``; ``n_worlds`` must be a
            multiple of it (worlds ``[k W/S, (k + 1) W/S)`` draw from ``rngs[k]``).
    """

    def __init__(
        self,
        scenario: str = "prediction",
        n_worlds: int = 1,
        config: Any = None,
        seed: int | None = None,
        streams: int = 1,
    ) -> None:
        if not is_int(n_worlds) or n_worlds < 1:
            raise ValueError(f"n_worlds must be an integer >= 1, got {n_worlds!r}")
        if not is_int(streams) or streams < 1 or n_worlds % streams:
            raise ValueError(
                f"streams must be an integer >= 1 that divides n_worlds ({n_worlds}), "
                f"got {streams!r}"
            )
        if config is None or isinstance(config, dict):
            config = make_config(scenario, config)
        elif getattr(config, "scenario", None) != scenario:
            raise ValueError(
                f"config is for scenario {getattr(config, 'scenario', None)!r}, not {scenario!r}"
            )
        self.config = config
        self.scene = build_scenario(config)
        self.n_worlds = int(n_worlds)  # numpy integers are accepted as other counts are
        self.agent_names = list(self.scene.agent_names)
        self.n_agents = len(self.agent_names)
        self.obs_dims = list(self.scene.obs_dims)
        self.action_dims = list(self.scene.action_dims)
        self.continuous = bool(config.continuous_actions)
        self.max_cycles = self.scene.max_cycles
        self.streams = int(streams)
        self.rngs: list[np.random.Generator] = []
        self.seed(seed)
        self.state: WorldState | None = None

    # ------------------------------------------------------------------------------
    @property
    def rng(self) -> np.random.Generator:
        """The generator of a single-stream env."""
        if self.streams != 1:
            raise AttributeError(f"this env has {self.streams} random streams: use env.rngs")
        return self.rngs[0]

    @rng.setter
    def rng(self, generator: np.random.Generator) -> None:
        if self.streams != 1:
            raise AttributeError(f"this env has {self.streams} random streams: set env.rngs")
        self.rngs = [generator]

    def seed(self, seed: Any) -> None:
        if self.streams == 1:
            self.rngs = [_generator(seed)]
            return
        seeds = [None] * self.streams if seed is None else seed
        if not isinstance(seeds, list | tuple) or len(seeds) != self.streams:
            raise ValueError(
                f"seed of an env with {self.streams} streams must be None or a list of "
                f"{self.streams} seeds, got {seed!r}"
            )
        self.rngs = [_generator(s) for s in seeds]

    def reset(self, seed: Any = None) -> list[np.ndarray]:
        """New episodes in every world; returns one ``[W, obs_dim_i]`` float32 array per agent."""
        if seed is not None:
            self.seed(seed)
        if self.streams == 1:
            self.state = self.scene.reset(self.rngs[0], self.n_worlds)
        else:
            block = self.n_worlds // self.streams
            self.state = _joined([self.scene.reset(g, block) for g in self.rngs])
        return self.scene.observe(self.state)

    def set_state(self, state: WorldState) -> list[np.ndarray]:
        """Inject a state (tests, parity with mpe2); returns the observations.

        The env keeps ``state`` itself (not a copy): ``step`` advances it in place.

        Raises:
            ValueError on a field of the wrong type, shape or dtype, non-finite values,
            radii or accelerations <= 0, or ``t`` outside ``[0, max_cycles]``; the env's
            state is unchanged then.
        """
        self._check_state(state)
        self.state = state
        return self.scene.observe(state)

    def step(self, actions: np.ndarray | list[np.ndarray]):
        """Advance every world one step.

        Args:
            actions: continuous: ``[W, A, 5]`` in [0, 1] (or a list of ``[W, act_dim_i]``
                when action sizes differ); discrete: integers ``[W, A]``.
        Returns:
            obs (list of ``[W, obs_dim_i]`` float32), rewards ``[W, A]`` float64,
            terminated ``[W, A]`` bool (always false), truncated ``[W, A]`` bool, infos
            (dict of arrays with a leading ``W`` axis).
        Raises:
            ValueError on actions of the wrong shape, dtype or range, or NaN/inf; the state
            is unchanged then. RuntimeError before ``reset`` and after the episode ended
            (``t == max_cycles``, ``truncated`` came back true) until ``reset``, as the
            ``ParallelEnv`` refuses a step with no live agents.
        """
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        if self.state.t >= self.max_cycles:
            raise RuntimeError(
                f"step() called after the episode ended: t = {self.state.t} of max_cycles = "
                f"{self.max_cycles} (truncated came back true); call reset() to start new "
                "episodes"
            )
        per_agent = self._validate(actions)
        state = self.state
        scene = self.scene
        move = (
            per_agent
            if isinstance(per_agent, np.ndarray)
            else np.stack([a[:, :5] for a in per_agent], axis=1)
        )
        force = action_force(move, state.accel, scene.config.physics.sign)
        force += contact_forces(state.pos, state.radius, scene.bodies, scene.config.physics)
        integrate(state, force, scene.bodies, scene.config.physics)
        scene.confine(state)
        if scene.dim_c:
            scene.apply_comm(state, per_agent)
        state.t += 1
        rng = self.rngs[0] if self.streams == 1 else _Blocks(self.rngs, self.n_worlds)
        rewards, infos = scene.evaluate(state, rng)
        obs = scene.observe(state, infos.get("in_area"))
        shape = (self.n_worlds, self.n_agents)
        terminated = np.zeros(shape, dtype=bool)
        truncated = np.full(shape, state.t >= self.max_cycles)
        return obs, rewards, terminated, truncated, infos

    # ------------------------------------------------------------------------------
    def _validate(self, actions):
        w, n = self.n_worlds, self.n_agents
        if not self.continuous:
            arr = np.asarray(actions)
            if arr.shape != (w, n):
                raise ValueError(f"discrete actions must have shape {(w, n)}, got {arr.shape}")
            if not np.issubdtype(arr.dtype, np.integer):
                raise ValueError(f"discrete actions must be integers, got dtype {arr.dtype}")
            sizes = np.array([5 * (self.scene.dim_c if d > 5 else 1) for d in self.action_dims])
            if (arr < 0).any() or (arr >= sizes).any():
                raise ValueError(f"discrete actions must lie in [0, n) with n = {sizes.tolist()}")
            return self._one_hot(arr)
        # a per-agent list holds arrays (numpy, torch ...); a list of Python lists is one
        # nested (W, A, 5) array, even when W == A (it would otherwise be read transposed)
        if isinstance(actions, list | tuple) and any(isinstance(a, list | tuple) for a in actions):
            actions = np.asarray(actions)
        if isinstance(actions, list | tuple):
            if len(actions) != n:
                raise ValueError(
                    f"expected a list of {n} per-agent action arrays, got {len(actions)}"
                )
            return [
                self._check_box(a, (w, d), self.agent_names[i])
                for i, (a, d) in enumerate(zip(actions, self.action_dims, strict=True))
            ]
        if len(set(self.action_dims)) != 1:
            raise ValueError(
                f"this scene's action sizes differ ({self.action_dims}); pass a list of arrays"
            )
        return self._check_box(actions, (w, n, self.action_dims[0]), "actions")

    @staticmethod
    def _check_box(a, shape, name: str) -> np.ndarray:
        arr = np.asarray(a)
        if arr.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
        if arr.dtype.kind != "f":
            raise ValueError(f"{name} must be floating point, got dtype {arr.dtype}")
        lo, hi = arr.min(), arr.max()
        if not (lo >= 0.0 and hi <= 1.0):  # also false for NaN
            if not np.isfinite(arr).all():
                raise ValueError(f"{name} contains NaN or infinite values")
            raise ValueError(f"{name} must lie in [0, 1] (Box(0, 1)), got range [{lo}, {hi}]")
        return arr

    def _one_hot(self, arr: np.ndarray):
        eye = np.eye(5)
        move = eye[arr % 5]
        if not self.scene.dim_c:
            return move
        out = [move[:, i] for i in range(self.n_agents)]
        for i, d in enumerate(self.action_dims):
            if d > 5:
                out[i] = np.concatenate([move[:, i], np.eye(self.scene.dim_c)[arr[:, i] // 5]], -1)
        return out

    def _check_state(self, state: WorldState) -> None:
        if not isinstance(state, WorldState):
            raise ValueError(f"state must be a paper_env.WorldState, got {type(state).__name__}")
        e = self.scene.n_entities
        expected = {
            "pos": (self.n_worlds, e, 2),
            "vel": (self.n_worlds, e, 2),
            "radius": (self.n_worlds, e),
            "accel": (self.n_worlds, self.n_agents),
            "comm": (self.n_worlds, self.n_agents, self.scene.dim_c),
            "mutated": (self.n_worlds, self.n_agents),
        }
        for name, shape in expected.items():
            arr = getattr(state, name)
            if not isinstance(arr, np.ndarray):
                raise ValueError(
                    f"state.{name} must be a numpy array of shape {shape}, got {type(arr).__name__}"
                )
            if arr.shape != shape:
                raise ValueError(f"state.{name} must have shape {shape}, got {arr.shape}")
            if name == "mutated":
                if arr.dtype != bool:
                    raise ValueError(f"state.mutated must have dtype bool, got {arr.dtype}")
            elif arr.dtype.kind != "f":
                raise ValueError(f"state.{name} must be floating point, got dtype {arr.dtype}")
            if not arr.flags.writeable:
                raise ValueError(f"state.{name} must be writeable (step() updates it in place)")
        for name in ("pos", "vel", "radius", "accel", "comm"):
            arr = getattr(state, name)
            if not np.isfinite(arr).all():
                bad = np.argwhere(~np.isfinite(arr))[0].tolist()
                raise ValueError(
                    f"state.{name} must be finite (no NaN or inf), got {arr[tuple(bad)]} "
                    f"at index {bad}"
                )
        for name in ("radius", "accel"):
            arr = getattr(state, name)
            if arr.size and not (arr > 0).all():
                raise ValueError(f"state.{name} must be > 0, got minimum {arr.min()}")
        t = state.t
        if not is_int(t) or not 0 <= t <= self.max_cycles:
            raise ValueError(
                f"state.t must be an integer in [0, max_cycles] = [0, {self.max_cycles}], got {t!r}"
            )


class _Blocks:
    """The draws of a step (``scene.evaluate``: mutation sizes) split by world block: each
    block's rows from its own generator, as that block's own env would draw them. Only
    draws with a leading world axis are possible; any other shape is refused, not split."""

    def __init__(self, rngs: list[np.random.Generator], n_worlds: int) -> None:
        self.rngs, self.n_worlds = rngs, n_worlds

    def uniform(self, low=0.0, high=1.0, size=None) -> np.ndarray:
        size = tuple(np.atleast_1d(size)) if size is not None else ()
        if not size or size[0] != self.n_worlds:
            raise ValueError(f"a draw of shape {size} has no world axis of {self.n_worlds}")
        block = (self.n_worlds // len(self.rngs), *size[1:])
        return np.concatenate([g.uniform(low, high, block) for g in self.rngs])


def _joined(states: list[WorldState]) -> WorldState:
    """World blocks' states as one state (worlds in block order)."""
    arrays = {
        f.name: np.concatenate([getattr(s, f.name) for s in states])
        for f in fields(WorldState)
        if f.name != "t"
    }
    return WorldState(**arrays, t=states[0].t)


def is_int(value: Any) -> bool:
    """An integer count: Python or numpy integers, not ``bool``."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def _generator(seed: Any) -> np.random.Generator:
    """The env's RNG from ``seed`` (what ``numpy.random.default_rng`` takes, less ``bool`` and
    floats, which it would take as 0/1 or refuse without naming the seed)."""
    ok = seed is None or isinstance(seed, SEED_OBJECTS)
    if not ok and is_int(seed):
        ok = seed >= 0
    elif not ok and isinstance(seed, list | tuple | np.ndarray) and len(seed):
        ok = all(is_int(s) and s >= 0 for s in seed)
    if not ok:
        raise ValueError(
            "seed must be None, an integer >= 0, a non-empty sequence of them or a numpy "
            f"SeedSequence, BitGenerator or Generator, got {seed!r}"
        )
    return np.random.default_rng(seed)
