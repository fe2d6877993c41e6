"""Parity with mpe2 (a test dependency): with the ``farama`` integrator and action sign,
our ``simple_tag`` and ``simple_world_comm`` reproduce mpe2's positions, velocities,
observations and rewards step for step from the same initial state and the same actions
(mpe2's state injected into ours, seeded random actions, 120 steps, tolerance 1e-6).

Setups:

* ``reset``: mpe2's own seeded reset, uniform random actions in [0, 1];
* ``discrete``: the same with ``Discrete`` action spaces (random integers);
* ``collide``: obstacles at known places, adversaries on top of the good agents and
  driven into them, good agents driven into the obstacles (contact forces every step,
  speed caps binding); in ``simple_world_comm`` the good agents start inside the forests
  with one adversary sharing each forest and the others outside, so the hidden-area
  masking, the in-forest flags and the leader's broadcast (random 4-vectors) are all
  exercised.

Free-running runs compare trajectories that were never re-synchronised. The ``collide``
runs keep several bodies jammed together, which is chaotic: the two implementations sum
contact forces in a different order, and that rounding difference grows about tenfold
every ten steps (1e-6 after about 90 steps). Those runs are therefore checked one step
at a time after a free-running prefix: from step 60 on, mpe2's state is injected into
ours again after each comparison (``resync``), so every step is still compared from the
same state and actions. The free 60 steps stay far inside the tolerance (1e-8 at worst).

The last tests prove the check has power: the ``openai`` integrator, or either half of
the farama convention alone, misses mpe2 by far more than the tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from mpe2 import simple_tag_v3, simple_world_comm_v3

from paper_env import VectorEnv
from tests.reference.actions import push, unit

STEPS = 120
ATOL = 1e-6
FREE_PREFIX = 60  # steps of the collide setup compared before re-synchronising
MAKERS = {"simple_tag": simple_tag_v3, "simple_world_comm": simple_world_comm_v3}


# ----- building both sides -------------------------------------------------------------
def _make(scenario: str, seed: int, physics: dict, continuous: bool = True):
    mpe = MAKERS[scenario].parallel_env(continuous_actions=continuous, max_cycles=200)
    mpe.reset(seed=seed)
    raw = mpe.unwrapped
    assert all(a.u_noise is None and a.c_noise is None for a in raw.world.agents)
    ours = VectorEnv(
        scenario,
        n_worlds=1,
        config={"physics": physics, "max_cycles": 200, "continuous_actions": continuous},
        seed=seed,
    )
    ours.reset()
    assert ours.agent_names == mpe.possible_agents
    return mpe, raw, ours


def _inject(raw, ours: VectorEnv) -> list[np.ndarray]:
    """mpe2's world -> our WorldState (positions, velocities, sizes, leader's comm)."""
    state = ours.state.copy()
    world = raw.world
    for i, e in enumerate(world.entities):
        state.pos[0, i] = e.state.p_pos
        state.vel[0, i] = e.state.p_vel
        assert state.radius[0, i] == e.size, f"size of {e.name}"
    for i, agent in enumerate(world.agents):
        assert state.accel[0, i] == agent.accel
        if state.comm.shape[-1]:
            state.comm[0, i] = agent.state.c
    return ours.set_state(state)


def _place(raw, scenario: str, rng: np.random.Generator) -> None:
    """The ``collide`` setup, written into mpe2's world (then injected into ours)."""
    world = raw.world
    adv = [a for a in world.agents if a.adversary]
    good = [a for a in world.agents if not a.adversary]
    if scenario == "simple_tag":
        obstacles = world.landmarks
        spots = [(0.3, 0.0), (-0.35, 0.15)]
        for lm, p in zip(obstacles, spots, strict=False):
            lm.state.p_pos = np.array(p, dtype=float)
        good[0].state.p_pos = np.array([0.3 - 0.24, 0.02])  # touching obstacle 0
        for k, a in enumerate(adv):
            angle = 2 * np.pi * k / len(adv) + 0.3
            a.state.p_pos = good[0].state.p_pos + 0.09 * np.array([np.cos(angle), np.sin(angle)])
    else:
        forests = world.forests
        forest_spots = [(-0.45, 0.4), (0.45, -0.4)]
        for f, p in zip(forests, forest_spots, strict=True):
            f.state.p_pos = np.array(p, dtype=float)
        world.landmarks[0].state.p_pos = np.array([0.0, 0.05])  # the obstacle
        for k, food in enumerate(world.food):
            food.state.p_pos = np.array(forest_spots[k]) + (0.1, 0.1)
        for k, g in enumerate(good):  # each good agent inside its own forest
            g.state.p_pos = np.array(forest_spots[k % 2]) + rng.normal(0, 0.05, 2)
        leader, *others = adv
        leader.state.p_pos = np.array([0.0, 0.35])  # outside both forests, sees all
        for k, a in enumerate(others):
            if k < 2:  # shares a forest with good agent k
                a.state.p_pos = good[k].state.p_pos + rng.normal(0, 0.04, 2)
            else:  # outside, beside the obstacle
                a.state.p_pos = np.array([0.0, -0.22]) + rng.normal(0, 0.01, 2)
    for a in world.agents:
        a.state.p_vel = rng.normal(0, 0.3, 2)


