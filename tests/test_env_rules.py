"""The paper-specific rules of paper_env: hidden areas (D17), obstacles, walls (D7), the red
box (D18), mutation (D19) and the Eq. 11 / Eq. 12 rewards with the collision term (D16)."""

import numpy as np
import pytest

from paper_env import VectorEnv

A_PRED = 8  # 4 detectors + 4 interferers; landmarks: obstacle_0, obstacle_1, hidden_0, hidden_1
PARKED = [(-0.7 + 0.2 * i, -0.95) for i in range(8)]  # a row inside the walls, out of the way


def _scene(scenario="prediction", **overrides):
    env = VectorEnv(scenario, config=overrides, seed=0)
    env.reset()
    st = env.state
    a = env.n_agents
    st.pos[0, :a] = PARKED[:a]
    st.pos[0, a] = (-0.9, 0.9)  # obstacles out of the way
    st.pos[0, a + 1] = (0.9, 0.9)
    st.pos[0, a + 2] = (0.5, 0.5)  # hidden_0
    st.pos[0, a + 3] = (-0.5, -0.5)  # hidden_1
    return env, st


# detector_0 obs: vel 0:2, pos 2:4, landmarks 4:12, others 12:26 (d1 d2 d3 i0 i1 i2 i3),
# targets' velocities 26:34 (i0..i3), in-area flags 34:36.
DET_SEES_I0 = slice(18, 20)
DET_VEL_I0 = slice(26, 28)
DET_FLAGS = slice(34, 36)
# interferer_0 obs: vel, pos, landmarks 4:12, others 12:26 (d0 d1 d2 d3 i1 i2 i3),
# flags 26:28, other targets' velocities 28:34.
I0_SEES_D0 = slice(12, 14)


def _masks(rule, d0, i0):
    env, st = _scene(arena="open", red_box=None, hidden_rule=rule)
    st.pos[0, 0], st.pos[0, 4] = d0, i0
    st.vel[0, 4] = (0.3, -0.2)
    obs = env.set_state(st)
    det, tgt = obs[0][0], obs[4][0]
    det_sees = bool(np.any(det[DET_SEES_I0] != 0))
    if det_sees:
        np.testing.assert_allclose(det[DET_SEES_I0], np.subtract(i0, d0), atol=1e-6)
        np.testing.assert_allclose(det[DET_VEL_I0], (0.3, -0.2), atol=1e-6)
    else:
        assert np.all(det[DET_VEL_I0] == 0)
    return det_sees, bool(np.any(tgt[I0_SEES_D0] != 0)), det[DET_FLAGS]


@pytest.mark.parametrize(
    ("rule", "d0", "i0", "expected"),
    [
        ("symmetric", (0.0, 0.0), (0.2, -0.1), (True, True)),  # neither in an area
        ("symmetric", (0.5, 0.5), (0.0, 0.0), (False, False)),  # detector hidden: both ways
        ("symmetric", (0.0, 0.0), (0.5, 0.5), (False, False)),  # target hidden: both ways
        ("symmetric", (0.45, 0.5), (0.55, 0.5), (True, True)),  # shared area
        ("symmetric", (0.5, 0.5), (-0.5, -0.5), (False, False)),  # two different areas
        ("outside_only", (0.5, 0.5), (0.0, 0.0), (True, False)),  # inside sees out only
        ("outside_only", (0.0, 0.0), (0.5, 0.5), (False, True)),
        ("outside_only", (0.45, 0.5), (0.55, 0.5), (True, True)),
        ("outside_only", (0.5, 0.5), (-0.5, -0.5), (False, False)),
    ],
)
def test_hidden_area_masking(rule, d0, i0, expected):
    det_sees, tgt_sees, _ = _masks(rule, d0, i0)
    assert (det_sees, tgt_sees) == expected


def test_in_area_flags_and_disc_overlap():
    # a disc is in the area when it overlaps it: 0.3 + 0.075 reaches past the area's edge
    _, _, flags = _masks("symmetric", (0.5 + 0.37, 0.5), (0.0, 0.0))
    np.testing.assert_array_equal(flags, [1, -1])
    _, _, flags = _masks("symmetric", (0.5 + 0.38, 0.5), (0.0, 0.0))
    np.testing.assert_array_equal(flags, [-1, -1])


