"""Batched particle-world physics: many worlds as arrays, one step without Python loops.

State arrays are ``[worlds, entities, 2]`` with agents first, then landmarks (MPE's
order). Only agents move; landmarks are static. Numbers and step order follow openai
MPE's ``core.py`` (see ``docs/scenarios.md``); ``integrator="farama"`` follows mpe2.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .config import PhysicsConfig


@dataclass
class WorldState:
    """The mutable state of ``W`` worlds.

    pos, vel: ``[W, E, 2]`` float64; radius: ``[W, E]`` (per world, since purple agents
    grow); accel: ``[W, A]``; comm: ``[W, A, dim_c]`` (simple_world_comm's broadcast);
    mutated: ``[W, A]`` bool; t: steps taken this episode (all worlds in lockstep).
    """

    pos: np.ndarray
    vel: np.ndarray
    radius: np.ndarray
    accel: np.ndarray
    comm: np.ndarray
    mutated: np.ndarray
    t: int = 0

    def copy(self) -> WorldState:
        arrays = {f.name: getattr(self, f.name).copy() for f in fields(self) if f.name != "t"}
        return WorldState(**arrays, t=self.t)


@dataclass(frozen=True)
class Bodies:
    """Static per-entity properties of a scene.

    n_agents: ``A`` (the first ``A`` entities, all movable); n_colliders: the first
    ``C >= A`` entities exert contact forces (agents, then obstacles; MPE's scenes list
    non-colliding landmarks last); max_speed: ``[A]``.
    """

    n_agents: int
    n_colliders: int
    max_speed: np.ndarray
    mass: np.ndarray


def action_force(actions: np.ndarray, accel: np.ndarray, sign: str) -> np.ndarray:
    """Force from 5-vector actions ``[W, A, 5]`` (index 0 is no-op) -> ``[W, A, 2]``.

    openai reads u = (a1 - a2, a3 - a4); Farama (mpe2) flipped it to (a2 - a1, a4 - a3).
    """
    if sign == "openai":
        u = actions[..., 1::2] - actions[..., 2::2]
    else:
        u = actions[..., 2::2] - actions[..., 1::2]
    return u * accel[..., None]


def contact_forces(
    pos: np.ndarray, radius: np.ndarray, bodies: Bodies, physics: PhysicsConfig
) -> np.ndarray:
    """Soft contact force on each agent ``[W, A, 2]`` from every other collider.

    MPE's penetration ``k * logaddexp(0, -(d - (r_a + r_b)) / k)`` acts even between
    discs that do not touch. At d = 0 openai divides by zero; here the direction is 0.
    """
    c = bodies.n_colliders
    p = pos[:, :c]
    r = radius[:, :c]
    delta = p[:, : bodies.n_agents, None] - p[:, None]  # [W, A, C, 2]: agents vs colliders
    dist = np.hypot(delta[..., 0], delta[..., 1])
    k = physics.contact_margin
    pen = np.logaddexp(0.0, (r[:, : bodies.n_agents, None] + r[:, None] - dist) / k)
    scale = np.divide(
        pen * (k * physics.contact_force), dist, out=np.zeros_like(dist), where=dist > 0
    )
    return np.einsum("wac,wack->wak", scale, delta)


def integrate(state: WorldState, force: np.ndarray, bodies: Bodies, physics: PhysicsConfig) -> None:
    """Semi-implicit Euler on the agents, in place; ``force`` is ``[W, A, 2]``."""
    n = bodies.n_agents
    pos = state.pos[:, :n]
    vel = state.vel[:, :n]
    if physics.integrator == "farama":
        pos += vel * physics.dt
    vel *= 1.0 - physics.damping
    vel += (force / bodies.mass[:, None]) * physics.dt
    speed = np.sqrt(vel[..., 0] ** 2 + vel[..., 1] ** 2)
    over = speed > bodies.max_speed
    if over.any():
        # same expression as MPE (v / |v| * max), so parity holds to rounding
        capped = vel / np.where(over, speed, 1.0)[..., None] * bodies.max_speed[:, None]
        vel[:] = np.where(over[..., None], capped, vel)
    if physics.integrator == "openai":
        pos += vel * physics.dt


def clamp_to_box(state: WorldState, rows: slice, half: float) -> None:
    """Hard wall: clamp agents ``rows`` to [-half, half]^2 and zero the outward velocity."""
    p = state.pos[:, rows]  # views: writing them writes the state
    if np.abs(p).max(initial=0.0) <= half:
        return
    v = state.vel[:, rows]
    v[(p > half) & (v > 0)] = 0.0
    v[(p < -half) & (v < 0)] = 0.0
    np.clip(p, -half, half, out=p)


def pair_distances(pos_a: np.ndarray, pos_b: np.ndarray) -> np.ndarray:
    """Euclidean distances ``[W, n, m]`` between point sets ``[W, n, 2]`` and ``[W, m, 2]``."""
    delta = pos_a[:, :, None, :] - pos_b[:, None, :, :]
    return np.hypot(delta[..., 0], delta[..., 1])


def overlaps(pos_a: np.ndarray, r_a: np.ndarray, pos_b: np.ndarray, r_b: np.ndarray) -> np.ndarray:
    """MPE's strict ``is_collision``: ``|p_a - p_b| < r_a + r_b`` for every pair.

    pos_a ``[W, n, 2]``, r_a ``[W, n]``, pos_b ``[W, m, 2]``, r_b ``[W, m]`` -> ``[W, n, m]``.
    """
    return pair_distances(pos_a, pos_b) < r_a[:, :, None] + r_b[:, None, :]
