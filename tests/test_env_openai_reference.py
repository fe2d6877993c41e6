"""The batched core (``openai`` integrator and sign, the default) against a per-entity
reference of openai MPE's ``core.py`` (``tests/reference/mpe_openai_core.py``) on the
paper's scenes, with and without walls, for 120 steps of random and colliding actions.

Three worlds are stepped together: a plain reset with uniform random actions; a
pile-up (detectors on top of targets beside an obstacle, all driven into each other and
into the obstacles); and a push against the walls (and, in the prediction scene, red
agents against the red box). Positions, velocities, sizes (tracking's purple agents grow,
D19) and rewards (Eq. 11 / 12 + D16) must agree to 1e-9 after every step.

Worlds 0 and 2 run free for all steps (the reference never sees our state again). The
pile-up is chaotic: bodies jammed against several others at once amplify a rounding
difference (the two sum the contact forces in a different order) about tenfold every ten
steps, from 1e-16 to 1e-2 in 100 steps, which no change of summation order can avoid. So
world 1 is checked step by step from the same state: after each comparison the
reference takes our state (to the last bit) and the next step starts from it.
"""

from __future__ import annotations

import numpy as np
import pytest

from paper_env import VectorEnv
from tests.reference.actions import push, unit
from tests.reference.mpe_openai_core import confine, from_scene, is_collision

STEPS = 120
ATOL = 1e-9
N_WORLDS = 3
RESYNC = (1,)  # the chaotic pile-up: compared one step at a time from the same state


def _pile_up(env: VectorEnv, state, w: int, rng: np.random.Generator) -> None:
    """World ``w``: obstacles at known spots, every target beside obstacle 0, every
    detector almost on top of a target (so contact forces are large from step 1)."""
    s = env.scene
    obs0, obs1 = s.obstacles[0], s.obstacles[1]
    state.pos[w, obs0] = (0.45, 0.0)  # at the red box's edge in the prediction scene
    state.pos[w, obs1] = (-0.45, 0.1)
    for j, t in enumerate(s.tgt):
        state.pos[w, t] = (0.2, 0.08 * j - 0.12) + rng.normal(0, 0.01, 2)
    for j, d in enumerate(s.det):
        t = s.tgt[j % len(s.tgt)]
        state.pos[w, d] = state.pos[w, t] + rng.normal(0, 0.02, 2)
    if s.red_box is not None:  # detectors must start outside the box, right at its edge
        for j, d in enumerate(s.det):
            state.pos[w, d] = (0.56, 0.08 * j - 0.12) + rng.normal(0, 0.005, 2)
    state.vel[w, : s.n_agents] = rng.normal(0, 0.5, (s.n_agents, 2))


def _walls(env: VectorEnv, state, w: int, rng: np.random.Generator) -> None:
    """World ``w``: agents near the walls (and red agents near the red box's edge)."""
    s = env.scene
    for i in range(s.n_agents):
        state.pos[w, i] = rng.choice([-0.93, 0.93], 2) + rng.normal(0, 0.02, 2)
    if s.red_box is not None:
        for t in s.tgt:
            state.pos[w, t] = rng.choice([-0.45, 0.45], 2) + rng.normal(0, 0.02, 2)
    state.vel[w, : s.n_agents] = rng.normal(0, 1.0, (s.n_agents, 2))


def _policy(env: VectorEnv, pos: np.ndarray, w: int, rng: np.random.Generator) -> np.ndarray:
    """Actions ``[A, 5]`` for world ``w`` (0: uniform random; 1: chase and ram; 2: walls)."""
    s = env.scene
    a = s.n_agents
    if w == 0:
        return rng.random((a, 5))
    noise = rng.normal(0, 0.15, (a, 5))
    out = np.empty((a, 5))
    for i in range(a):
        if w == 1 and i in s.det:
            tgt = s.tgt[np.argmin(np.linalg.norm(pos[s.tgt] - pos[i], axis=1))]
            direction = unit(pos[tgt] - pos[i])
        elif w == 1:
            direction = unit(pos[s.obstacles[i % len(s.obstacles)]] - pos[i])
        else:
            direction = np.sign(pos[i]) * (1.0 if rng.random() < 0.8 else -1.0)
        out[i] = push(direction, noise[i], "openai")
    return out


def _reference_rewards(env: VectorEnv, ref, arena_open: bool) -> np.ndarray:
    """Eq. 11 / Eq. 12 + D16 with individual credit, per entity, from the reference."""
    s = env.scene
    ents = ref.entities
    bonus = env.config.collision_bonus
    rew = np.zeros(s.n_agents)
    for d in s.det:
        for t in s.tgt:
            dist = np.sqrt(np.sum(np.square(ents[d].pos - ents[t].pos)))
            hit = is_collision(ents[d], ents[t])
            rew[d] += -0.1 * dist + (bonus if hit else 0.0)
            rew[t] += 0.9 * dist - (bonus if hit else 0.0)
    if arena_open:
        for t in s.tgt:
            for axis in range(2):
                x = abs(ents[t].pos[axis])
                if x < 0.9:
                    pen = 0.0
                elif x < 1.0:
                    pen = (x - 0.9) * 10
                else:
                    pen = min(np.exp(2 * x - 2), 10)
                rew[t] -= pen
    return rew