@pytest.mark.parametrize("who", [0, 4])  # a detector and an interferer
def test_obstacles_are_effectively_impassable(who):
    # 120 steps: one episode longer than the default 25 (a step after the end is refused)
    env, st = _scene(arena="open", red_box=None, accel=4.5, max_cycles=120)
    st.pos[0, who] = (-0.6, 0.0)
    st.pos[0, A_PRED] = (0.0, 0.0)
    env.set_state(st)
    push = np.zeros((1, A_PRED, 5))
    push[0, :, 1] = 1.0  # openai sign: +x at full force
    contact = env.state.radius[0, who] + 0.2
    dists = []
    for _ in range(120):
        env.step(push)
        dists.append(np.linalg.norm(env.state.pos[0, who] - env.state.pos[0, A_PRED]))
        assert env.state.pos[0, who, 0] < 0.0  # never passes the obstacle's centre
    # documented in REPRODUCIBILITY.md: at most one step of top-speed travel plus the
    # equilibrium overlap on impact (< 0.15), settling about accel / contact_force inside
    assert min(dists) > contact - 0.15
    assert abs(dists[-1] - (contact - 4.5 / 100)) < 0.01


def test_walls_clamp_position_and_outward_velocity():
    env, st = _scene(max_cycles=30)
    st.pos[0, 0] = (0.9, -0.7)
    env.set_state(st)
    push = np.zeros((1, A_PRED, 5))
    push[0, 0, [1, 4]] = 1.0  # +x and -y
    for _ in range(30):
        env.step(push)
        assert np.all(np.abs(env.state.pos[0, :A_PRED]) <= 1.0)
    np.testing.assert_allclose(env.state.pos[0, 0], (1.0, -1.0))
    np.testing.assert_array_equal(env.state.vel[0, 0], (0.0, 0.0))


def test_open_arena_has_no_walls():
    env, st = _scene(arena="open", red_box=None)
    st.pos[0, 0] = (0.95, 0.0)
    env.set_state(st)
    push = np.zeros((1, A_PRED, 5))
    push[0, 0, 1] = 1.0
    for _ in range(5):
        env.step(push)
    assert env.state.pos[0, 0, 0] > 1.2


def test_red_box_confines_red_agents_and_spawns():
    env, st = _scene()
    st.pos[0, 4:8] = [(0.4, 0.0), (-0.4, 0.0), (0.0, 0.4), (0.0, -0.4)]
    env.set_state(st)
    push = np.zeros((1, A_PRED, 5))
    push[0, 4:8, 1] = 1.0
    push[0, 5, 1], push[0, 5, 2] = 0.0, 1.0  # -x
    for _ in range(20):
        _, _, _, _, info = env.step(push)
        assert np.all(np.abs(env.state.pos[0, 4:8]) <= 0.5)
    assert env.state.pos[0, 4, 0] == 0.5 and env.state.pos[0, 5, 0] == -0.5
    assert env.state.vel[0, 4, 0] == 0.0
    assert not info["in_red_box"][0].any()  # detectors are far away
    many = VectorEnv("prediction", n_worlds=500, seed=1)
    many.reset()
    p = many.state.pos
    assert np.all(np.abs(p[:, 4:8]) <= 0.5)
    assert not np.any(np.all(np.abs(p[:, :4]) <= 0.5, axis=-1))
    assert np.all(np.abs(p[:, 8:]) <= 0.9)


def test_in_red_box_flag():
    env, st = _scene()
    st.pos[0, 1] = (0.1, -0.2)
    env.set_state(st)
    _, _, _, _, info = env.step(np.zeros((1, A_PRED, 5)))
    np.testing.assert_array_equal(info["in_red_box"][0], [False, True, False, False])


# ----- mutation (D19): tracking scene, agents d0..d3, i0, m0 (index 5), m1 (index 6) ------
def _tracking(**mutation):
    env, st = _scene("tracking", mutation=mutation)
    st.pos[0, 0] = (0.0, 0.0)  # detector_0 touches mutable_0 (0.1 < 0.075 + 0.05)
    st.pos[0, 5] = (0.1, 0.0)
    st.pos[0, 1] = (0.1, 0.16)  # detector_1: 0.16 > 0.125 now, < 0.175 after growth
    env.set_state(st)
    return env


# detector_0 pushes +x into mutable_0, which pushes back (-x): the contact persists
STILL = np.zeros((1, 7, 5))
STILL[0, 0, 1] = STILL[0, 5, 2] = 1.0


