"""openai MPE's ``simple_tag`` and ``simple_world_comm`` on the batched core.

They serve as a step-for-step check of the core against ``mpe2`` (with the ``farama``
integrator and action sign) and as benchmarks the field already knows.
Constants are MPE's (``docs/scenarios.md``); the arena is open, as in MPE.
"""

from __future__ import annotations

import numpy as np

from ..config import SimpleTagConfig, WorldCommConfig
from ..core import Bodies, WorldState, overlaps, pair_distances
from .base import EntityStyle, Scenario, boundary_penalty, others_index, visibility

GREEN = (0.35, 0.85, 0.35)
RED = (0.85, 0.35, 0.35)
DARK = (0.25, 0.25, 0.25)


class _Chase(Scenario):
    """Adversaries (first) chase good agents; shared pieces of both MPE scenes."""

    def _layout(self, config, good_radius: float, adversaries: list[str]) -> None:
        """What both scenes set alike: agents (the ``adversaries``' names, then ``agent_<i>``),
        their sizes, speeds, accelerations and colours, the colliders (agents, then obstacles)."""
        self.config = config
        n_adv, n_good = config.num_adversaries, config.num_good
        a = n_adv + n_good
        self.n_adv, self.n_good = n_adv, n_good
        self.adv = np.arange(n_adv)
        self.good = np.arange(n_adv, a)
        self.agent_radius = np.array([0.075] * n_adv + [good_radius] * n_good)
        self.max_speed = np.array([1.0] * n_adv + [1.3] * n_good)
        self.accel = np.array([3.0] * n_adv + [4.0] * n_good)
        self._others = others_index(np.arange(a), a)
        self.agent_names = names = [*adversaries, *(f"agent_{i}" for i in range(n_good))]
        self.bodies = Bodies(a, a + config.num_obstacles, self.max_speed, np.ones(a))
        self.styles = [
            EntityStyle(n, "agent", RED if i < n_adv else GREEN) for i, n in enumerate(names)
        ]
        self.max_cycles = config.max_cycles

    def reset(self, rng: np.random.Generator, n_worlds: int) -> WorldState:
        # MPE's draw order: every agent, then every landmark
        a, e = self.n_agents, self.n_entities
        pos = np.empty((n_worlds, e, 2))
        pos[:, :a] = rng.uniform(-1, 1, (n_worlds, a, 2))
        pos[:, a:] = rng.uniform(-0.9, 0.9, (n_worlds, e - a, 2))
        return self.new_state(pos, np.broadcast_to(self.accel, (n_worlds, a)))

    def _touch(self, state: WorldState) -> np.ndarray:
        """``[W, good, adv]`` strict overlaps."""
        g, d = self.good, self.adv
        return overlaps(state.pos[:, g], state.radius[:, g], state.pos[:, d], state.radius[:, d])


class SimpleTag(_Chase):
    """``simple_tag``: 3 adversaries (r 0.075, accel 3, max 1.0), 1 good agent, 2 obstacles."""

    def __init__(self, config: SimpleTagConfig) -> None:
        c = config
        names = [f"adversary_{i}" for i in range(c.num_adversaries)]
        self._layout(c, 0.05, names)
        a = c.num_adversaries + c.num_good
        self.base_radius = np.concatenate([self.agent_radius, [0.2] * c.num_obstacles])
        self.styles += [
            EntityStyle(f"landmark_{i}", "obstacle", DARK) for i in range(c.num_obstacles)
        ]
        lm = c.num_obstacles
        self.obs_dims = [
            4 + 2 * lm + 2 * (a - 1) + 2 * (c.num_good - (0 if i < c.num_adversaries else 1))
            for i in range(a)
        ]
        self.action_dims = [5] * a

    def evaluate(self, state, rng):
        touch = self._touch(state)
        rew = np.empty((state.pos.shape[0], self.n_agents))
        rew[:, self.adv] = 10.0 * touch.sum((1, 2))[:, None]
        rew[:, self.good] = -10.0 * touch.sum(2) - boundary_penalty(state.pos[:, self.good])
        hits = np.concatenate([touch.sum(1), touch.sum(2)], axis=1)
        return rew, {"collisions": hits}

    def observe(self, state, in_area=None):
        a = self.n_agents
        w = state.pos.shape[0]
        ap, av = state.pos[:, :a], state.vel[:, :a]
        rel_lm = (state.pos[:, a:][:, None] - ap[:, :, None]).reshape(w, a, -1)
        rel_ag = ap[:, None] - ap[:, :, None]
        out = []
        for i in range(a):
            others = self._others[i]
            good_others = others[others >= self.n_adv]
            parts = [
                av[:, i],
                ap[:, i],
                rel_lm[:, i],
                rel_ag[:, i, others].reshape(w, -1),
                av[:, good_others].reshape(w, -1),
            ]
            out.append(np.concatenate(parts, axis=-1).astype(np.float32))
        return out


