"""What every scenario provides to the vector env, and helpers they share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import Bodies, WorldState


@dataclass(frozen=True)
class EntityStyle:
    """How the renderer draws one entity: kind (agent, obstacle, hidden, food), RGB 0-1."""

    name: str
    kind: str
    color: tuple[float, float, float]


class Scenario:
    """Base class: a scene is its entity layout plus reset, rewards, infos and observations.

    Subclasses set ``agent_names``, ``bodies``, ``base_radius`` ``[E]``, ``styles``,
    ``obs_dims``, ``action_dims``, ``dim_c``, ``max_cycles`` and implement the methods.
    """

    agent_names: list[str]
    bodies: Bodies
    base_radius: np.ndarray
    styles: list[EntityStyle]
    obs_dims: list[int]
    action_dims: list[int]
    dim_c: int = 0
    max_cycles: int = 25
    arena_half: float | None = None
    red_box: float | None = None

    @property
    def n_agents(self) -> int:
        return self.bodies.n_agents

    @property
    def n_entities(self) -> int:
        return self.base_radius.shape[0]

    def new_state(self, pos: np.ndarray, accel: np.ndarray) -> WorldState:
        """A state at rest with the scene's base sizes; ``pos`` ``[W, E, 2]``."""
        w = pos.shape[0]
        return WorldState(
            pos=pos.astype(np.float64),
            vel=np.zeros_like(pos, dtype=np.float64),
            radius=np.broadcast_to(self.base_radius, (w, self.n_entities)).copy(),
            accel=accel.astype(np.float64),
            comm=np.zeros((w, self.n_agents, self.dim_c)),
            mutated=np.zeros((w, self.n_agents), dtype=bool),
        )

    def reset(self, rng: np.random.Generator, n_worlds: int) -> WorldState:
        raise NotImplementedError

    def apply_comm(self, state: WorldState, actions: list[np.ndarray]) -> None:
        """Copy communication actions into the state (only scenes with a broadcast)."""

    def confine(self, state: WorldState) -> None:
        """Walls and boxes after integration (none by default, as in MPE)."""

    def evaluate(
        self, state: WorldState, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Rewards ``[W, A]`` and info arrays of the step just taken (may mutate sizes)."""
        raise NotImplementedError

    def observe(self, state: WorldState, in_area: np.ndarray | None = None) -> list[np.ndarray]:
        """One float32 array ``[W, obs_dim_i]`` per agent; ``in_area`` ``[W, A, H]`` may be
        passed when ``evaluate`` already computed it for this state."""
        raise NotImplementedError


def others_index(members: np.ndarray, n: int) -> np.ndarray:
    """For each member, the indices ``0..n-1`` without itself, in order: ``[m, n-1]``."""
    full = np.arange(n)
    return np.stack([full[full != i] for i in members]) if len(members) else np.zeros((0, n - 1))


def visibility(in_area: np.ndarray, rule: str) -> np.ndarray:
    """D17: may agent a see agent b? ``in_area`` ``[W, A, H]`` -> ``[W, A, A]`` bool.

    symmetric (simple_world_comm forests): visible iff both share an area or neither is
    in any; outside_only: visible iff both share an area or b is in none.
    """
    # each agent's areas as a bit mask: sharing an area is a non-zero AND
    code = in_area @ (1 << np.arange(in_area.shape[-1], dtype=np.int64))
    a, b = code[:, :, None], code[:, None, :]
    if rule == "symmetric":
        return ((a & b) != 0) | ((a | b) == 0)
    return ((a & b) != 0) | (b == 0)


def boundary_penalty(pos: np.ndarray) -> np.ndarray:
    """simple_tag's ``sum_axes bound(|x|)`` for positions ``[W, n, 2]`` -> ``[W, n]``."""
    x = np.abs(pos)
    pen = np.where(
        x < 0.9, 0.0, np.where(x < 1.0, (x - 0.9) * 10, np.minimum(np.exp(2 * x - 2), 10))
    )
    return pen.sum(-1)
