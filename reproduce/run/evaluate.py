"""Evaluation of a trained policy on fresh scenes: the prediction rate (D24) and tracking
metrics. All scenes run at once as worlds of one vector env.

Success definitions of the prediction rate (D24; the paper's "1 = success of the
detection monomer prediction" is undefined):
- ``random_detector_in_box`` (default): a detector drawn uniformly at random is inside
  the red box at the last step;
- ``all_in_box``: every detector is inside the red box at the last step;
- ``any_detection``: some detector touched some target during the episode.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from paper_env import VectorEnv

from ..protocol import PAPER_SCENES
from ..store.runfolder import teams_of
from .loop import env_actions

Policy = Callable[[list[np.ndarray]], np.ndarray]
"""Maps one ``[W, obs_dim_i]`` array per agent to actions ``[W, A, act_dim]`` (padded
where action sizes differ, ``reproduce/run/loop.py``)."""

EVAL_SEED_OFFSET = 10_000_019  # evaluation scenes never coincide with training episodes


def evaluate(
    policy: Policy, scene_config, scenes: int, seed: int, paper_scenes: int = PAPER_SCENES
):
    """Metrics of ``scenes`` fresh scenes (and of their first ``paper_scenes``, the paper's
    sample size). Counts are integers so Clopper-Pearson intervals can be computed later."""
    seed = seed + EVAL_SEED_OFFSET
    env = VectorEnv(scene_config.scenario, n_worlds=scenes, config=scene_config, seed=seed)
    obs = env.reset()
    returns = np.zeros((scenes, env.n_agents))
    hits = np.zeros((scenes, env.n_agents))
    while True:
        obs, rew, _, trunc, info = env.step(env_actions(env, policy(obs)))
        returns += rew
        hits += info["collisions"]
        if trunc.all():
            break
    det = np.array([t == "detection" for t in teams_of(env.agent_names)])
    pos = env.state.pos[:, : env.n_agents]
    final_dist = np.linalg.norm(pos[:, det][:, :, None] - pos[:, ~det][:, None], axis=-1)
    out = {
        "scenes": scenes,
        "seed": seed,
        "mean_return": {
            "overall": float(returns.sum(1).mean()),
            "detection": float(returns[:, det].sum(1).mean()),
            "interference": float(returns[:, ~det].sum(1).mean()),
        },
        "detections_per_episode": float(hits[:, det].sum(1).mean()),
        "final_mean_detector_target_distance": float(final_dist.mean()),
    }
    if "in_red_box" in info:
        inside = info["in_red_box"]  # [S, detectors] at the last step
        pick = np.random.default_rng(seed).integers(inside.shape[1], size=scenes)
        success = {
            "random_detector_in_box": inside[np.arange(scenes), pick],
            "all_in_box": inside.all(1),
            "any_detection": hits[:, det].sum(1) > 0,
        }
        n = min(paper_scenes, scenes)
        out["prediction"] = {
            "scenes": scenes,
            "successes": {k: int(v.sum()) for k, v in success.items()},
            "paper_sized": {
                "scenes": n,
                "successes": {k: int(v[:n].sum()) for k, v in success.items()},
            },
        }
    mutable = np.array([n.startswith("mutable") for n in env.agent_names])
    if mutable.any():
        out["tracking"] = {
            "mutated_fraction": float(info["mutated"][:, mutable].mean()),
            "detections_of_mutable_per_episode": float(hits[:, mutable].sum(1).mean()),
        }
    return out
