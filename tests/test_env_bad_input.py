"""Issue 32, item 2: the probes of paper_env that passed silently are refused, each with a
message naming the field and the values it allows (tests/test_env_input.py holds the rest)."""

import re

import numpy as np
import pytest

from paper_env import VectorEnv, make_config, parallel_env

A_PRED = 8  # agents of the prediction scene


# ----- landmark_range behind walls --------------------------------------------------------
@pytest.mark.parametrize(
    ("scenario", "overrides", "message"),
    [
        ("prediction", {"landmark_range": 5.0},
         r"landmark_range \(5.0\) must lie in \(0, 1.0\] with arena='walls' and half_extent "
         r"1.0: obstacles and hidden areas .* would start outside the walls"),
        ("tracking", {"landmark_range": 5.0}, r"landmark_range \(5.0\) must lie in \(0, 1.0\]"),
        ("prediction", {"half_extent": 0.6},  # walls_only: the range stays absolute (0.9)
         r"landmark_range \(0.9\) must lie in \(0, 0.6\] with arena='walls' and half_extent 0.6"),
        ("tracking", {"half_extent": 0.5, "arena_scaling": "layout", "landmark_range": 1.2},
         r"landmark_range \(1.2, 0.6 in the arena's units under arena_scaling='layout'\) must "
         r"lie in \(0, 1.0\] with arena='walls' and half_extent 0.5"),
        ("prediction", {"half_extent": 0.5, "arena_scaling": "uniform", "landmark_range": 1.01},
         r"landmark_range \(1.01, 0.505 in the arena's units under arena_scaling='uniform'\)"),
    ],
)  # fmt: skip
def test_landmark_range_outside_the_walls_is_refused(scenario, overrides, message):
    with pytest.raises(ValueError, match=message):
        make_config(scenario, overrides)
    with pytest.raises(ValueError, match=message):
        parallel_env(scenario, **overrides)


@pytest.mark.parametrize(
    "overrides",
    [
        {"landmark_range": 1.0},  # the centre on the wall is inside
        {"landmark_range": 5.0, "arena": "open"},  # no walls: MPE's plane
        {"half_extent": 0.5, "arena_scaling": "layout"},  # 0.9 x 0.5 (the calibrated scene)
        {"half_extent": 0.5, "arena_scaling": "uniform", "landmark_range": 1.0},
        {"half_extent": 2.0, "landmark_range": 2.0},
    ],
)
def test_landmark_range_inside_the_walls_is_accepted(overrides):
    env = VectorEnv("prediction", config=overrides, seed=0)
    env.reset()
    c = env.scene.config  # absolute units
    landmarks = env.state.pos[:, A_PRED:]
    assert np.abs(landmarks).max() <= c.landmark_range
    if c.arena == "walls":
        assert np.abs(landmarks).max() <= c.half_extent


def test_agent_spawns_stay_inside_the_walls():
    """Agents spawn in [-half_extent, half_extent]^2 (the red box is already refused when it
    is not inside): no start position of any scene lies outside its walls."""
    for scenario, over in [
        ("prediction", {}),
        ("prediction", {"half_extent": 0.5, "arena_scaling": "layout"}),
        ("tracking", {"half_extent": 0.5, "arena_scaling": "uniform"}),
        ("tracking", {"half_extent": 2.0}),
    ]:
        env = VectorEnv(scenario, n_worlds=256, config=over, seed=1)
        env.reset()
        assert np.abs(env.state.pos).max() <= env.scene.config.half_extent


# ----- a step after the episode ended ------------------------------------------------------
def test_vector_env_refuses_a_step_after_truncation_until_reset():
    env = VectorEnv("prediction", n_worlds=2, config={"max_cycles": 2}, seed=0)
    env.reset()
    act = np.full((2, A_PRED, 5), 0.5)
    assert not env.step(act)[3].any()
    assert env.step(act)[3].all()
    before = env.state.copy()
    with pytest.raises(
        RuntimeError,
        match=r"step\(\) called after the episode ended: t = 2 of max_cycles = 2 \(truncated "
        r"came back true\); call reset\(\) to start new episodes",
    ):
        env.step(act)
    assert env.state.t == 2 and np.array_equal(env.state.pos, before.pos)
    env.reset()
    assert env.state.t == 0 and not env.step(act)[3].any()  # usable again after reset


