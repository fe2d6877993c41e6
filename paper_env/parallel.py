"""PettingZoo ``ParallelEnv`` over one world of the vector env (the same core and RNG use,
so one seed gives the same episode through either interface)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .vector import VectorEnv, is_int


class SceneParallelEnv(ParallelEnv):
    """One world of a scene as a PettingZoo parallel environment.

    Args:
        scenario: ``prediction``, ``tracking``, ``simple_tag`` or ``simple_world_comm``.
        render_mode: ``None`` or ``"rgb_array"``.
        config: a config object or a dict of overrides (unknown fields are rejected).
    """

    metadata = {"render_modes": ["rgb_array"], "is_parallelizable": True, "render_fps": 10}

    def __init__(
        self, scenario: str = "prediction", render_mode: str | None = None, config: Any = None
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._vec = VectorEnv(scenario, n_worlds=1, config=config)
        self.metadata = dict(self.metadata, name=f"mpt_nce_{scenario}_v0")
        self.possible_agents = list(self._vec.agent_names)
        self.agents: list[str] = []
        self._index = {name: i for i, name in enumerate(self.possible_agents)}
        self.observation_spaces = {
            name: spaces.Box(-np.inf, np.inf, (d,), np.float32)
            for name, d in zip(self.possible_agents, self._vec.obs_dims, strict=True)
        }
        if self._vec.continuous:
            self.action_spaces = {
                name: spaces.Box(0.0, 1.0, (d,), np.float32)
                for name, d in zip(self.possible_agents, self._vec.action_dims, strict=True)
            }
        else:
            dim_c = self._vec.scene.dim_c
            self.action_spaces = {
                name: spaces.Discrete(5 * (dim_c if d > 5 else 1))
                for name, d in zip(self.possible_agents, self._vec.action_dims, strict=True)
            }
        self.state_space = spaces.Box(-np.inf, np.inf, (sum(self._vec.obs_dims),), np.float32)
        self._obs: list[np.ndarray] | None = None

    @property
    def config(self):
        return self._vec.config

    @property
    def max_cycles(self) -> int:
        return self._vec.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        if not is_int(value) or value < 1:
            raise ValueError(f"max_cycles must be an integer >= 1, got {value!r}")
        self._vec.max_cycles = int(value)

    @property
    def world(self):
        """The batched state (``W = 1``), for rendering and tests."""
        return self._vec.state

    def observation_space(self, agent: str) -> spaces.Space:
        """The same cached object on every call (PettingZoo's contract)."""
        return self.observation_spaces[self._check_name(agent)]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[self._check_name(agent)]

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._obs = self._vec.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return self._obs_dict(), {name: {} for name in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called with no live agents; call reset() first")
        if not isinstance(actions, dict):
            raise ValueError(
                f"actions must be a dict agent -> action, got {type(actions).__name__}"
            )
        unknown = sorted(set(actions) - set(self.agents))
        missing = sorted(set(self.agents) - set(actions))
        if unknown:
            raise ValueError(f"unknown agent name(s) {unknown}; live agents: {self.agents}")
        if missing:
            raise ValueError(f"missing actions for agent(s) {missing}")
        batch = self._batch(actions)
        obs, rew, term, trunc, info = self._vec.step(batch)
        self._obs = obs
        names = self.agents
        obs_d = self._obs_dict()
        rewards = {n: float(rew[0, self._index[n]]) for n in names}
        terms = {n: bool(term[0, self._index[n]]) for n in names}
        truncs = {n: bool(trunc[0, self._index[n]]) for n in names}
        infos = {n: self._agent_info(info, self._index[n]) for n in names}
        self.agents = [n for n in names if not (terms[n] or truncs[n])]
        return obs_d, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        """PettingZoo convention: every agent's observation, concatenated in agent order."""
        if self._obs is None:
            raise RuntimeError("call reset() before state()")
        return np.concatenate([o[0] for o in self._obs])

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        from .render import render_frame

        if self._vec.state is None:
            raise RuntimeError("call reset() before render()")
        return render_frame(self._vec.scene, self._vec.state, world=0)

    # ----------------------------------------------------------------------------
    def _check_name(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent name {agent!r}; agents: {self.possible_agents}")
        return agent

    def _obs_dict(self) -> dict[str, np.ndarray]:
        return {n: self._obs[self._index[n]][0].copy() for n in self.agents}

    def _batch(self, actions: dict[str, Any]):
        if not self._vec.continuous:
            out = np.zeros((1, len(self.possible_agents)), dtype=np.int64)
            for name, a in actions.items():
                arr = np.asarray(a)
                if arr.shape != () or not np.issubdtype(arr.dtype, np.integer):
                    raise ValueError(f"action of {name} must be an integer scalar, got {a!r}")
                out[0, self._index[name]] = arr
            return out
        per_agent = []
        for name in self.possible_agents:
            a = np.asarray(actions[name])
            shape = self.action_spaces[name].shape
            if a.shape != shape:
                raise ValueError(f"action of {name} must have shape {shape}, got {a.shape}")
            if not np.issubdtype(a.dtype, np.floating):
                raise ValueError(f"action of {name} must be floating point, got dtype {a.dtype}")
            per_agent.append(a[None])  # [1, act_dim]
        if len(set(self._vec.action_dims)) == 1:
            return np.concatenate(per_agent)[None]
        return per_agent

    @staticmethod
    def _agent_info(info: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, arr in info.items():
            if arr.shape[1] > i:
                v = arr[0, i]
                out[key] = v.item() if np.ndim(v) == 0 else v.copy()
        return out
