"""A plain per-entity reference of openai MPE's ``multiagent/core.py`` world step.

Written the way openai wrote it: Python loops over entities and over entity pairs, one
small 2-vector per entity. It is the yardstick for ``paper_env``'s batched core (the
``openai`` integrator and action sign) in ``tests/test_env_openai_reference.py`` and the
"per-entity reference" of the speed benchmark (``python -m tests.benchmarks.env``).

One step, as openai's ``World.step``:

1. ``apply_action_force``: ``p_force[i] = u_i`` for every movable agent, where the
   continuous 5-vector action is read as openai's ``environment.py`` does with a
   discrete action space: ``u = accel * (a[1] - a[2], a[3] - a[4])`` (no motor noise);
2. ``apply_environment_force``: for every pair ``a < b`` of entities,
   ``get_collision_force`` (soft contact, ``k * logaddexp(0, -(d - d_min) / k)``), +F to
   ``a`` and -F to ``b`` when they are movable;
3. ``integrate_state`` (openai order): ``v *= 1 - damping``; ``v += F / m * dt``;
   clamp ``|v|`` to ``max_speed``; ``p += v * dt`` (the new velocity).

``paper_env`` adds hard walls after the step (D7, D18); :func:`confine` is the same rule
written per entity and per axis: clamp the position to ``[-half, half]`` and zero the
velocity component that points outward.
"""

from __future__ import annotations

import numpy as np


class Entity:
    """One agent or landmark: state (``pos``, ``vel``) and openai's properties."""

    def __init__(
        self,
        pos,
        vel,
        size: float,
        movable: bool,
        collide: bool,
        max_speed: float | None = None,
        accel: float | None = None,
        mass: float = 1.0,
    ) -> None:
        self.pos = np.array(pos, dtype=np.float64)
        self.vel = np.array(vel, dtype=np.float64)
        self.size = float(size)
        self.movable = bool(movable)
        self.collide = bool(collide)
        self.max_speed = None if max_speed is None else float(max_speed)
        self.accel = None if accel is None else float(accel)
        self.mass = float(mass)
        self.u = np.zeros(2)  # the physical action (a force), set by set_action


class World:
    """openai's ``World``: agents first, then landmarks, stepped one entity at a time."""

    def __init__(
        self,
        agents: list[Entity],
        landmarks: list[Entity],
        dt: float = 0.1,
        damping: float = 0.25,
        contact_force: float = 100.0,
        contact_margin: float = 1e-3,
    ) -> None:
        self.agents = agents
        self.landmarks = landmarks
        self.dt = dt
        self.damping = damping
        self.contact_force = contact_force
        self.contact_margin = contact_margin

    @property
    def entities(self) -> list[Entity]:
        return self.agents + self.landmarks

    # --- actions (openai environment.py, discrete action space, continuous input) ----
    def set_action(self, agent: Entity, action) -> None:
        """``u = accel * (a[1] - a[2], a[3] - a[4])`` (index 0 is the no-op)."""
        u = np.zeros(2)
        u[0] += action[1] - action[2]
        u[1] += action[3] - action[4]
        sensitivity = 5.0 if agent.accel is None else agent.accel
        agent.u = u * sensitivity

    def set_actions(self, actions) -> None:
        for agent, action in zip(self.agents, actions, strict=True):
            self.set_action(agent, action)

    # --- core.py ------------------------------------------------------------------------
    def step(self) -> None:
        p_force = [None] * len(self.entities)
        p_force = self.apply_action_force(p_force)
        p_force = self.apply_environment_force(p_force)
        self.integrate_state(p_force)

    def apply_action_force(self, p_force: list) -> list:
        for i, agent in enumerate(self.agents):
            if agent.movable:
                p_force[i] = agent.u + 0.0  # openai adds motor noise here (u_noise None: 0)
        return p_force

    def apply_environment_force(self, p_force: list) -> list:
        entities = self.entities
        for a, entity_a in enumerate(entities):
            for b, entity_b in enumerate(entities):
                if b <= a:
                    continue
                f_a, f_b = self.get_collision_force(entity_a, entity_b)
                if f_a is not None:
                    if p_force[a] is None:
                        p_force[a] = 0.0
                    p_force[a] = f_a + p_force[a]
                if f_b is not None:
                    if p_force[b] is None:
                        p_force[b] = 0.0
                    p_force[b] = f_b + p_force[b]
        return p_force

    def integrate_state(self, p_force: list) -> None:
        for i, entity in enumerate(self.entities):
            if not entity.movable:
                continue
            entity.vel = entity.vel * (1 - self.damping)
            if p_force[i] is not None:
                entity.vel += (p_force[i] / entity.mass) * self.dt
            if entity.max_speed is not None:
                speed = np.sqrt(np.square(entity.vel[0]) + np.square(entity.vel[1]))
                if speed > entity.max_speed:
                    entity.vel = (
                        entity.vel
                        / np.sqrt(np.square(entity.vel[0]) + np.square(entity.vel[1]))
                        * entity.max_speed
                    )
            entity.pos += entity.vel * self.dt

    def get_collision_force(self, entity_a: Entity, entity_b: Entity):
        if (not entity_a.collide) or (not entity_b.collide):
            return [None, None]  # not a collider
        if entity_a is entity_b:
            return [None, None]  # don't collide against itself
        delta_pos = entity_a.pos - entity_b.pos
        dist = np.sqrt(np.sum(np.square(delta_pos)))
        dist_min = entity_a.size + entity_b.size
        k = self.contact_margin
        penetration = np.logaddexp(0, -(dist - dist_min) / k) * k
        force = self.contact_force * delta_pos / dist * penetration
        force_a = +force if entity_a.movable else None
        force_b = -force if entity_b.movable else None
        return [force_a, force_b]


