"""``compare-rerun``'s false alarms are what its rules say: held against the committed
seeds themselves (some seeds of a group taken as the "rerun", the others as the committed
side, over every group of both readings), a genuine draw is called 'differs' at most 5%
of the time, plus Monte Carlo error where the splits are sampled. The per-row bootstrap
interval and binomial it replaced fail the same check (30% and more), so the check can
fail."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binom

from reproduce.analysis import stats
from reproduce.store.runfolder import is_finished, load_run
from reproduce.studies.reruns import compare as rc

ROOT = Path(__file__).resolve().parents[1]
READINGS = {
    "default": ROOT / "results" / "runs",
    "calibrated": ROOT / "results" / "calibrated" / "runs",
}
DRAWS = 400
"""Random whole-folder reruns per reading and n (each group's seeds drawn independently)."""


def _bound(p: float, draws: int) -> float:
    return p + 3 * math.sqrt(p * (1 - p) / draws)


@pytest.fixture(scope="module")
def committed() -> dict[str, dict[str, list[dict[str, float]]]]:
    out = {}
    for name, root in READINGS.items():
        groups = {
            str(g.relative_to(root)): [
                rc.run_values(load_run(f)) for f in sorted(g.glob("seed*")) if is_finished(f)
            ]
            for g in sorted(root.glob("*/*"))
        }
        assert len(groups) == 4 and all(len(v) == 10 for v in groups.values()), name
        out[name] = groups
    return out


def _split(vals: list, picked) -> tuple[list, list]:
    return [vals[i] for i in picked], [v for i, v in enumerate(vals) if i not in set(picked)]


def _bootstrap_rule(groups) -> bool:
    """The replaced rule: the rerun mean inside the 95% interval of an n-seed mean
    resampled from the committed seeds, per row; 'differs' past a binomial's 95% quantile."""
    flags = []
    for label, (mine, ref) in groups.items():
        for q in mine[0]:
            x, c = np.array([v[q] for v in mine]), np.array([v[q] for v in ref])
            rng = stats.rng_for(0, "rerun", label, q)
            lo, hi = np.percentile(c[rng.integers(0, c.size, (2000, x.size))].mean(1), [2.5, 97.5])
            flags.append(not lo <= x.mean() <= hi)
    return sum(flags) > binom.ppf(0.95, len(flags), 0.05)


def _permutation_rule(groups) -> bool:
    return rc.overall(rc.judge(groups))[0] == "differs"


def _rates(committed, rule, n: int) -> tuple[float, float]:
    """Every n-subset of every group as a one-group rerun (exhaustive), and DRAWS random
    whole-folder reruns (n seeds of each of the four groups)."""
    alone, folders = [], []
    for groups in committed.values():
        for label, vals in groups.items():
            for picked in itertools.combinations(range(len(vals)), n):
                alone.append(rule({label: _split(vals, picked)}))
        rng = np.random.default_rng(n)
        for _ in range(DRAWS):
            draw = {g: _split(v, rng.choice(len(v), n, replace=False)) for g, v in groups.items()}
            folders.append(rule(draw))
    return float(np.mean(alone)), float(np.mean(folders))


@pytest.mark.parametrize("n", [1, 2, 3])  # n = 1 cannot flag at all; 2 and 3 can
def test_a_genuine_draw_is_called_differs_at_most_five_percent_of_the_time(committed, n):
    alone, folders = _rates(committed, _permutation_rule, n)
    print(f"n={n}: one group {alone:.3f}, whole folder {folders:.3f}")
    assert alone <= rc.ALPHA + 1e-9  # exhaustive: the permutation law itself, no MC error
    assert folders <= _bound(rc.ALPHA, 2 * DRAWS)
    if n == 1:
        assert alone == folders == 0  # one seed: the permutation law leaves nothing to flag


def test_the_replaced_bootstrap_rule_fails_the_same_check(committed):
    alone, folders = _rates(committed, _bootstrap_rule, 1)
    print(f"bootstrap rule, n=1: one group {alone:.3f}, whole folder {folders:.3f}")
    assert alone > 0.2 and folders > 0.2


def test_one_rerun_seed_says_it_cannot_flag_anything_and_three_can(committed):
    groups = committed["default"]
    label, vals = next(iter(groups.items()))
    one = rc.judge({label: _split(vals, [0])})
    assert math.isinf(one["critical_se"].iloc[0])
    # not "consistent": nothing was tested (it was until 2026-12, while the line under it
    # said that no shift could be flagged)
    assert (one["verdict"] == "not testable with 1 seed(s)").all()
    assert rc.overall(one)[0] == "not testable with 1 seed(s)"
    assert "cannot flag any shift" in rc.power_line(one)
    assert rc.verdict_line(one) == "**not testable with 1 seed(s)**"  # compare.md's title
    mine, ref = _split(vals, [0, 1, 2])
    shifted = [{**v, "table4 overall": v["table4 overall"] + 1e3} for v in mine]
    three = rc.judge({label: (shifted, ref)})
    row = three.set_index("quantity").loc["table4 overall"]
    assert row["verdict"] == "differs" and row["p_family"] <= rc.ALPHA
    assert math.isfinite(row["differs_beyond"]) and "standard errors" in rc.power_line(three)


def test_a_group_too_small_to_differ_is_named_not_called_consistent(committed):
    """Beside a testable group, a one-seed group's rows are 'not testable', and so are the
    groups of a rerun whose committed side is the small one; the overall 'consistent'
    covers only the tested groups and names the others."""
    groups = committed["default"]
    (big, big_vals), (small, small_vals) = list(groups.items())[:2]
    df = rc.judge({big: _split(big_vals, [0, 1, 2]), small: _split(small_vals, [0])})
    by_group = df.groupby("group")["verdict"].agg(set).to_dict()
    assert by_group == {big: {"consistent"}, small: {"not testable with 1 seed(s)"}}
    assert rc.overall(df)[0] == "consistent"
    assert rc.verdict_line(df) == f"**consistent**; not testable: {small} (with 1 seed(s))"
    assert np.isinf(df.loc[df["group"] == small, "differs_beyond"]).all()
    assert "too few seeds to be flagged at all" in rc.power_line(df)
    mine, ref = _split(big_vals, [0, 1, 2])
    few = rc.judge({big: (ref, mine[:1])})  # ten rerun seeds against one committed
    assert (few["verdict"] == "not testable with 1 committed seed(s)").all()
