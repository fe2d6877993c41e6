"""The metrics (D21-D25) on synthetic curves with known answers, and the paper's formulas
on the paper's own numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binomtest

from reproduce.analysis import metrics
from reproduce.analysis.metrics import (
    PAPER_ROUNDING,
    clopper_pearson,
    paper_rounding,
    pct_increase_reward,
    pct_increase_time,
    prediction_rate,
    stable_reward,
    stable_training_time,
    team_curves,
    window_means,
)
from reproduce.paper_numbers import paper_claims, paper_table
from reproduce.store.runfolder import RunLog


# ------------------------------------------------------------------------ D21
def test_team_curves_sum_each_team_and_overall_is_all_agents():
    teams = ["detection", "interference", "detection", "interference", "interference"]
    returns = np.arange(15, dtype=np.float32).reshape(3, 5)
    run = RunLog("tracking", "maddpg", 0, [f"a{i}" for i in range(5)], teams, returns)
    c = team_curves(run)
    np.testing.assert_array_equal(c["detection"], returns[:, [0, 2]].sum(1))
    np.testing.assert_array_equal(c["interference"], returns[:, [1, 3, 4]].sum(1))
    np.testing.assert_array_equal(c["overall"], returns.sum(1))
    assert set(c) == set(metrics.CURVES)


def test_window_means_are_non_overlapping_and_drop_the_incomplete_window():
    x = np.arange(10.0)
    np.testing.assert_array_equal(window_means(x, 3), [1.0, 4.0, 7.0])
    np.testing.assert_array_equal(window_means(np.stack([x, -x]), 5), [[2.0, 7.0], [-2, -7]])
    np.testing.assert_array_equal(metrics.window_ends(3, 1000), [1000, 2000, 3000])
    with pytest.raises(ValueError, match="window"):
        window_means(x, 0)


# ------------------------------------------------------------------- D22, D23
def test_stable_training_time_of_a_step_is_the_end_of_the_first_full_window():
    # 25 windows of 1000 episodes: 0 until episode 8000, then 100 (Table 5 granularity)
    x = np.where(np.arange(25_000) < 8000, 0.0, 100.0)
    means = window_means(x, 1000)
    assert stable_training_time(means, 1000) == 9000
    assert stable_reward(means) == 100.0
    # a step inside a window: that window's mean (50) is outside the band, the next is in
    x = np.where(np.arange(25_000) < 8500, 0.0, 100.0)
    assert stable_training_time(window_means(x, 1000), 1000) == 10_000


def _saturating_window_means(a: float, tau: float, window: int, n: int) -> np.ndarray:
    """Exact window means of a*(1 - exp(-t/tau)), t = 0, 1, ... (geometric sums)."""
    q = math.exp(-1 / tau)
    k = np.arange(n)
    s = q ** (k * window) * (1 - q**window) / (1 - q)  # sum of q**t over window k
    return a * (1 - s / window)


@pytest.mark.parametrize("a", [150.0, -20.0])
def test_stable_training_time_of_a_saturating_curve_matches_the_closed_form(a):
    window, n, tau = 1000, 25, 3000.0
    exact = _saturating_window_means(a, tau, window, n)
    ref = exact[-3:].mean()
    # monotone towards a: stable from the first window within 10% of ref
    k = int(np.flatnonzero(np.abs(exact - ref) <= 0.1 * abs(ref))[0])
    t = np.arange(n * window)
    curve = a * (1 - np.exp(-t / tau))
    means = window_means(curve, window)
    np.testing.assert_allclose(means, exact, rtol=1e-9)
    assert stable_training_time(means, window) == (k + 1) * window
    # same answer with noise far below the band (seeded)
    noisy = curve + np.random.default_rng(0).normal(0, 0.02 * abs(a), curve.size)
    assert stable_training_time(window_means(noisy, window), window) == (k + 1) * window
    assert stable_reward(window_means(noisy, window)) == pytest.approx(ref, rel=1e-3)
    # a wider band is reached earlier, a narrower one later
    assert stable_training_time(means, window, band=0.2) < (k + 1) * window
    assert stable_training_time(means, window, band=0.05) > (k + 1) * window


def test_a_late_excursion_resets_the_stable_time_and_an_unstable_end_gives_none():
    means = np.full(20, 50.0)
    means[:3] = 0.0
    means[12] = 30.0  # leaves the band [45, 55] once
    assert stable_training_time(means, 100) == 1400
    oscillating = np.tile([10.0, 100.0], 10)
    assert stable_training_time(oscillating, 100) is None
    assert stable_training_time(np.array([]), 100) is None
    assert math.isnan(stable_reward(np.array([])))
    assert stable_reward(np.array([1.0, 2.0, 3.0, 4.0])) == 3.0
    assert stable_reward(np.array([2.0, 4.0])) == 3.0


def test_run_metrics_reads_the_window_and_reports_every_curve():
    returns = np.ones((600, 2), dtype=np.float32)
    run = RunLog("prediction", "mptnce", 1, ["d", "i"], ["detection", "interference"], returns)
    m = metrics.run_metrics(run, window=100)
    assert m["overall"]["stable_reward"] == 2.0 and m["detection"]["stable_time"] == 100
    assert m["overall"]["means"].shape == (6,)
    # no config and too short for 3 windows of 1000: the window shrinks
    assert metrics.run_window(run) == 100


# ------------------------------------------------------------------------ D25
def test_paper_formulas_reproduce_every_printed_percentage():
    for name, pct in (("table4", pct_increase_reward), ("table5", pct_increase_time)):
        rows = paper_table(name)
        assert len(rows) == 6
        for key, r in rows.items():
            printed = paper_rounding(pct(r.mptnce, r.maddpg), PAPER_ROUNDING[name])
            assert printed == r.pct, (name, key, printed, r.pct)


def test_the_known_quirks_of_the_printed_percentages():
    # Table 5 truncates: 17000 -> 13000 is 23.529...%, printed 23.52 (rounding: 23.53)
    assert paper_rounding(pct_increase_time(13000, 17000), "truncate") == 23.52
    assert round(pct_increase_time(13000, 17000), 2) == 23.53
    assert paper_rounding(pct_increase_time(14000, 17000), "truncate") == 17.64
    assert paper_rounding(pct_increase_time(4000, 5000), "truncate") == 20.0
    # Table 4: 88.6 -> 103.56 is 16.8849%; neither truncation nor rounding gives 16.89
    p = pct_increase_reward(103.56, 88.6)
    assert paper_rounding(p, "truncate") == 16.88 and round(p, 2) == 16.88
    assert paper_rounding(p, "double_round") == 16.89
    # ... and Table 4 is not truncated: -25.45 -> -19.91 is 21.768%, printed 21.77
    p = pct_increase_reward(-19.91, -25.45)
    assert paper_rounding(p, "double_round") == 21.77 and paper_rounding(p, "truncate") == 21.76
    # negative rewards improve toward zero
    assert pct_increase_reward(-1.89, -2.29) > 0
    # the text's 25.86 (tracking overall) follows from no convention; the table's 25.85 does
    r = paper_table("table4")[("tracking", "overall")]
    assert (r.pct, r.pct_text) == (25.85, 25.86)
    p = pct_increase_reward(r.mptnce, r.maddpg)
    assert {paper_rounding(p, m) for m in ("truncate", "double_round")} == {25.84, 25.85}
    with pytest.raises(ValueError, match="mode"):
        paper_rounding(1.0, "nearest")


def test_pct_formulas_are_elementwise():
    np.testing.assert_allclose(pct_increase_reward([110.0, -9.0], [100.0, -10.0]), [10, 10])
    np.testing.assert_allclose(pct_increase_time([900, 1100], [1000, 1000]), [10, -10])


def test_claims_quote_their_sources_and_match_the_tables():
    claims = paper_claims()
    t4, t5 = paper_table("table4"), paper_table("table5")
    assert claims["prediction_ability_23_52"].value == t5[("prediction", "overall")].pct
    assert claims["tracking_convergence_11_76"].value == t5[("tracking", "overall")].pct
    assert claims["evolution_efficiency_16_89"].value == t4[("prediction", "overall")].pct
    assert claims["tracking_ability_25_85"].value == t4[("tracking", "overall")].pct
    assert claims["prediction_92_of_100"].value == 92
    assert "the number of 1 is 92" in claims["prediction_92_of_100"].source
    assert all(c.source for c in claims.values())
    assert t4[("prediction", "interference")].maddpg == -25.45
    assert t5[("prediction", "interference")].maddpg == 5000


# ------------------------------------------------------------------------ D24
def test_clopper_pearson_known_values():
    lo, hi = clopper_pearson(92, 100)
    assert (round(lo, 3), round(hi, 3)) == (0.848, 0.965)  # REPRODUCIBILITY.md D24
    lo, hi = clopper_pearson(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.1871, 0.8129)  # textbook value
    for k, n in ((0, 10), (10, 10), (3, 17), (917, 1000)):
        ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        np.testing.assert_allclose(clopper_pearson(k, n), (ref.low, ref.high), rtol=1e-9)
    # closed forms at the edges
    assert clopper_pearson(0, 10) == (0.0, pytest.approx(1 - 0.025 ** (1 / 10)))
    assert clopper_pearson(10, 10) == (pytest.approx(0.025 ** (1 / 10)), 1.0)
    with pytest.raises(ValueError):
        clopper_pearson(11, 10)


def test_prediction_rate_reads_every_definition_and_both_scene_counts():
    evaluation = {
        "periodic": [{"episode": 5000, "prediction": {"scenes": 100, "successes": {"x": 1}}}],
        "final": {
            "prediction": {
                "scenes": 1000,
                "successes": {"random_detector_in_box": 917, "all_in_box": 700},
            },
            "prediction_paper": {"scenes": 100, "successes": {"random_detector_in_box": 92}},
        },
    }
    rows = prediction_rate(evaluation)
    got = {(r["scenes"], r["definition"]): r for r in rows}
    assert set(got) == {
        (1000, "random_detector_in_box"),
        (1000, "all_in_box"),
        (100, "random_detector_in_box"),
    }  # periodic blocks ignored when "final" exists
    r = got[(100, "random_detector_in_box")]
    assert r["rate"] == 0.92 and round(r["ci_low"], 3) == 0.848
    assert got[(1000, "all_in_box")]["rate"] == 0.7
    # without a "final" key every block counts
    assert {r["definition"] for r in prediction_rate(evaluation["periodic"])} == {"x"}


def test_prediction_rate_reads_the_layout_of_reproduce_evaluate():
    # eval.json = {"final": evaluate(...), "periodic": [...]} (reproduce/run/train.py)
    final = {
        "scenes": 1000,
        "seed": 10_000_019,
        "mean_return": {"overall": 1.0},
        "prediction": {
            "scenes": 1000,
            "successes": {"random_detector_in_box": 930, "all_in_box": 610, "any_detection": 999},
            "paper_sized": {
                "scenes": 100,
                "successes": {"random_detector_in_box": 92, "all_in_box": 60, "any_detection": 100},
            },
        },
    }
    periodic = [{"episode": 5000, **final, "prediction": {"scenes": 100, "successes": {"x": 3}}}]
    rows = prediction_rate({"final": final, "periodic": periodic})
    got = {(r["scenes"], r["definition"]): r["successes"] for r in rows}
    assert got == {
        (1000, "random_detector_in_box"): 930,
        (1000, "all_in_box"): 610,
        (1000, "any_detection"): 999,
        (100, "random_detector_in_box"): 92,
        (100, "all_in_box"): 60,
        (100, "any_detection"): 100,
    }
    assert [r["scenes"] for r in rows] == [1000] * 3 + [100] * 3


def test_prediction_rate_derives_the_paper_sized_rate_from_per_scene_outcomes():
    outcomes = [1] * 90 + [0] * 10 + [1] * 200
    rows = prediction_rate({"scenes": 300, "successes": {"any_detection": outcomes}})
    got = {r["scenes"]: r["successes"] for r in rows}
    assert got == {300: 290, 100: 90}
    with pytest.raises(ValueError, match="outcomes"):
        prediction_rate({"scenes": 5, "successes": {"a": [1, 0]}})