# --- paper_env's hard walls (D7) and red box (D18), per entity ---------------------------
def confine(entities: list[Entity], half: float) -> None:
    """Clamp each entity's position to ``[-half, half]^2``; zero the outward velocity."""
    for entity in entities:
        for axis in range(2):
            if entity.pos[axis] > half:
                entity.pos[axis] = half
                if entity.vel[axis] > 0:
                    entity.vel[axis] = 0.0
            elif entity.pos[axis] < -half:
                entity.pos[axis] = -half
                if entity.vel[axis] < 0:
                    entity.vel[axis] = 0.0


def is_collision(a: Entity, b: Entity) -> bool:
    """MPE scenarios' strict overlap test."""
    delta_pos = a.pos - b.pos
    dist = np.sqrt(np.sum(np.square(delta_pos)))
    return bool(dist < a.size + b.size)


def build_world(
    pos,
    vel,
    size,
    n_agents: int,
    colliders,
    max_speed,
    accel,
    physics=None,
) -> World:
    """A reference world from arrays: ``pos``/``vel`` ``[E, 2]``, ``size`` ``[E]``, the
    first ``n_agents`` entities movable agents with ``max_speed``/``accel`` ``[A]``
    (``inf`` max speed = none), ``colliders`` the indices of entities with ``collide``.
    ``physics`` (anything with ``dt``, ``damping``, ``contact_force``, ``contact_margin``)
    overrides openai's constants."""
    colliders = {int(i) for i in np.asarray(colliders)}
    entities = []
    for i in range(len(size)):
        agent = i < n_agents
        ms = float(max_speed[i]) if agent and np.isfinite(max_speed[i]) else None
        entities.append(
            Entity(
                pos[i],
                vel[i],
                size[i],
                movable=agent,
                collide=i in colliders,
                max_speed=ms,
                accel=float(accel[i]) if agent else None,
            )
        )
    kwargs = {}
    if physics is not None:
        kwargs = {
            "dt": physics.dt,
            "damping": physics.damping,
            "contact_force": physics.contact_force,
            "contact_margin": physics.contact_margin,
        }
    return World(entities[:n_agents], entities[n_agents:], **kwargs)


def from_scene(scene, state, w: int = 0) -> World:
    """A reference world copied from world ``w`` of a ``paper_env`` scene and state.

    Reads only plain attributes: the scene's ``bodies`` (``n_agents``, ``max_speed`` and
    either ``colliders`` indices or a count ``n_colliders`` of leading colliders), its
    ``config.physics``, and the state's ``pos``, ``vel``, ``radius``, ``accel``."""
    bodies = scene.bodies
    colliders = getattr(bodies, "colliders", None)
    if colliders is None:
        colliders = np.arange(bodies.n_colliders)
    return build_world(
        state.pos[w],
        state.vel[w],
        state.radius[w],
        bodies.n_agents,
        colliders,
        bodies.max_speed,
        state.accel[w],
        scene.config.physics,
    )
