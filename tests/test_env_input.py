"""Bad input is rejected with a message naming the problem, and the env state is unchanged."""

import numpy as np
import pytest

from paper_env import VectorEnv, make_config, parallel_env


def _snapshot(env):
    s = env._vec.state if hasattr(env, "_vec") else env.state
    return s.copy()


def _assert_same(a, b):
    for name in ("pos", "vel", "radius", "accel", "comm", "mutated"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.t == b.t


def _good_actions(env):
    return {a: np.full(5, 0.5, dtype=np.float32) for a in env.agents}


BAD_DICT_ACTIONS = [
    ({"detector_0": np.zeros(4, np.float32)}, "shape"),
    ({"detector_0": np.zeros((1, 5), np.float32)}, "shape"),
    ({"detector_0": np.array([0, 1, 0, 0, 0])}, "floating point"),
    ({"detector_0": np.array(["a"] * 5)}, "floating point"),
    ({"detector_0": np.array([np.nan, 0, 0, 0, 0], np.float32)}, "NaN or infinite"),
    ({"detector_0": np.array([np.inf, 0, 0, 0, 0], np.float32)}, "NaN or infinite"),
    ({"detector_0": np.array([1.5, 0, 0, 0, 0], np.float32)}, r"\[0, 1\]"),
    ({"detector_0": np.array([-0.1, 0, 0, 0, 0], np.float32)}, r"\[0, 1\]"),
    ({"spy_0": np.zeros(5, np.float32)}, "unknown agent name"),
]


@pytest.mark.parametrize(("patch", "message"), BAD_DICT_ACTIONS)
def test_parallel_env_rejects_bad_actions_without_changing_state(patch, message):
    env = parallel_env("prediction")
    env.reset(seed=0)
    env.step(_good_actions(env))
    before = _snapshot(env)
    actions = _good_actions(env)
    actions.update(patch)
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    _assert_same(before, _snapshot(env))
    env.step(_good_actions(env))  # still usable


def test_missing_agent_and_non_dict_actions():
    env = parallel_env("tracking")
    env.reset(seed=0)
    actions = _good_actions(env)
    del actions["mutable_1"]
    with pytest.raises(ValueError, match=r"missing actions for agent\(s\) \['mutable_1'\]"):
        env.step(actions)
    with pytest.raises(ValueError, match="must be a dict"):
        env.step([np.zeros(5)] * 7)


def test_discrete_actions_validated():
    env = parallel_env("prediction", continuous_actions=False)
    env.reset(seed=0)
    before = _snapshot(env)
    for bad, msg in [(5, r"lie in \[0, n\)"), (-1, r"lie in \[0, n\)"), (1.0, "integer scalar")]:
        actions = {a: 0 for a in env.agents}
        actions["detector_1"] = bad
        with pytest.raises(ValueError, match=msg):
            env.step(actions)
    _assert_same(before, _snapshot(env))


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((2, 8, 5)), r"shape \(3, 8, 5\)"),
        (np.zeros((3, 8, 5), dtype=np.int64), "floating point"),
        (np.full((3, 8, 5), np.nan), "NaN"),
        (np.full((3, 8, 5), 2.0), r"\[0, 1\]"),
    ],
)
def test_vector_env_rejects_bad_actions(actions, message):
    env = VectorEnv("prediction", n_worlds=3, seed=0)
    env.reset()
    before = env.state.copy()
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    _assert_same(before, env.state)


def test_world_comm_needs_per_agent_list():
    env = VectorEnv("simple_world_comm", seed=0)
    env.reset()
    with pytest.raises(ValueError, match="pass a list"):
        env.step(np.zeros((1, 6, 5)))
    with pytest.raises(ValueError, match=r"leadadversary_0 must have shape \(1, 9\)"):
        env.step([np.zeros((1, 5))] * 6)


def test_step_before_reset():
    with pytest.raises(RuntimeError, match="reset"):
        VectorEnv("prediction").step(np.zeros((1, 8, 5)))


