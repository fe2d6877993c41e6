"""The pre-registered calibration: its loss and rule, the scripted envelope screen, the
red-only interference curve (D28) and the plans it trains."""

import json

import numpy as np
import pytest

from paper_env import make_config
from reproduce.analysis.metrics import team_curves
from reproduce.store.runfolder import RunLog
from reproduce.studies.calibration import plan as cal
from reproduce.studies.calibration.envelope import envelope, hull_distance


def test_loss_is_zero_at_the_papers_point_and_scaled_by_its_size():
    d, i = cal.paper_point("prediction")
    assert (d, i) == (172.97, -25.45)
    assert cal.loss("prediction", d, i) == 0
    s = cal.scale("prediction")
    assert cal.loss("prediction", d + 0.1 * s, i - 0.2 * s) == pytest.approx(0.2)


def test_selection_takes_the_lowest_loss_then_fewer_departures():
    a = cal.candidate("prediction", "half-b10")  # 2 overrides
    b = cal.candidate("prediction", "half-b5")  # 3 overrides
    assert cal.select({a.name: 0.3, b.name: 0.1}, [a, b]) == b.name
    assert cal.select({a.name: 0.1, b.name: 0.1}, [b, a]) == a.name
    assert cal.select({a.name: float("nan")}, [a]) is None


def test_every_candidate_is_a_valid_scene_and_preregistered():
    text = (cal.Path(__file__).parents[1] / "results/calibration/PREREGISTRATION.md").read_text()
    seen = set()
    for c in cal.CANDIDATES:
        make_config(c.experiment, c.env)
        assert (c.experiment, c.name) not in seen
        seen.add((c.experiment, c.name))
        assert f"| {c.experiment} | {c.name} |" in text
        assert (c.interference == "red") == (c.env.get("eq11_targets") == "red")
    with pytest.raises(ValueError, match="no calibration candidate 'x' for tracking"):
        cal.candidate("tracking", "x")


def test_hull_distance_inside_outside_and_collinear():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float)
    assert hull_distance(square, np.array([0.5, 0.2])) == 0
    assert hull_distance(square, np.array([2.0, 0.5])) == pytest.approx(1.0)
    assert hull_distance(square, np.array([2.0, 2.0])) == pytest.approx(np.sqrt(2))
    line = np.array([[0, 0], [1, -9], [2, -18]], dtype=float)  # I = -9 D, no bonus
    assert hull_distance(line, np.array([1.0, -9.0])) == pytest.approx(0, abs=1e-9)
    assert hull_distance(line, np.array([0.0, 1.0])) == pytest.approx(1.0)


def test_scripted_chase_and_flee_move_the_team_returns_the_right_way():
    pts = {(p.detector_policy, p.target_policy): p for p in envelope("tracking", {}, episodes=32)}
    # chasing raises the detectors' return against still targets
    assert pts[("mix1", "still")].detection > pts[("still", "still")].detection
    # fleeing raises the targets' return against still or chasing detectors
    assert pts[("still", "mix1")].interference > pts[("still", "still")].interference
    assert pts[("mix1", "mix1")].interference > pts[("mix1", "still")].interference


def test_flee_moves_a_target_away_from_the_detectors():
    from paper_env import VectorEnv
    from reproduce.studies.calibration.envelope import scripted_actions

    env = VectorEnv("tracking", n_worlds=64, config={"arena": "open"}, seed=5)
    env.reset()

    def nearest():
        s = env.state
        d = np.linalg.norm(s.pos[:, env.scene.tgt, None] - s.pos[:, None, env.scene.det], axis=-1)
        return d.min(-1).mean()

    before = nearest()
    for _ in range(10):
        _, flee = scripted_actions(env)
        act = np.zeros((64, env.n_agents, 5))
        act[:, env.scene.tgt] = flee
        env.step(act)
    assert nearest() > before + 0.3


def _run(tmp_path, eq11):
    (tmp_path / "config.json").write_text(json.dumps({"env": {"eq11_targets": eq11}}))
    names = [f"detector_{i}" for i in range(4)] + ["interferer_0", "mutable_0", "mutable_1"]
    teams = ["detection"] * 4 + ["interference"] * 3
    returns = np.arange(14, dtype=np.float32).reshape(2, 7)
    return RunLog("tracking", "maddpg", 0, names, teams, returns, folder=tmp_path)


def test_red_only_interference_curve_follows_the_runs_eq11_reading(tmp_path):
    red = team_curves(_run(tmp_path, "red"))
    np.testing.assert_array_equal(red["interference"], [4, 11])
    np.testing.assert_array_equal(red["overall"], red["detection"] + red["interference"])
    full = team_curves(_run(tmp_path, "all"))
    np.testing.assert_array_equal(full["interference"], [15, 36])


def test_protocol_plan_trains_both_methods_on_the_selected_reading(tmp_path):
    with pytest.raises(ValueError, match="calibrate table"):
        cal.protocol_plan(tmp_path)
    (tmp_path / "calibration").mkdir()
    env = {"half_extent": 0.5, "arena_scaling": "layout"}
    chosen = {e: {"env": env, "provisional": True} for e in cal.EXPERIMENTS}
    (tmp_path / "calibration" / "selection.json").write_text(json.dumps(chosen))
    with pytest.raises(ValueError, match="provisional: some calibration runs are unfinished"):
        cal.protocol_plan(tmp_path)
    chosen = {e: {"env": env, "provisional": False} for e in cal.EXPERIMENTS}
    (tmp_path / "calibration" / "selection.json").write_text(json.dumps(chosen))
    plan = cal.protocol_plan(tmp_path)
    assert len(plan) == 40 and {r for _, r in plan} == {tmp_path / "calibrated"}
    assert {(c.experiment, c.method) for c, _ in plan[:4]} == {
        (e, m) for e in cal.EXPERIMENTS for m in cal.METHODS
    }
    assert all(c.scene_config().half_extent == 0.5 for c, _ in plan)