def test_mutation_once_after_the_collision_test():
    env = _tracking()
    still = STILL
    _, _, _, _, info = env.step(still)
    # the collision test of this step used the size before growth
    pos, r0 = env.state.pos[0], 0.05
    assert np.linalg.norm(pos[1] - pos[5]) > 0.075 + r0
    assert info["collisions"][0, 1] == 0 and info["collisions"][0, 0] == 1
    assert info["collisions"][0, 5] == 1
    assert info["mutated"][0, 5] and not info["mutated"][0, 6]
    assert info["radius"][0, 5] == pytest.approx(0.1) and info["radius"][0, 6] == 0.05
    # the next step tests with the grown size (detector_1 now pushes down into it), and the
    # size does not grow again
    push = still.copy()
    push[0, 1, 4] = 1.0
    _, _, _, _, info = env.step(push)
    assert np.linalg.norm(env.state.pos[0, 1] - env.state.pos[0, 5]) < 0.075 + 0.1
    assert info["collisions"][0, 1] == 1
    assert info["radius"][0, 5] == pytest.approx(0.1)
    env.reset()
    assert env.state.radius[0, 5] == 0.05 and not env.state.mutated.any()


def test_mutation_modes():
    env = _tracking(mode="cumulative", growth=1.5, max_radius=0.1)
    still = STILL
    radii = [env.step(still)[4]["radius"][0, 5] for _ in range(3)]
    assert radii[0] == pytest.approx(0.075) and radii[-1] == pytest.approx(0.1)
    env = _tracking(mode="random", growth=3.0)
    r = env.step(still)[4]["radius"][0, 5]
    assert 0.05 <= r <= 0.15
    env = _tracking(enabled=False)
    info = env.step(still)[4]
    assert info["radius"][0, 5] == 0.05 and not info["mutated"][0, 5]


# ----- rewards: Eq. 11 / Eq. 12 plus the collision term (D16) --------------------------
def _hand_rewards(pos, radius, n_det, bonus, credit, open_arena):
    a = len(radius)
    det, tgt = range(n_det), range(n_det, a)
    touch = {(d, t): np.hypot(*(pos[d] - pos[t])) < radius[d] + radius[t] for d in det for t in tgt}
    out = []
    for d in det:
        r = -0.1 * sum(np.hypot(*(pos[d] - pos[t])) for t in tgt)  # Eq. 11
        r += bonus * (sum(touch.values()) if credit == "shared" else sum(touch[d, t] for t in tgt))
        out.append(r)
    for t in tgt:
        r = 0.9 * sum(np.hypot(*(pos[d] - pos[t])) for d in det)  # Eq. 12
        r -= bonus * sum(touch[d, t] for d in det)
        if open_arena:
            for x in np.abs(pos[t]):
                r -= 0 if x < 0.9 else (x - 0.9) * 10 if x < 1.0 else min(np.exp(2 * x - 2), 10)
        out.append(r)
    return np.array(out)


@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [
        ("prediction", {}),
        ("prediction", {"collision_credit": "shared", "collision_bonus": 3.0}),
        ("tracking", {"arena": "open"}),
        ("tracking", {"collision_bonus": 0.0}),
    ],
)
def test_rewards_equal_hand_computation(scenario, overrides):
    env = VectorEnv(scenario, config=overrides, seed=5)
    env.reset()
    a = env.n_agents
    st = env.state
    rng = np.random.default_rng(0)
    # crowd everyone near the origin so that contacts happen
    st.pos[0, :a] = rng.uniform(-0.15, 0.15, (a, 2))
    if overrides.get("arena") == "open":
        st.pos[0, 4] = (1.05, -0.95)  # a target in the boundary-penalty band
    env.set_state(st)
    seen_contact = False
    for _ in range(10):
        radius_before = env.state.radius[0, :a].copy()
        _, rew, _, _, info = env.step(rng.uniform(0, 1, (1, a, 5)))
        c = env.config
        expected = _hand_rewards(env.state.pos[0, :a], radius_before, 4, c.collision_bonus,
                                 c.collision_credit, c.arena == "open")  # fmt: skip
        np.testing.assert_allclose(rew[0], expected, rtol=1e-12, atol=1e-12)
        seen_contact |= info["collisions"][0].any()
    assert seen_contact
