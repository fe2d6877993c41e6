"""PettingZoo API conformance, seeding, and equality of the two interfaces."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from paper_env import SCENARIOS, VectorEnv, parallel_env

CONFIGS = [
    ("prediction", {}),
    ("prediction", {"arena": "open", "hidden_rule": "outside_only", "continuous_actions": False}),
    ("tracking", {}),
    ("tracking", {"mutation": {"mode": "cumulative"}, "accel_range": (3.5, 4.5)}),
    ("simple_tag", {}),
    ("simple_world_comm", {}),
    ("simple_world_comm", {"continuous_actions": False}),
]


@pytest.mark.parametrize(("scenario", "overrides"), CONFIGS)
def test_parallel_api(scenario, overrides):
    env = parallel_env(scenario, **overrides)
    for key, value in overrides.items():  # the config really reaches the env
        if not isinstance(value, dict):
            assert getattr(env.config, key) == value
    parallel_api_test(env, num_cycles=1000)


@pytest.mark.parametrize(("scenario", "overrides"), CONFIGS)
def test_parallel_seed(scenario, overrides):
    parallel_seed_test(lambda: parallel_env(scenario, **overrides))


def _rollout(env, seed, steps=60):
    """Observations and rewards of ``steps`` steps (across resets), actions drawn from a
    generator seeded independently of the env."""
    rng = np.random.default_rng(1234)
    obs, _ = env.reset(seed=seed)
    trace = []
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset()
        acts = {
            a: rng.uniform(0, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents
        }
        obs, rew, *_ = env.step(acts)
        trace.append((np.concatenate([obs[a] for a in sorted(obs)]), [rew[a] for a in sorted(rew)]))
    return trace


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_seed_same_episode_every_step(scenario):
    # PettingZoo's own seed test compares only the first step; compare every element
    a = _rollout(parallel_env(scenario), seed=7)
    b = _rollout(parallel_env(scenario), seed=7)
    c = _rollout(parallel_env(scenario), seed=8)
    for (oa, ra), (ob, rb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(a[0][0], c[0][0])


@pytest.mark.parametrize("scenario", ["prediction", "tracking"])
def test_vector_env_equals_parallel_env(scenario):
    par = parallel_env(scenario)
    vec = VectorEnv(scenario, n_worlds=1)
    obs_p, _ = par.reset(seed=3)
    obs_v = vec.reset(seed=3)
    rng = np.random.default_rng(0)
    for step in range(50):
        for i, name in enumerate(par.possible_agents):
            np.testing.assert_array_equal(obs_p[name], obs_v[i][0])
        if step % 25 == 0 and step:
            obs_p, _ = par.reset()
            obs_v = vec.reset()
            continue
        acts = rng.uniform(0, 1, (1, vec.n_agents, 5))
        obs_p, rew_p, _, trunc_p, info_p = par.step(
            {n: acts[0, i] for i, n in enumerate(par.possible_agents)}
        )
        obs_v, rew_v, _, trunc_v, info_v = vec.step(acts)
        for i, name in enumerate(par.possible_agents):
            assert rew_p[name] == rew_v[0, i]
            assert trunc_p[name] == trunc_v[0, i]
            assert info_p[name]["collisions"] == info_v["collisions"][0, i]


def test_vector_env_worlds_are_independent_and_batched():
    vec = VectorEnv("prediction", n_worlds=16, seed=0)
    obs = vec.reset()
    assert all(
        o.shape == (16, d) and o.dtype == np.float32 for o, d in zip(obs, vec.obs_dims, strict=True)
    )
    assert len({tuple(o) for o in obs[0][:, 2:4]}) == 16  # 16 different starts
    for _ in range(25):
        obs, rew, term, trunc, info = vec.step(np.full((16, 8, 5), 0.2))
    assert rew.shape == (16, 8) and trunc.all() and not term.any()
    assert info["in_area"].shape == (16, 8, 2) and info["in_red_box"].shape == (16, 4)


def test_state_is_concatenated_observations():
    env = parallel_env("prediction")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(
        env.state(), np.concatenate([obs[a] for a in env.possible_agents])
    )
    assert env.state().shape == env.state_space.shape


def test_observation_dims_match_scenarios_md():
    assert VectorEnv("prediction").obs_dims == [36] * 4 + [34] * 4
    assert VectorEnv("tracking").obs_dims == [32] * 4 + [30] * 3
    assert parallel_env("tracking").possible_agents == [
        "detector_0", "detector_1", "detector_2", "detector_3",
        "interferer_0", "mutable_0", "mutable_1",
    ]  # fmt: skip


def test_render_rgb_array_and_episode_files(tmp_path):
    from paper_env.render import save_episode

    env = parallel_env("tracking", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    colours = {tuple(c) for c in frame.reshape(-1, 3)[::7]}
    assert len(colours) > 5  # agents, areas and obstacles are drawn
    paths = save_episode(env, tmp_path, seed=0, stem="ep")
    assert len(paths) == 27 and paths[-1].suffix == ".gif" and all(p.stat().st_size for p in paths)
    assert parallel_env("prediction").render() is None