def _quantize(a: np.ndarray) -> np.ndarray:
    """float32 multiples of 2**-12 in [0, 1].

    float32 is the dtype of mpe2's Box, so its wrapper neither warns nor clips; and mpe2
    takes ``a[2] - a[1]`` in float32. On this grid that difference is exact, so both
    sides see the same force (on arbitrary float32 values mpe2 rounds it to float32,
    a 1e-8 difference per step that the chaotic runs would amplify)."""
    return (np.round(np.clip(a, 0.0, 1.0) * 4096) / 4096).astype(np.float32)


def _actions(raw, scenario: str, setup: str, rng: np.random.Generator) -> dict:
    """Seeded actions for every agent (see :func:`_quantize` for their values)."""
    world = raw.world
    out = {}
    if setup == "discrete":  # Discrete(5); the leader's Discrete(20) = 4 words x 5 moves
        return {a.name: int(rng.integers(raw.action_space(a.name).n)) for a in world.agents}
    if setup == "reset":
        for agent in world.agents:
            out[agent.name] = _quantize(rng.random(raw.action_space(agent.name).shape))
        return out
    good = [a for a in world.agents if not a.adversary]
    for agent in world.agents:
        noise = rng.normal(0, 0.2, 5)
        if agent.adversary:
            prey = min(good, key=lambda g: np.linalg.norm(g.state.p_pos - agent.state.p_pos))
            move = push(unit(prey.state.p_pos - agent.state.p_pos), noise, "farama")
        elif scenario == "simple_tag":
            move = push(unit(world.landmarks[0].state.p_pos - agent.state.p_pos), noise, "farama")
        else:  # wander around inside its forest, sometimes out of it
            home = world.forests[good.index(agent) % 2].state.p_pos
            move = push(unit(home - agent.state.p_pos), 2.5 * noise, "farama")
        extra = raw.action_space(agent.name).shape[0] - 5
        full = np.concatenate([move, rng.random(extra)]) if extra else move
        out[agent.name] = _quantize(full)
    return out


def _masked_pairs(raw) -> int:
    """How many (observer, other) slots mpe2 hides this step (simple_world_comm's rule)."""
    world = raw.world
    inside = [[raw.scenario.is_collision(a, f) for f in world.forests] for a in world.agents]
    n = 0
    for i, a in enumerate(world.agents):
        for j in range(len(world.agents)):
            if i == j or a.leader:
                continue
            share = any(x and y for x, y in zip(inside[i], inside[j], strict=True))
            if not share and (any(inside[i]) or any(inside[j])):
                n += 1
    return n