def test_parallel_env_and_vector_env_agree_on_the_end():
    par = parallel_env("tracking", max_cycles=2)
    par.reset(seed=0)
    for _ in range(2):
        par.step({a: np.full(5, 0.5, np.float32) for a in par.agents})
    with pytest.raises(RuntimeError, match="no live agents; call reset"):
        par.step({})
    # shortening max_cycles below the steps taken ends the episode too
    par.reset(seed=0)
    par.step({a: np.full(5, 0.5, np.float32) for a in par.agents})
    par.max_cycles = 1
    with pytest.raises(RuntimeError, match=r"t = 1 of max_cycles = 1 .* call reset\(\)"):
        par.step({a: np.full(5, 0.5, np.float32) for a in par.agents})


def test_a_full_episode_per_reset_is_unchanged():
    """The training loop's use (reset, then max_cycles steps): nothing refused, and the
    same numbers as an env that never refuses a step (t and the RNG are untouched)."""
    env = VectorEnv("tracking", n_worlds=3, seed=4)
    rng = np.random.default_rng(0)
    seen = []
    for _ in range(2):
        env.reset()
        for _ in range(env.max_cycles):
            _, rew, _, trunc, _ = env.step(rng.uniform(0, 1, (3, 7, 5)))
            seen.append(rew)
        assert trunc.all()
    again = VectorEnv("tracking", n_worlds=3, seed=4)
    rng = np.random.default_rng(0)
    for k in range(2 * again.max_cycles):
        if k % again.max_cycles == 0:
            again.reset()
        np.testing.assert_array_equal(again.step(rng.uniform(0, 1, (3, 7, 5)))[1], seen[k])


# ----- set_state ---------------------------------------------------------------------------
def _bad(env, name, value):
    st = env.state.copy()
    arr = getattr(st, name)
    if callable(value):
        value(arr)
    else:
        setattr(st, name, value)
    return st


def _set_nan(arr):
    arr[0, 0, 0] = np.nan


SET_STATE_PROBES = [
    ("pos", _set_nan, r"state.pos must be finite \(no NaN or inf\), got nan at index \[0, 0, 0\]"),
    ("vel", lambda a: a.__setitem__((1, 2, 1), np.inf),
     r"state.vel must be finite \(no NaN or inf\), got inf at index \[1, 2, 1\]"),
    ("radius", lambda a: a.__setitem__((0, 3), np.nan), r"state.radius must be finite"),
    ("accel", lambda a: a.__setitem__((1, 0), -np.inf), r"state.accel must be finite"),
    ("radius", lambda a: a.__setitem__((0, 3), -0.05),
     r"state.radius must be > 0, got minimum -0.05"),
    ("accel", lambda a: a.__setitem__((0, 1), 0.0), r"state.accel must be > 0, got minimum 0.0"),
    ("pos", np.zeros((2, 11, 2), dtype=np.int64),
     r"state.pos must be floating point, got dtype int64"),
    ("mutated", np.zeros((2, 7), dtype=np.int64),
     r"state.mutated must have dtype bool, got int64"),
    ("pos", [[0.0, 0.0]] * 11, r"state.pos must be a numpy array of shape \(2, 11, 2\), got list"),
    ("radius", np.broadcast_to(np.full(11, 0.1), (2, 11)),
     r"state.radius must be writeable \(step\(\) updates it in place\)"),
    ("t", 26, r"state.t must be an integer in \[0, max_cycles\] = \[0, 25\], got 26"),
    ("t", -1, r"state.t must be an integer in \[0, max_cycles\] = \[0, 25\], got -1"),
    ("t", 1.0, r"state.t must be an integer in \[0, max_cycles\]"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "value", "message"), SET_STATE_PROBES)