class WorldComm(_Chase):
    """``simple_world_comm``: a leader adversary broadcasting 4 numbers, 3 more adversaries,
    2 good agents (r 0.045), 1 obstacle, 2 food, 2 forests that hide who is inside."""

    def __init__(self, config: WorldCommConfig) -> None:
        c = config
        names = ["leadadversary_0"] + [f"adversary_{i}" for i in range(c.num_adversaries - 1)]
        self._layout(c, 0.045, names)
        a = c.num_adversaries + c.num_good
        self.dim_c = 4
        n_ob, n_fd, n_fr = c.num_obstacles, c.num_food, c.num_forests
        self.food = np.arange(a + n_ob, a + n_ob + n_fd)
        self.forests = np.arange(a + n_ob + n_fd, a + n_ob + n_fd + n_fr)
        self.base_radius = np.concatenate(
            [self.agent_radius, [0.2] * n_ob, [0.03] * n_fd, [0.3] * n_fr]
        )
        self.styles += [EntityStyle(f"obstacle_{i}", "obstacle", DARK) for i in range(n_ob)]
        self.styles += [EntityStyle(f"food_{i}", "food", (0.15, 0.15, 0.65)) for i in range(n_fd)]
        self.styles += [EntityStyle(f"forest_{i}", "hidden", (0.6, 0.9, 0.6)) for i in range(n_fr)]
        n_lm = n_ob + n_fd + n_fr
        base = 4 + 2 * n_lm + 2 * (a - 1) + n_fr
        self.obs_dims = [base + 2 * c.num_good + 4] * c.num_adversaries + [
            base + 2 * (c.num_good - 1)
        ] * c.num_good
        self.action_dims = [9] + [5] * (a - 1)

    def apply_comm(self, state, actions):
        state.comm[:, 0] = actions[0][:, 5:9]

    def in_area(self, state):
        a = self.n_agents
        f = self.forests
        return overlaps(state.pos[:, :a], state.radius[:, :a], state.pos[:, f], state.radius[:, f])

    def evaluate(self, state, rng):
        g, d = self.good, self.adv
        touch = self._touch(state)
        pg = state.pos[:, g]
        food_touch = overlaps(
            pg, state.radius[:, g], state.pos[:, self.food], state.radius[:, self.food]
        )
        food_dist = pair_distances(pg, state.pos[:, self.food]).min(2)
        rew = np.empty((state.pos.shape[0], self.n_agents))
        rew[:, g] = (
            -5.0 * touch.sum(2)
            - 2.0 * boundary_penalty(pg)
            + 2.0 * food_touch.sum(2)
            - 0.05 * food_dist
        )
        nearest_good = pair_distances(state.pos[:, d], pg).min(2)
        rew[:, d] = -0.1 * nearest_good + 5.0 * touch.sum((1, 2))[:, None]
        hits = np.concatenate([touch.sum(1), touch.sum(2)], axis=1)
        return rew, {"collisions": hits, "in_area": self.in_area(state)}

    def observe(self, state, in_area=None):
        a = self.n_agents
        w = state.pos.shape[0]
        ap, av = state.pos[:, :a], state.vel[:, :a]
        if in_area is None:
            in_area = self.in_area(state)
        vis = visibility(in_area, "symmetric")
        vis[:, 0] = True  # the leader sees everyone
        vis = vis[..., None]
        flags = np.where(in_area, 1.0, -1.0)
        rel_lm = (state.pos[:, a:][:, None] - ap[:, :, None]).reshape(w, a, -1)
        rel_ag = (ap[:, None] - ap[:, :, None]) * vis
        seen_vel = av[:, None] * vis
        leader_c = state.comm[:, 0]
        out = []
        for i in range(a):
            others = self._others[i]
            good_others = others[others >= self.n_adv]
            pos_part = rel_ag[:, i, others].reshape(w, -1)
            vel_part = seen_vel[:, i, good_others].reshape(w, -1)
            head = [av[:, i], ap[:, i], rel_lm[:, i], pos_part]
            if i < self.n_adv:
                parts = head + [vel_part, flags[:, i], leader_c]
            else:
                parts = head + [flags[:, i], vel_part]
            out.append(np.concatenate(parts, axis=-1).astype(np.float32))
        return out