@pytest.mark.parametrize(
    ("scenario", "overrides", "message"),
    [
        ("prediction", {"max_cycle": 25}, r"max_cycle\n  Unexpected keyword argument"),
        ("prediction", {"arena": "torus"}, r"arena\n  Input should be 'walls' or 'open'"),
        (
            "prediction",
            {"hidden_rule": "x"},
            r"hidden_rule\n  Input should be 'symmetric' or 'outside_only'",
        ),
        (
            "prediction",
            {"collision_credit": "team"},
            r"collision_credit\n  Input should be 'individual' or 'shared'",
        ),
        ("prediction", {"accel": -1.0}, r"accel\n  Input should be greater than 0"),
        ("prediction", {"accel": float("nan")}, r"accel\n  Input should be a finite number"),
        ("prediction", {"accel_range": (4.5, 3.5)}, "accel_range must satisfy"),
        ("prediction", {"red_box": 1.5}, "red_box"),
        (
            "prediction",
            {"arena_scaling": "zoom"},
            r"arena_scaling\n  Input should be 'walls_only', 'layout' or 'uniform'",
        ),
        (
            "prediction",
            {"target_boundary_penalty": 1},
            r"target_boundary_penalty\n  Input should be 'open_only'",
        ),
        ("tracking", {"eq11_targets": "purple"}, r"eq11_targets\n  Input should be 'all' or 'red'"),
        ("prediction", {"half_extent": 0.5, "red_box": 0.6}, "red_box"),
        (
            "prediction",
            {"n_detectors": 0},
            r"n_detectors\n  Input should be greater than or equal to 1",
        ),
        ("prediction", {"max_cycles": 2.5}, r"max_cycles\n  Input should be a valid integer"),
        (
            "prediction",
            {"physics": {"integrator": "rk4"}},
            r"physics.integrator\n  Input should be 'openai' or 'farama'",
        ),
        ("prediction", {"physics": {"dt": 0}}, "physics.dt"),
        (
            "tracking",
            {"mutation": {"mode": "sometimes"}},
            r"mutation.mode\n  Input should be 'once', 'cumulative' or 'random'",
        ),
        (
            "tracking",
            {"mutation": {"growth": 0.5}},
            r"mutation.growth\n  Input should be greater than or equal to 1",
        ),
        ("tracking", {"mutation": {"grow": 2}}, r"mutation.grow\n  Unexpected keyword argument"),
        ("simple_tag", {"num_good": 0}, "num_good"),
    ],
)
def test_bad_config_is_rejected(scenario, overrides, message):
    with pytest.raises(ValueError, match=message):
        make_config(scenario, overrides)
    with pytest.raises(ValueError, match=message):
        parallel_env(scenario, **overrides)


def test_unknown_scenario_and_render_mode():
    with pytest.raises(ValueError, match=r"scenario must be one of \('prediction'"):
        parallel_env("simple_spread")
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("prediction", render_mode="human")
    with pytest.raises(ValueError, match="n_worlds"):
        VectorEnv("prediction", n_worlds=0)
    with pytest.raises(ValueError, match="unknown agent name"):
        parallel_env("prediction").action_space("nobody")


def test_config_round_trip():
    cfg = make_config("tracking", {"mutation": {"growth": 3.0}, "accel_range": [3.5, 4.5]})
    assert cfg.mutation.growth == 3.0 and cfg.accel_range == (3.5, 4.5)
    assert type(cfg).from_dict(cfg.to_dict()) == cfg


def test_set_state_rejects_wrong_shapes():
    env = VectorEnv("tracking", n_worlds=2, seed=0)
    env.reset()
    for name in ("pos", "radius", "comm", "mutated"):
        bad = env.state.copy()
        setattr(bad, name, getattr(bad, name)[:1])
        with pytest.raises(ValueError, match=f"state.{name} must have shape"):
            env.set_state(bad)


@pytest.mark.parametrize(
    ("scenario", "overrides", "message"),
    [
        ("simple_tag", {"continuous_actions": "no"},
         r"continuous_actions\n  Input should be a valid boolean"),
        ("simple_world_comm", {"continuous_actions": 1},
         r"continuous_actions\n  Input should be a valid boolean"),
        ("simple_tag", {"physics": "farama"},
         r"physics\n  Input should be a dictionary or an instance of PhysicsConfig"),
        ("simple_world_comm", {"physics": "farama"}, r"physics\n  Input should be a dictionary"),
        ("prediction", {"physics": "farama"}, r"physics\n  Input should be a dictionary"),
        ("prediction", {"n_hidden": 65}, r"n_hidden\n  Input should be less than or equal to 63"),
        ("prediction", {"accel_range": 5}, r"accel_range\n  Input should be a valid tuple"),
        ("prediction", {"accel_range": (3.5, float("inf"))},
         r"accel_range.1\n  Input should be a finite number"),
        ("tracking", {"mutation": {"mode": "cumulative", "max_radius": 0.01}},
         r"mutation.max_radius \(0.01\) must be >= interferer_radius"),
        ("prediction", {"max_cycles": "25"},
         r"max_cycles\n  Input should be a valid integer \[type=int_type, input_value='25'"),
    ],
)  # fmt: skip
def test_more_bad_configs_are_rejected_when_built(scenario, overrides, message):
    from paper_env import parallel_env

    with pytest.raises(ValueError, match=message):
        parallel_env(scenario, **overrides)


def test_numpy_integers_are_counts_and_stored_as_int():
    from paper_env import make_config

    c = make_config("prediction", {"max_cycles": np.int64(25), "n_hidden": np.int32(2)})
    assert c.max_cycles == 25 and type(c.max_cycles) is int and type(c.n_hidden) is int


def test_render_before_reset_says_so():
    from paper_env import parallel_env

    with pytest.raises(RuntimeError, match=r"call reset\(\) before render\(\)"):
        parallel_env("prediction", render_mode="rgb_array").render()


def test_nested_list_actions_are_not_read_transposed():
    # 8 worlds x 8 agents: a nested list must mean the same as the array
    a = np.random.default_rng(0).uniform(0, 1, (8, 8, 5))
    results = []
    for actions in (a, a.tolist()):
        env = VectorEnv("prediction", n_worlds=8, seed=0)
        env.reset()
        results.append(env.step(actions)[1])
    np.testing.assert_array_equal(results[0], results[1])