def _reference_mutation(env: VectorEnv, ref, mutated: np.ndarray) -> None:
    """D19 'once': a purple agent touched by a detector doubles its size, first time only
    (the test uses the size before growth, as the rewards did)."""
    s = env.scene
    growth = env.config.mutation.growth
    hits = [any(is_collision(ref.entities[d], ref.entities[m]) for d in s.det) for m in s.mut]
    for m, hit in zip(s.mut, hits, strict=True):
        if hit and not mutated[m]:
            ref.entities[m].size *= growth
        mutated[m] |= hit


def _check_against_reference(scenario: str, arena: str, physics: dict | None = None) -> None:
    config = {"arena": arena, "max_cycles": 500, "physics": physics or {}}
    env = VectorEnv(scenario, n_worlds=N_WORLDS, config=config, seed=11)
    rng = np.random.default_rng(123)
    env.reset()
    state = env.state
    _pile_up(env, state, 1, rng)
    _walls(env, state, 2, rng)
    env.set_state(state)

    s = env.scene
    half = env.config.half_extent
    refs = [from_scene(s, state, w) for w in range(N_WORLDS)]
    mutated = [np.zeros(s.n_agents, dtype=bool) for _ in range(N_WORLDS)]
    contacts = np.zeros(N_WORLDS, dtype=int)
    clamps = 0

    for step in range(STEPS):
        actions = np.stack([_policy(env, state.pos[w], w, rng) for w in range(N_WORLDS)])
        _, rewards, _, _, infos = env.step(actions)
        for w, ref in enumerate(refs):
            ref.set_actions(actions[w])
            ref.step()
            if arena == "walls":
                confine(ref.agents, half)
            if s.red_box is not None:
                confine([ref.agents[t] for t in s.tgt], s.red_box)
            want_rew = _reference_rewards(env, ref, arena == "open")
            if s.n_mut and env.config.mutation.enabled:
                _reference_mutation(env, ref, mutated[w])
            pos = np.array([e.pos for e in ref.entities])
            vel = np.array([e.vel for e in ref.entities])
            size = np.array([e.size for e in ref.entities])
            where = f"{scenario}/{arena} world {w} step {step}"
            np.testing.assert_allclose(env.state.pos[w], pos, rtol=0, atol=ATOL, err_msg=where)
            np.testing.assert_allclose(env.state.vel[w], vel, rtol=0, atol=ATOL, err_msg=where)
            np.testing.assert_allclose(env.state.radius[w], size, rtol=0, atol=0, err_msg=where)
            np.testing.assert_allclose(rewards[w], want_rew, rtol=0, atol=ATOL, err_msg=where)
            if w in RESYNC:
                for e, p, v in zip(ref.entities, env.state.pos[w], env.state.vel[w], strict=True):
                    e.pos, e.vel = p.copy(), v.copy()
            for i, a in enumerate(ref.agents):
                for b in ref.entities[i + 1 :]:
                    contacts[w] += b.collide and is_collision(a, b)
            limit = [half] * s.n_agents if arena == "walls" else [np.inf] * s.n_agents
            if s.red_box is not None:
                for t in s.tgt:
                    limit[t] = s.red_box
            clamps += sum(
                np.abs(e.pos).max() == lim for e, lim in zip(ref.agents, limit, strict=True)
            )
        assert infos["collisions"].shape == (N_WORLDS, s.n_agents)

    # the run must have exercised what it claims to check
    assert contacts[1] > 100, f"overlapping pairs per world {contacts}: too few collisions"
    assert contacts[[0, 2]].sum() > 0, f"no free-running world collided {contacts}"
    if arena == "walls" or s.red_box is not None:
        assert clamps > 20, f"only {clamps} wall clamps: the walls were not exercised"
    if s.n_mut and env.config.mutation.enabled:
        assert env.state.mutated.any(), "no purple agent grew: mutation was not exercised"


@pytest.mark.parametrize("arena", ["walls", "open"])
@pytest.mark.parametrize("scenario", ["prediction", "tracking"])
def test_openai_core_matches_per_entity_reference(scenario: str, arena: str) -> None:
    env = VectorEnv(scenario)
    assert env.config.physics.integrator == "openai"  # the default is the one PARL ran on
    assert env.config.physics.sign == "openai"
    _check_against_reference(scenario, arena)


@pytest.mark.parametrize(
    "physics",
    [{"integrator": "farama"}, {"action_sign": "farama"}],
    ids=["farama-integrator", "farama-sign"],
)
def test_reference_check_has_power(physics: dict) -> None:
    """Either half of the farama convention misses the openai reference."""
    with pytest.raises(AssertionError, match="Not equal to tolerance"):
        _check_against_reference("prediction", "open", physics)
