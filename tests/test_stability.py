"""Readings of the stability rule (D22, D30-D32): D22 unchanged by the new code, each
reading doing what its sentence says on hand-built curves, the fit blind to MPT-NCE, the
pre-registered selection rule, bad readings refused by name, and the report's files."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from reproduce.analysis import metrics
from reproduce.analysis.stability import (
    D22,
    StabilityRule,
    grid,
    half_width,
    smooth,
    stable_time,
)
from reproduce.analysis.tables import seed_metrics
from reproduce.cli import main
from reproduce.studies.stability import fit as stability_fit
from reproduce.studies.stability import report as stability_report
from tests.test_tables_figures import BETTER, WORSE, write_runs

W = 1000


def test_default_rule_is_d22_on_random_curves():
    rng = np.random.default_rng(0)
    for _ in range(300):
        n = int(rng.integers(1, 30))
        means = rng.normal(rng.normal(0, 50), rng.uniform(0.1, 30), n).cumsum() * rng.uniform()
        overall = rng.normal(0, 100, n)
        assert stable_time(means, overall, D22, W) == metrics.stable_training_time(means, W)


def test_seed_metrics_with_the_default_rule_equal_the_committed_path(tmp_path):
    root = write_runs(tmp_path / "runs", BETTER, seeds=range(3))
    from reproduce.store.runfolder import finished_runs

    runs = finished_runs(root)
    pd.testing.assert_frame_equal(seed_metrics(runs), seed_metrics(runs, rule=D22))


def test_reference_readings_set_the_band_width():
    # climbs, then wobbles +-0.3 around 1.0 (the final value, mean of the last 3 windows)
    means = np.r_[-20.0, -10, -3, np.tile([1.3, 0.7], 5), 1.0]
    assert metrics.stable_reward(means) == pytest.approx(1.0)
    # D22: +-0.1, only the last window is inside
    assert stable_time(means, means, D22, W) == 14 * W
    # the Overall curve's final value 50: +-5, inside from -3 (window 2) on
    overall = np.full_like(means, 50.0)
    assert stable_time(means, overall, StabilityRule("overall_final"), W) == 3 * W
    # the range over training, 21.3: +-2.13, so -3 is outside and window 3 is the first
    assert stable_time(means, means, StabilityRule("range"), W) == 4 * W
    # the mean over training, -22/14: +-0.157, as narrow as D22's here
    assert half_width(means, means, StabilityRule("mean")) == pytest.approx(0.1 * 22 / 14)
    assert stable_time(means, means, StabilityRule("mean"), W) == 14 * W
    # a big mean over training widens the band instead
    lifted = means + 100.0
    assert stable_time(lifted, lifted, StabilityRule("mean"), W) == 3 * W


def test_stays_reading_takes_the_first_run_of_k_windows():
    # inside at windows 3-5, out at 6, inside again 7-9 (the last)
    means = np.array([0, 0, 0, 10, 10, 10, 0, 10, 10, 10], dtype=float)
    assert stable_time(means, means, D22, W) == 8 * W
    assert stable_time(means, means, StabilityRule(entry="stays", stay_windows=3), W) == 4 * W
    assert stable_time(means, means, StabilityRule(entry="stays", stay_windows=4), W) == 8 * W
    # a shorter stretch that reaches the end counts, one that does not never does
    tail = np.array([0, 10, 0, 10, 10, 10], dtype=float)
    assert stable_time(tail, tail, StabilityRule(entry="stays", stay_windows=4), W) == 4 * W
    never = np.array([0, 10, 0, 10, 0, 10, 0, 10, 10, 0], dtype=float)  # band 6.67 +- 0.67
    assert stable_time(never, never, StabilityRule(entry="stays", stay_windows=2), W) is None


def test_smoothing_is_a_trailing_moving_mean():
    x = np.array([3.0, 6, 9, 0, 3])
    np.testing.assert_allclose(smooth(x, 3), [3, 4.5, 6, 5, 4])
    np.testing.assert_array_equal(smooth(x, 1), x)
    # +3, -3, 0 around 10: raw windows leave the +-1 band to the end, a 3-window mean never
    # does once it is full
    means = np.r_[0.0, 10 + 3 * np.tile([1, -1, 0], 4)]
    assert stable_time(means, means, StabilityRule(smoothing=1), W) == 13 * W
    assert stable_time(means, means, StabilityRule(smoothing=3), W) == 4 * W


def test_the_grid_is_small_unique_and_starts_with_d22():
    rules = grid()
    assert rules[0] == D22 and len(rules) == 24
    assert len({r.name for r in rules}) == 24
    assert D22.departures() == 0 and StabilityRule("range", "stays", 5, 3).departures() == 3


@pytest.mark.parametrize(
    ("fields", "words"),
    [
        ({"reference": "torus"}, ["reference", "'own_final'", "'range'", "torus"]),
        ({"entry": "eventually"}, ["entry", "'for_good'", "'stays'"]),
        ({"smoothing": 0}, ["smoothing", "greater than or equal to 1"]),
        ({"stay_windows": 2.5}, ["stay_windows"]),
        ({"stay_windows": 5}, ["stay_windows", "entry='stays'"]),
        ({"window": 500}, ["window"]),
    ],
)
def test_bad_readings_are_refused_by_name(fields, words):
    with pytest.raises(ValueError) as err:
        StabilityRule.from_dict(fields)
    for w in words:
        assert w in str(err.value)


def test_cli_refuses_a_bad_reading(tmp_path, capsys):
    write_runs(tmp_path / "runs", BETTER, seeds=range(3))
    rc = main(["stability", "table", "--results", str(tmp_path), "--set", "reference=torus"])
    err = capsys.readouterr().err
    assert rc == 2 and "reference" in err and "'own_final'" in err


def test_cli_prints_table5_under_a_reading(tmp_path, capsys):
    write_runs(tmp_path / "runs", BETTER, seeds=range(3))
    args = ["stability", "table", "--results", str(tmp_path), "--set", "entry=stays"]
    assert main(args + ["--set", "stay_windows=5"]) == 0
    out = capsys.readouterr().out
    assert "`own_final/stays5/s1`" in out and out.count("| prediction |") == 3


def _by_scene(tmp_path, design_default, design_calibrated):
    write_runs(tmp_path / "runs", design_default, seeds=range(10))
    write_runs(tmp_path / "calibrated" / "runs", design_calibrated, seeds=range(10))
    return stability_fit.scene_runs(tmp_path)


def test_the_fit_never_reads_mptnce(tmp_path):
    a = _by_scene(tmp_path / "a", BETTER, BETTER)
    b = _by_scene(tmp_path / "b", WORSE, WORSE)  # same MADDPG, other MPT-NCE
    rules = grid()[:4]
    pd.testing.assert_frame_equal(
        stability_fit.fit_table(a, rules), stability_fit.fit_table(b, rules)
    )


def _fit_rows(losses, maes, departures):
    return pd.DataFrame({
        "scene": "default", "rule": [f"r{i}" for i in range(len(losses))], "loss": losses,
        "mean_abs_error": maes, "departures": departures,
    })  # fmt: skip


def test_selection_takes_the_lowest_loss_then_the_tie_breaks():
    assert (
        stability_fit.select(_fit_rows([900, 500, 700], [1, 2, 3], [0, 1, 1]), "default")["rule"]
        == "r1"
    )
    # a tie within one episode goes to the lower mean error, then fewer departures, then order
    tie = _fit_rows([500, 500.5, 700], [3, 2, 1], [0, 1, 1])
    assert stability_fit.select(tie, "default")["rule"] == "r1"
    tie = _fit_rows([500, 500, 500], [2, 2, 2], [2, 1, 1])
    assert stability_fit.select(tie, "default")["rule"] == "r1"


def test_score_counts_never_stable_curves_at_the_budget(tmp_path):
    by_scene = _by_scene(tmp_path, BETTER, BETTER)
    paper = {row: 0.0 for row in stability_fit.ROWS}
    s = stability_fit.score(by_scene["default"], D22, paper)
    sm = seed_metrics([r for r in by_scene["default"] if r.method == "maddpg"])
    for e, c in stability_fit.ROWS:
        sel = sm[(sm["experiment"] == e) & (sm["curve"] == c)]
        assert s[f"{e}_{c}"] == pytest.approx(sel["stable_time"].mean())
    assert s["loss"] == max(s[f"{e}_{c}"] for e, c in stability_fit.ROWS)
    assert s["seeds"] == 10


def test_report_writes_every_file_and_marks_one_selection_per_scene(tmp_path):
    _by_scene(tmp_path, BETTER, WORSE)
    paths = stability_report.write(tmp_path)
    names = {p.name for p in paths}
    assert {"fit.md", "fit.csv", "grid.md", "grid.csv", "selection.json", "noise.md"} <= names
    assert {"table5_default.md", "table5_calibrated.md", "summary.md"} <= names
    grid_df = pd.read_csv(tmp_path / "stability" / "grid.csv")
    assert len(grid_df) == 2 * 24 * 6
    assert grid_df.groupby("scene")["selected"].sum().tolist() == [6, 6]
    chosen = json.loads((tmp_path / "stability" / "selection.json").read_text())
    assert set(chosen) == {"default", "calibrated"}
    assert set(chosen["default"]["held_out_halves"]) == {"seeds 0-4", "seeds 5-9"}
    before = {p: p.read_bytes() for p in paths}
    stability_report.write(tmp_path)
    assert all(p.read_bytes() == data for p, data in before.items())