def test_set_state_refuses_bad_values_and_keeps_the_state(name, value, message):
    env = VectorEnv("tracking", n_worlds=2, seed=0)  # 7 agents, 2 obstacles, 2 hidden areas
    env.reset()
    before = env.state
    with pytest.raises(ValueError, match=message):
        env.set_state(_bad(env, name, value))
    assert env.state is before
    obs = env.step(np.full((2, 7, 5), 0.5))[0]
    assert all(np.isfinite(o).all() for o in obs)


def test_set_state_refuses_what_is_not_a_world_state():
    env = VectorEnv("prediction", seed=0)
    env.reset()
    with pytest.raises(ValueError, match=r"state must be a paper_env.WorldState, got dict"):
        env.set_state({"pos": env.state.pos})


def test_set_state_accepts_a_valid_state_and_numpy_t():
    env = VectorEnv("prediction", config={"max_cycles": 3}, seed=0)
    env.reset()
    st = env.state.copy()
    st.t = np.int64(2)
    env.set_state(st)
    assert env.step(np.full((1, A_PRED, 5), 0.5))[3].all()  # t = 3: the last step
    st = env.state.copy()  # an ended episode's state is accepted; stepping it is not
    env.set_state(st)
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(np.full((1, A_PRED, 5), 0.5))


# ----- counts and seeds --------------------------------------------------------------------
@pytest.mark.parametrize("n", [np.int64(2), np.int32(2), np.uint8(2), 2])
def test_n_worlds_accepts_numpy_integers_as_other_counts_do(n):
    env = VectorEnv("prediction", n_worlds=n, seed=0)
    assert env.n_worlds == 2 and type(env.n_worlds) is int
    obs = env.reset()
    assert obs[0].shape == (2, 36)
    assert env.step(np.full((2, A_PRED, 5), 0.5))[1].shape == (2, A_PRED)


@pytest.mark.parametrize("n", [True, np.bool_(True), 2.0, np.float64(2.0), "2", 0, np.int64(0), -1])
def test_n_worlds_still_refuses_bools_floats_and_less_than_one(n):
    with pytest.raises(
        ValueError, match="n_worlds must be an integer >= 1, got " + re.escape(repr(n))
    ):
        VectorEnv("prediction", n_worlds=n)


@pytest.mark.parametrize("seed", [True, 1.5, np.float64(2.0), -1, "0", [], [1, -2], [0.5]])
def test_bad_seeds_are_refused_by_name(seed):
    message = (
        r"seed must be None, an integer >= 0, a non-empty sequence of them or a numpy "
        r"SeedSequence, BitGenerator or Generator, got "
    )
    with pytest.raises(ValueError, match=message):
        VectorEnv("prediction", seed=seed)
    env = VectorEnv("prediction")
    with pytest.raises(ValueError, match=message):
        env.reset(seed=seed)
    with pytest.raises(ValueError, match=message):
        parallel_env("prediction").reset(seed=seed)


def test_good_seeds_give_the_same_episodes_as_before():
    ints = [VectorEnv("prediction", seed=s).reset()[0] for s in (3, np.int64(3))]
    np.testing.assert_array_equal(ints[0], ints[1])
    seq = np.random.SeedSequence([7, 1])
    a = VectorEnv("prediction", seed=seq).reset()[0]
    b = VectorEnv("prediction", seed=[7, 1]).reset()[0]
    np.testing.assert_array_equal(a, b)
    assert VectorEnv("prediction", seed=np.random.default_rng(0)).reset()[0].shape == (1, 36)


@pytest.mark.parametrize("value", [np.int64(5), 5])
def test_parallel_env_max_cycles_accepts_numpy_integers(value):
    env = parallel_env("prediction")
    env.max_cycles = value
    assert env.max_cycles == 5 and type(env.max_cycles) is int


@pytest.mark.parametrize("value", [True, 5.0, 0])
def test_parallel_env_max_cycles_refuses_bools_floats_and_zero(value):
    env = parallel_env("prediction")
    with pytest.raises(
        ValueError, match="max_cycles must be an integer >= 1, got " + re.escape(repr(value))
    ):
        env.max_cycles = value
