"""The scene readings the calibration needs (D26-D28): the arena's size with MPE-sized
agents, a uniformly scaled world, the targets' boundary penalty, and Eq. 11 without the
purple agents. Defaults are unchanged, and so is every committed run's config hash."""

import numpy as np
import pytest

from paper_env import VectorEnv, make_config
from paper_env.scenarios.base import boundary_penalty
from reproduce.run.config import ExperimentConfig


def _rollout(scenario, config, steps=25, seed=3):
    env = VectorEnv(scenario, n_worlds=16, config=config, seed=seed)
    env.reset()
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        _, rew, _, _, info = env.step(rng.uniform(0, 1, (16, env.n_agents, 5)))
        out.append((env.state.pos.copy(), rew, info["collisions"].copy()))
    return env, out


@pytest.mark.parametrize("scenario", ["prediction", "tracking"])
def test_uniform_scaling_is_a_similarity_of_the_default(scenario):
    _, full = _rollout(scenario, {})
    env, half = _rollout(scenario, {"half_extent": 0.5, "arena_scaling": "uniform"})
    assert env.scene.config.detector_radius == 0.0375
    for (p1, r1, c1), (p2, r2, c2) in zip(full, half, strict=True):
        np.testing.assert_allclose(p2, 0.5 * p1, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(c2, c1)  # the same contacts, step for step
        bonus = 10.0 * c1 * np.where(np.arange(env.n_agents) < 4, 1, -1)
        np.testing.assert_allclose(r2 - bonus, 0.5 * (r1 - bonus), rtol=1e-9, atol=1e-9)


def test_layout_scaling_moves_box_and_landmarks_but_not_agent_sizes():
    env = VectorEnv("prediction", config={"half_extent": 0.5, "arena_scaling": "layout"}, seed=1)
    c = env.scene.config
    assert (c.red_box, c.landmark_range, c.detector_radius, c.interferer_max_speed) == (
        0.25, 0.45, 0.075, 1.3,
    )  # fmt: skip
    env.reset()
    pos = env.state.pos[0]
    assert np.abs(pos[4:8]).max() <= 0.25 and (np.abs(pos[:4]).max(-1) > 0.25).all()
    assert np.abs(pos[8:]).max() <= 0.45 and np.abs(pos[:8]).max() <= 0.5
    # walls_only keeps the box and landmarks absolute (the reading of the hint runs)
    plain = VectorEnv("prediction", config={"half_extent": 0.95}).scene.config
    assert (plain.red_box, plain.landmark_range) == (0.5, 0.9)


def test_target_boundary_penalty_behind_walls_and_its_scaled_onset():
    over = {"half_extent": 0.5, "arena_scaling": "layout", "collision_bonus": 0.0}
    env, st = _scene_tracking({**over, "target_boundary_penalty": "always"})
    base, _ = _scene_tracking(over)
    st.pos[0, 4] = (0.49, 0.0)  # red agent near the wall: past the onset 0.9 * 0.5
    base.state.pos[0] = st.pos[0]
    _, r_pen, *_ = env.step(np.zeros((1, 7, 5)))
    _, r_base, *_ = base.step(np.zeros((1, 7, 5)))
    expected = boundary_penalty(env.state.pos[:, 4:7] / 0.5)[0]
    assert expected[0] > 0
    np.testing.assert_allclose(r_base[0, 4:] - r_pen[0, 4:], expected)
    np.testing.assert_array_equal(r_base[0, :4], r_pen[0, :4])


def _scene_tracking(over):
    env = VectorEnv("tracking", config=over, seed=0)
    env.reset()
    return env, env.state


def test_eq11_red_only_leaves_the_purple_agents_out_of_the_detectors_sum():
    env, st = _scene_tracking({"eq11_targets": "red", "collision_bonus": 0.0})
    _, rew, *_ = env.step(np.zeros((1, 7, 5)))
    pos = env.state.pos[0]
    dist = np.linalg.norm(pos[:4, None] - pos[None, 4:7], axis=-1)  # [detectors, targets]
    np.testing.assert_allclose(rew[0, :4], -0.1 * dist[:, 0])  # red only
    np.testing.assert_allclose(rew[0, 4:], 0.9 * dist.sum(0))  # Eq. 12 unchanged


def test_default_configs_keep_the_hash_their_runs_were_trained_under():
    # the hashes of results/runs/*/*/seed0/config.json, trained before D26-D28 existed
    assert ExperimentConfig(experiment="prediction", method="maddpg").hash() == "de4dc2d934f1bb83"
    changed = ExperimentConfig(experiment="prediction", method="maddpg",
                               env={"arena_scaling": "layout"})  # fmt: skip
    assert changed.hash() != "de4dc2d934f1bb83"
    assert make_config("tracking").absolute() == make_config("tracking")
