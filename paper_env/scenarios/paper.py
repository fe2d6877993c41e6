"""The paper's two scenes (Sections 4.2 and 4.3) on the batched core.

Blue detection agents chase; red interference agents, and in the tracking scene purple
mutable ones, evade. Two gray hidden areas mask positions (D17), two black obstacles
block movement. In the prediction scene the red agents are confined to the red dashed
box (D18); in the tracking scene a purple agent grows when it is detected (D19).
Rewards are Eq. 11 / Eq. 12 plus the collision term (D16).
"""

from __future__ import annotations

import numpy as np

from ..config import SceneConfig
from ..core import Bodies, WorldState, clamp_to_box, overlaps, pair_distances
from .base import EntityStyle, Scenario, boundary_penalty, others_index, visibility

BLUE = (0.25, 0.35, 0.85)
RED = (0.85, 0.25, 0.25)
PURPLE = (0.6, 0.25, 0.75)
GRAY = (0.6, 0.6, 0.6)
BLACK = (0.05, 0.05, 0.05)


class PaperScene(Scenario):
    """Prediction or tracking scene, chosen by the config (``PredictionConfig`` etc.)."""

    def __init__(self, config: SceneConfig) -> None:
        self.onset_scale = config.layout_scale  # D26/D27: the penalty onset follows the arena
        c = config.absolute()  # D26 resolved: lengths and speeds in the arena's units
        self.config = c
        self.n_det = c.n_detectors
        self.n_red = c.n_interferers
        self.n_mut = c.n_mutable
        self.n_tgt = self.n_red + self.n_mut
        a = self.n_det + self.n_tgt
        self.agent_names = (
            [f"detector_{i}" for i in range(self.n_det)]
            + [f"interferer_{i}" for i in range(self.n_red)]
            + [f"mutable_{i}" for i in range(self.n_mut)]
        )
        n_obs, n_hid = c.n_obstacles, c.n_hidden
        self.det = np.arange(self.n_det)
        self.tgt = np.arange(self.n_det, a)
        self.mut = np.arange(self.n_det + self.n_red, a)
        self.obstacles = np.arange(a, a + n_obs)
        self.hidden = np.arange(a + n_obs, a + n_obs + n_hid)
        self.base_radius = np.array(
            [c.detector_radius] * self.n_det
            + [c.interferer_radius] * self.n_tgt
            + [c.obstacle_radius] * n_obs
            + [c.hidden_radius] * n_hid
        )
        max_speed = np.array(
            [c.detector_max_speed] * self.n_det + [c.interferer_max_speed] * self.n_tgt
        )
        # hidden areas have collide = False: they exert no contact force
        self.bodies = Bodies(a, a + n_obs, max_speed, np.ones(a))
        looks = [("agent", BLUE)] * self.n_det + [("agent", RED)] * self.n_red
        looks += [("mutable", PURPLE)] * self.n_mut
        self.styles = [
            EntityStyle(n, *look) for n, look in zip(self.agent_names, looks, strict=True)
        ]
        self.styles += [EntityStyle(f"obstacle_{i}", "obstacle", BLACK) for i in range(n_obs)]
        self.styles += [EntityStyle(f"hidden_{i}", "hidden", GRAY) for i in range(n_hid)]
        self.max_cycles = c.max_cycles
        self.arena_half = c.half_extent if c.arena == "walls" else None
        self.red_box = c.red_box
        self._others_det = others_index(self.det, a)
        self._others_tgt = others_index(self.tgt, a)
        self._tgt_others = others_index(np.arange(self.n_tgt), self.n_tgt) + self.n_det
        n_lm = n_obs + n_hid
        det_dim = 4 + 2 * n_lm + 2 * (a - 1) + 2 * self.n_tgt + n_hid
        tgt_dim = 4 + 2 * n_lm + 2 * (a - 1) + n_hid + 2 * (self.n_tgt - 1)
        self.obs_dims = [det_dim] * self.n_det + [tgt_dim] * self.n_tgt
        self.action_dims = [5] * a
        self._cols = self._observation_columns()
        self._d, self._t = slice(0, self.n_det), slice(self.n_det, a)
        self._h = slice(a + n_obs, a + n_obs + n_hid)
        self._rows = np.arange(a)[:, None]
        self.accel = np.array(
            [c.accel_detector or c.accel] * self.n_det
            + [c.accel_interference or c.accel] * self.n_tgt
        )

    # ----- reset -----------------------------------------------------------------
    def reset(self, rng: np.random.Generator, n_worlds: int) -> WorldState:
        c = self.config
        half = c.half_extent
        w = n_worlds
        pos = np.zeros((w, self.n_entities, 2))
        if c.red_box is None:
            pos[:, : self.n_agents] = rng.uniform(-half, half, (w, self.n_agents, 2))
        else:
            pos[:, self.tgt] = rng.uniform(-c.red_box, c.red_box, (w, self.n_tgt, 2))
            pos[:, self.det] = _outside_box(rng, (w, self.n_det), half, c.red_box)
        n_lm = len(self.obstacles) + len(self.hidden)
        pos[:, self.n_agents :] = rng.uniform(-c.landmark_range, c.landmark_range, (w, n_lm, 2))
        if c.accel_range is None:
            accel = np.broadcast_to(self.accel, (w, self.n_agents))
        else:
            accel = rng.uniform(c.accel_range[0], c.accel_range[1], (w, self.n_agents))
        return self.new_state(pos, accel)

    # ----- walls and the red box (D7, D18) -------------------------------------
    def confine(self, state: WorldState) -> None:
        if self.arena_half is not None:
            clamp_to_box(state, slice(0, self.n_agents), self.arena_half)
        if self.red_box is not None:
            clamp_to_box(state, self._t, self.red_box)  # red and purple agents alike (D18)

    # ----- rewards, infos, mutation --------------------------------------------
    def evaluate(
        self, state: WorldState, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        c = self.config
        d, t = self._d, self._t
        r = state.radius
        dist = pair_distances(state.pos[:, d], state.pos[:, t])  # [W, D, T]
        touch = dist < r[:, d, None] + r[:, None, t]  # MPE's strict is_collision
        det_hits = touch.sum(2)
        tgt_hits = touch.sum(1)
        det_bonus = touch.sum((1, 2))[:, None] if c.collision_credit == "shared" else det_hits
        eq11 = dist if c.eq11_targets == "all" else dist[:, :, : self.n_red]  # D28
        det_rew = -0.1 * eq11.sum(2) + c.collision_bonus * det_bonus  # Eq. 11 + D16
        tgt_rew = 0.9 * dist.sum(1) - c.collision_bonus * tgt_hits  # Eq. 12 + D16
        penalty = c.target_boundary_penalty  # D27
        if penalty == "always" or (penalty == "open_only" and c.arena == "open"):
            tgt_rew -= boundary_penalty(state.pos[:, t] / self.onset_scale)
        rew = np.concatenate([det_rew, tgt_rew], axis=1)
        infos = {"collisions": np.concatenate([det_hits, tgt_hits], axis=1)}
        if self.n_mut:
            # D19: growth happens after this step's collision test and rewards
            if c.mutation.enabled:
                self._mutate(state, tgt_hits[:, self.n_red :] > 0, rng)
            infos["radius"] = r[:, : self.n_agents].copy()
            infos["mutated"] = state.mutated.copy()
        infos["in_area"] = self.in_area(state)
        if self.red_box is not None:
            infos["in_red_box"] = np.abs(state.pos[:, d]).max(-1) <= self.red_box
        return rew, infos

    def _mutate(self, state: WorldState, hit: np.ndarray, rng: np.random.Generator) -> None:
        m = self.config.mutation
        rows = self.mut
        if m.mode == "cumulative":
            grown = np.minimum(state.radius[:, rows] * m.growth, m.max_radius)
            state.radius[:, rows] = np.where(hit, grown, state.radius[:, rows])
        else:
            new = hit & ~state.mutated[:, rows]
            if m.mode == "random":
                factor = rng.uniform(1.0, m.growth, new.shape)
            else:
                factor = m.growth
            state.radius[:, rows] = np.where(
                new, state.radius[:, rows] * factor, state.radius[:, rows]
            )
        state.mutated[:, rows] |= hit

    def in_area(self, state: WorldState) -> np.ndarray:
        """``[W, A, H]``: does agent a's disc overlap hidden area h."""
        a = self.n_agents
        h = self._h
        return overlaps(state.pos[:, :a], state.radius[:, :a], state.pos[:, h], state.radius[:, h])

    # ----- observations (simple_world_comm orderings, D17 masking) ---------------
    def _observation_columns(self) -> np.ndarray:
        """Per agent, the columns of the feature bank that make up its observation, padded to
        the longest layout: ``[A, max_obs_dim]``. Bank row of agent i: own vel (2), own pos
        (2), landmarks (2L), every agent's masked relative position (2A), every agent's
        masked velocity (2A), in-area flags (H)."""
        a, n_lm, n_hid = self.n_agents, self.n_entities - self.n_agents, len(self.hidden)
        ag, sv = 4 + 2 * n_lm, 4 + 2 * n_lm + 2 * a
        fl = sv + 2 * a
        head = list(range(4 + 2 * n_lm))
        flags = list(range(fl, fl + n_hid))

        def pairs(base, idx):
            return [base + 2 * j + k for j in idx for k in (0, 1)]

        rows = []
        for others in self._others_det:
            rows.append(head + pairs(ag, others) + pairs(sv, self.tgt) + flags)
        for i, others in enumerate(self._others_tgt):
            rows.append(head + pairs(ag, others) + flags + pairs(sv, self._tgt_others[i]))
        width = max(len(r) for r in rows)
        assert [len(r) for r in rows] == self.obs_dims
        return np.array([r + [0] * (width - len(r)) for r in rows])

    def observe(self, state: WorldState, in_area: np.ndarray | None = None) -> list[np.ndarray]:
        a = self.n_agents
        w = state.pos.shape[0]
        ap, av = state.pos[:, :a], state.vel[:, :a]
        if in_area is None:
            in_area = self.in_area(state)
        vis = visibility(in_area, self.config.hidden_rule)[..., None]
        bank = np.concatenate(
            [
                av,
                ap,
                (state.pos[:, a:][:, None] - ap[:, :, None]).reshape(w, a, -1),
                ((ap[:, None] - ap[:, :, None]) * vis).reshape(w, a, -1),  # [W, me, other*2]
                (av[:, None] * vis).reshape(w, a, -1),
                np.where(in_area, 1.0, -1.0),
            ],
            axis=-1,
            dtype=np.float32,
        )
        obs = bank[:, self._rows, self._cols]
        return [obs[:, i, :d] for i, d in enumerate(self.obs_dims)]


def _outside_box(
    rng: np.random.Generator, shape: tuple[int, int], half: float, box: float
) -> np.ndarray:
    """Uniform in the arena but outside the red box (D18), by vectorised rejection."""
    p = rng.uniform(-half, half, shape + (2,))
    bad = (np.abs(p) <= box).all(-1)
    while bad.any():
        p[bad] = rng.uniform(-half, half, (int(bad.sum()), 2))
        bad = (np.abs(p) <= box).all(-1)
    return p