# ----- one run -------------------------------------------------------------------------
def _run(scenario: str, seed: int, setup: str, physics: dict, check: bool) -> dict:
    """Steps mpe2 and ours side by side. ``check``: assert 1e-6 agreement after every
    step; else return the largest deviation of each quantity. Also returns counts of
    what the run exercised (contacts, masked slots, steps with a capture)."""
    mpe, raw, ours = _make(scenario, seed, physics, continuous=setup != "discrete")
    rng = np.random.default_rng(1000 + seed)
    if setup == "collide":
        _place(raw, scenario, rng)
    obs = _inject(raw, ours)
    names = mpe.possible_agents
    world = raw.world
    dev = {"pos": 0.0, "vel": 0.0, "obs": 0.0, "rew": 0.0}
    seen = {"contacts": 0, "masked": 0, "captures": 0, "comm": 0.0}

    def compare(name, got, want, step):
        if check:
            np.testing.assert_allclose(
                got,
                want,
                rtol=0,
                atol=ATOL,
                err_msg=f"{scenario}/{setup} seed {seed} step {step}: {name}",
            )
        else:
            dev[name.split()[0]] = max(dev[name.split()[0]], float(np.max(np.abs(got - want))))

    for i, n in enumerate(names):
        compare(f"obs {n}", obs[i][0], raw.observe(n), -1)
    for step in range(STEPS):
        acts = _actions(raw, scenario, setup, rng)
        m_obs, m_rew, _, m_trunc, _ = mpe.step(acts)
        assert not any(m_trunc.values())
        if setup == "discrete":
            batch = np.array([[acts[n] for n in names]])
        else:
            batch = [acts[n][None].astype(np.float64) for n in names]
        obs, rew, _, trunc, infos = ours.step(batch)
        assert not trunc.any()
        pos = np.array([e.state.p_pos for e in world.entities])
        vel = np.array([e.state.p_vel for e in world.entities])
        compare("pos", ours.state.pos[0], pos, step)
        compare("vel", ours.state.vel[0], vel, step)
        for i, n in enumerate(names):
            compare(f"obs {n}", obs[i][0], m_obs[n], step)
            compare(f"rew {n}", rew[0, i], m_rew[n], step)
        seen["captures"] += int(infos["collisions"].sum() > 0)
        colliders = [e for e in world.entities if e.collide]
        seen["contacts"] += sum(
            raw.scenario.is_collision(a, b)
            for k, a in enumerate(colliders)
            for b in colliders[k + 1 :]
            if a.movable
        )
        if scenario == "simple_world_comm":
            seen["masked"] += _masked_pairs(raw)
            seen["comm"] = max(seen["comm"], float(np.abs(world.agents[0].state.c).max()))
        if setup == "collide" and step >= FREE_PREFIX - 1:
            _inject(raw, ours)  # resync (see the module docstring)
    return {**dev, **seen}


# ----- the parity tests ------------------------------------------------------------------
@pytest.mark.parametrize("setup", ["reset", "collide"])
@pytest.mark.parametrize("seed", [0, 7])
@pytest.mark.parametrize("scenario", ["simple_tag", "simple_world_comm"])
def test_parity_with_mpe2(scenario: str, seed: int, setup: str) -> None:
    out = _run(scenario, seed, setup, {"integrator": "farama"}, check=True)
    if setup == "collide":  # the run must have exercised what it claims to check
        assert out["contacts"] > 50, out
        assert out["captures"] > 10, out
        if scenario == "simple_world_comm":
            assert out["masked"] > 500, out
    if scenario == "simple_world_comm":
        assert out["comm"] > 0.5, out  # the leader's broadcast was live (and observed)


@pytest.mark.parametrize("scenario", ["simple_tag", "simple_world_comm"])
def test_parity_with_mpe2_discrete_actions(scenario: str) -> None:
    """``Discrete`` actions (one-hot moves; the leader's word is ``action // 5``)."""
    out = _run(scenario, 3, "discrete", {"integrator": "farama"}, check=True)
    if scenario == "simple_world_comm":
        assert out["comm"] == 1.0, out  # one-hot words were broadcast


def test_farama_sign_is_the_integrators_default() -> None:
    env = VectorEnv("simple_tag", config={"physics": {"integrator": "farama"}})
    assert env.config.physics.sign == "farama"


@pytest.mark.parametrize(
    "physics",
    [
        {"integrator": "openai"},
        {"integrator": "openai", "action_sign": "farama"},
        {"integrator": "farama", "action_sign": "openai"},
    ],
    ids=["openai", "openai-integrator-only", "openai-sign-only"],
)
@pytest.mark.parametrize("scenario", ["simple_tag", "simple_world_comm"])
def test_parity_check_has_power(scenario: str, physics: dict) -> None:
    """Anything but the full farama convention misses mpe2 far beyond the tolerance."""
    out = _run(scenario, 0, "reset", physics, check=False)
    assert out["pos"] > 1e3 * ATOL, out
    assert out["vel"] > 1e3 * ATOL, out
    assert out["obs"] > 1e3 * ATOL, out
    with pytest.raises(AssertionError):
        _run(scenario, 0, "reset", physics, check=True)
