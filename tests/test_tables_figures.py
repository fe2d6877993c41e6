"""Tables, figures and the results README from synthetic runs written in the run-folder
format: known stable times and rewards, verdicts that must come out as built, finite
numbers, missing pieces marked, and byte-identical tables across invocations."""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reproduce.analysis import metrics, tables
from reproduce.analysis.report import make_all
from reproduce.paper_numbers import PAPER_DIR
from reproduce.store.atomic import atomic_write_json
from reproduce.store.runfolder import RunLog, save_returns

WINDOW, EPISODES, SEEDS = 100, 5000, 10
N_AGENTS = {"prediction": (4, 4), "tracking": (4, 3)}  # (detectors, interference agents)
# zero-mean seed patterns: switch offsets in windows, relative plateau jitter
OFFSETS = np.array([-1, 1, 0, 0, -1, 1, 0, 0, -1, 1])
JITTER = np.linspace(-1, 1, SEEDS)[[3, 7, 0, 9, 5, 1, 8, 2, 6, 4]] * 0.03
# MPT-NCE better: team plateaus D, I and switch episodes Td, Ti. Every curve is 0 before
# its switch and flat after, so its stable time is switch + WINDOW (end of the first full
# window, D22); overall (= D + I) becomes stable when the later team switches.
BETTER = {
    ("prediction", "maddpg"): dict(D=170.0, I=-25.0, Td=3100, Ti=900),
    ("prediction", "mptnce"): dict(D=185.0, I=-20.0, Td=2100, Ti=700),
    ("tracking", "maddpg"): dict(D=50.0, I=-10.0, Td=3200, Ti=3000),
    ("tracking", "mptnce"): dict(D=58.0, I=-8.0, Td=2700, Ti=2500),
}
WORSE = {
    (e, m): (
        d
        if m == "maddpg"
        else dict(
            D=BETTER[(e, "maddpg")]["D"] * 0.8,
            I=BETTER[(e, "maddpg")]["I"] * 1.3,
            Td=BETTER[(e, "maddpg")]["Td"] + 800,
            Ti=BETTER[(e, "maddpg")]["Ti"] + 800,
        )
    )
    for (e, m), d in BETTER.items()
}


def expected(design: dict, seed: int) -> dict[str, dict[str, float]]:
    """Known answers per curve: stable time and stable reward of seed ``seed``."""
    td = design["Td"] + OFFSETS[seed] * WINDOW
    ti = design["Ti"] + OFFSETS[(seed + 3) % SEEDS] * WINDOW
    d = design["D"] * (1 + JITTER[seed])
    i = design["I"] * (1 + JITTER[(seed + 5) % SEEDS])
    return {
        "detection": {"time": td + WINDOW, "reward": d},
        "interference": {"time": ti + WINDOW, "reward": i},
        "overall": {"time": max(td, ti) + WINDOW, "reward": d + i},
    }


def synthetic_run(experiment: str, method: str, seed: int, design: dict) -> RunLog:
    n_det, n_int = N_AGENTS[experiment]
    e = expected(design, seed)
    t = np.arange(EPISODES)
    rng = np.random.default_rng([seed, len(method), len(experiment)])
    cols = []
    for team, n in (("detection", n_det), ("interference", n_int)):
        switch = e[team]["time"] - WINDOW
        level = e[team]["reward"]
        for _ in range(n):
            noise = rng.normal(0, 0.002 * abs(level), EPISODES)
            cols.append(np.where(t < switch, 0.0, level / n) + noise)
    teams = ["detection"] * n_det + ["interference"] * n_int
    names = [f"detector_{k}" for k in range(n_det)] + [f"interference_{k}" for k in range(n_int)]
    good = method == "mptnce" and design is BETTER[(experiment, method)]
    base = 950 if good else 700
    evaluation = {}
    if experiment == "prediction":
        # the layout of reproduce/run/train.py: {"final": evaluate(...), "periodic": [...]}
        k = {"random_detector_in_box": base + seed % 5, "all_in_box": base - 150}
        k100 = {"random_detector_in_box": 90 + seed % 5 if good else 70}
        evaluation = {
            "final": {
                "scenes": 1000,
                "prediction": {
                    "scenes": 1000,
                    "successes": {**k, "any_detection": 990},
                    "paper_sized": {"scenes": 100, "successes": k100},
                },
            },
            "periodic": [{"episode": 2500, "prediction": {"scenes": 100, "successes": k100}}],
        }
    return RunLog(
        experiment, method, seed, names, teams, np.stack(cols, 1).astype(np.float32), evaluation
    )


def write_runs(root: Path, design: dict, seeds=range(SEEDS), only=None, quick=False) -> Path:
    for (experiment, method), d in design.items():
        if only is not None and (experiment, method) not in only:
            continue
        for seed in seeds:
            run = synthetic_run(experiment, method, seed, d)
            folder = root / experiment / method / f"seed{seed}"
            save_returns(folder, run.returns, run.agent_names, run.teams)
            cfg = {"experiment": experiment, "method": method, "seed": seed}
            atomic_write_json(folder / "config.json", {**cfg, "window": WINDOW})
            atomic_write_json(folder / "eval.json", run.evaluation)
            command = ["reproduce", "train", "--quick"] if quick else ["reproduce", "train"]
            manifest = {
                "status": "finished",
                "command": command,
                "episodes": EPISODES,
                "wall_time_s": 600.0 + 10 * seed,
                "commit": "0123456789abcdef",
                "started_utc": f"2026-01-01T00:{seed:02d}:00Z",
                "hardware": {"torch_threads": 1, "cpus": 2, "device": "cpu"},
            }
            atomic_write_json(folder / "manifest.json", manifest)
    return root


def fake_paper(tmp: Path, design: dict) -> Path:
    """``results/paper`` with the design's across-seed means as 'the paper's' values."""
    out = tmp / "paper"
    out.mkdir()
    for name, col, pct, key in (
        ("table4", "stable_reward", metrics.pct_increase_reward, "reward"),
        ("table5", "stable_training_time", metrics.pct_increase_time, "time"),
    ):
        with open(PAPER_DIR / f"{name}.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        values = {}
        for r in rows:
            d = design[(r["experiment"], r["method"])]
            seeds = [expected(d, s)[r["curve"]][key] for s in range(SEEDS)]
            values[(r["experiment"], r["method"], r["curve"])] = r[col] = float(np.mean(seeds))
        for r in rows:
            if r["method"] == "mptnce":
                new = values[(r["experiment"], "mptnce", r["curve"])]
                old = values[(r["experiment"], "maddpg", r["curve"])]
                p = metrics.paper_rounding(pct(new, old), metrics.PAPER_ROUNDING[name])
                r["percentage_increase"] = r["text_percentage"] = p
        with open(out / f"{name}.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    (out / "claims.csv").write_bytes((PAPER_DIR / "claims.csv").read_bytes())
    return out


@pytest.fixture(scope="module")
def better(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("better")
    root = write_runs(tmp / "runs", BETTER)
    paper = fake_paper(tmp, BETTER)
    first = make_all(root, tmp / "a" / "results", paper_dir=paper)
    second = make_all(root, tmp / "b" / "results", paper_dir=paper)
    return tmp, first, second


def test_seed_metrics_recover_the_built_stable_times_and_rewards(better):
    _, first, _ = better
    sm = first["tables"]["seed_metrics"]
    assert len(sm) == 2 * 2 * SEEDS * 3 and sm["reached_stable"].all()
    for _, r in sm.iterrows():
        e = expected(BETTER[(r["experiment"], r["method"])], r["seed"])[r["curve"]]
        assert r["window"] == WINDOW and r["episodes"] == EPISODES
        assert r["stable_time"] == e["time"], (r.to_dict(), e)
        assert r["stable_reward"] == pytest.approx(e["reward"], rel=2e-3, abs=0.02)


def test_tables_built_to_reproduce_are_reproduced_with_finite_numbers(better):
    _, first, _ = better
    for name in ("table4", "table5"):
        df = first["tables"][name]
        assert len(df) == 6
        assert (df["verdict"] == "reproduced").all(), df[["experiment", "curve", "verdict"]]
        numeric = df.select_dtypes("number")
        assert np.isfinite(numeric.to_numpy(dtype=float)).all()
        assert (df["maddpg_n"] == SEEDS).all() and (df["mptnce_n"] == SEEDS).all()
        assert (df["prob_improvement"] > 0.9).all()
        for _, r in df.iterrows():
            assert r["our_pct_lo"] <= r["our_pct"] <= r["our_pct_hi"]
            assert r["maddpg_mean_lo"] <= r["maddpg_mean"] <= r["maddpg_mean_hi"]
            assert r["mptnce_iqm_lo"] <= r["mptnce_iqm"] <= r["mptnce_iqm_hi"]


def test_written_tables_carry_the_rules_and_are_byte_identical(better):
    tmp, _, _ = better
    a, b = tmp / "a" / "results", tmp / "b" / "results"
    names = [f"{t}.{x}" for t in ("table4", "table5", "prediction_rate") for x in ("csv", "md")]
    for name in [*names, "seed_metrics.csv"]:
        assert (a / "tables" / name).read_bytes() == (b / "tables" / name).read_bytes(), name
    assert (a / "README.md").read_bytes() == (b / "README.md").read_bytes()
    text = (a / "tables" / "table4.csv").read_text()
    assert not text.startswith("#")  # plain CSV: the rules are in tables/README.md
    for rule in tables.VERDICT_RULES:
        assert rule in (a / "tables" / "README.md").read_text()
        assert rule in (a / "tables" / "table4.md").read_text()
    back = pd.read_csv(a / "tables" / "table5.csv")
    assert list(back["verdict"]) == ["reproduced"] * 6
    assert "13000.0000" not in text and ".0000," in text  # fixed %.4f floats


def test_prediction_rate_table_from_the_runs(better):
    _, first, _ = better
    pr = first["tables"]["prediction_rate"]
    row = pr[(pr["method"] == "mptnce") & (pr["definition"] == "random_detector_in_box")]
    big, small = row[row["scenes"] == 1000].iloc[0], row[row["scenes"] == 100].iloc[0]
    assert big["seeds"] == SEEDS and big["successes"] == sum(950 + s % 5 for s in range(SEEDS))
    assert big["verdict_over_90"] == "reproduced"
    assert small["consistent_with_92"] == "consistent"
    assert big["interval_lo"] <= min(big["cp_lo"], big["seed_lo"])
    assert (pr.loc[pr["method"] == "maddpg", "verdict_over_90"] == "n/a (no paper claim)").all()
    assert pr["verdict_over_90"].map(bool).all() and pr["consistent_with_92"].map(bool).all()


def test_prediction_rate_verdicts_follow_the_rules():
    def runs(k: int, n: int, seeds: int) -> list[RunLog]:
        ev = {"final": {"p": {"scenes": n, "successes": {"random_detector_in_box": k}}}}
        ret = np.zeros((10, 2), np.float32)
        return [
            RunLog("prediction", "mptnce", s, ["a", "b"], ["detection", "interference"], ret, ev)
            for s in range(seeds)
        ]

    def get(df, n):
        sel = (df["definition"] == "random_detector_in_box") & (df["scenes"] == n)
        return df[(df["method"] == "mptnce") & sel].iloc[0]

    assert get(tables.prediction_table(runs(850, 1000, 5)), 1000)["verdict_over_90"] == (
        "not reproduced"
    )
    assert get(tables.prediction_table(runs(905, 1000, 5)), 1000)["verdict_over_90"] == (
        "inconclusive"
    )
    assert get(tables.prediction_table(runs(990, 1000, 2)), 1000)["verdict_over_90"] == (
        "inconclusive"
    )  # too few seeds
    r = get(tables.prediction_table(runs(80, 100, 5)), 100)
    assert r["consistent_with_92"] == "inconsistent"
    r = get(tables.prediction_table([]), 1000)
    assert r["verdict_over_90"] == "missing"


def test_figures_are_written_non_empty_and_linked(better):
    tmp, first, _ = better
    results = tmp / "a" / "results"
    readme = (results / "README.md").read_text()
    for stem in (
        "fig5_prediction_curves",
        "fig6_prediction_bars",
        "fig9_tracking_curves",
        "fig10_tracking_bars",
    ):
        png, pdf = results / "figures" / f"{stem}.png", results / "figures" / f"{stem}.pdf"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
        assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 5_000
        assert f"figures/{stem}.png" in readme and f"figures/{stem}.pdf" in readme
        assert first["figures"][stem] == [png, pdf]
    assert "SMOKE RUN" not in readme and "| prediction | MPT-NCE | 10 (" in readme
    assert "**reproduced**" in readme and "missing (no runs)" not in readme
    assert "| 0 | missing |" not in readme and "- reproduced: 12" in readme


def test_cli_entry_points_write_the_same_tables_and_link_only_drawn_figures(better, tmp_path):
    from reproduce.analysis.report import make_figures, make_readme, make_tables

    tmp, _, _ = better
    results = tmp_path / "results"
    paper = tmp / "paper"
    paths = make_tables(tmp / "runs", results, paper_dir=paper)
    assert [p.name for p in paths] == list(tables.TABLE_FILES)
    for p in paths:
        assert p.read_bytes() == (tmp / "a" / "results" / "tables" / p.name).read_bytes()
    readme = make_readme(tmp / "runs", results, paper_dir=paper).read_text()
    assert "not drawn yet" in readme and "figures/fig5_prediction_curves.png" not in readme
    unrendered = "Figures 7 and 8 (tracking without and with mutation): not in `figures/`"
    assert unrendered in readme and not _broken_figure_links(readme, results)
    drawn = make_figures(tmp / "runs", results, paper_dir=paper)
    assert sum(p.suffix in (".png", ".pdf") for p in drawn) == 8 and all(p.exists() for p in drawn)
    readme = make_readme(tmp / "runs", results, paper_dir=paper).read_text()
    assert "not drawn yet" not in readme and "](figures/fig10_tracking_bars.pdf)" in readme
    assert unrendered in readme and not _broken_figure_links(readme, results)


def _broken_figure_links(readme: str, results: Path) -> list[str]:
    links = re.findall(r"\]\((figures/[^)]+)\)", readme)
    return [t for t in links if not (results / t).exists()]


def test_runs_table_and_wall_times_come_from_the_manifests(better):
    tmp, _, _ = better
    df = pd.read_csv(tmp / "a" / "results" / "tables" / "runs.csv")
    assert len(df) == 4 * SEEDS
    assert list(df["seed"][:SEEDS]) == list(range(SEEDS))  # sorted: prediction maddpg first
    assert list(df["wall_time_s"][:SEEDS]) == [600.0 + 10 * s for s in range(SEEDS)]
    assert set(df["commit"]) == {"0123456789ab"} and set(df["torch_threads"]) == {1}
    assert df["started_utc"][3] == "2026-01-01T00:03:00Z" and df["finished_utc"].isna().all()
    readme = (tmp / "a" / "results" / "README.md").read_text()
    # 10 runs of 600..690 s: mean 645 s = 10.8 min, min 10.0, max 11.5, sum 6450 s = 1.79 h
    assert "| prediction | MADDPG | 10 | 10.8 min | 10.0 min | 11.5 min | 1.79 h |" in readme


def test_tables_but_runs_csv_rest_on_returns_eval_and_config_alone(better, tmp_path):
    """results/runs/README.md: the tables are computed from returns.npz and eval.json
    (config.json for the window), runs.csv from the manifests; learn.npz feeds none."""
    import json
    import shutil

    from reproduce.analysis.report import make_tables

    tmp, _, _ = better
    root = shutil.copytree(tmp / "runs", tmp_path / "runs")
    for m in root.glob("*/*/seed*/manifest.json"):
        manifest = {**json.loads(m.read_text()), "commit": "f" * 16, "wall_time_s": 1.0}
        atomic_write_json(m, manifest)
        (m.parent / "learn.npz").write_bytes(b"not read by any table")
    changed = [
        p.name
        for p in make_tables(root, tmp_path / "results", paper_dir=tmp / "paper")
        if p.read_bytes() != (tmp / "a" / "results" / "tables" / p.name).read_bytes()
    ]
    assert changed == ["runs.csv"]
    said = " ".join((Path(__file__).parents[1] / "results/runs/README.md").read_text().split())
    assert "is the source of `runs.csv`" in said and "`learn.npz` and the policies feed no" in said


def test_mptnce_worse_is_not_reproduced(tmp_path):
    root = write_runs(tmp_path / "runs", WORSE, seeds=range(5))
    out = make_all(root, tmp_path / "results", figures=False)
    for name in ("table4", "table5"):
        df = out["tables"][name]
        assert (df["verdict"] == "not reproduced").all(), df[["experiment", "curve", "verdict"]]
        assert (df["our_pct_hi"] < 0).all() and (df["prob_improvement"] == 0.0).all()
        assert (df["direction"] == "MPT-NCE worse").all()
    readme = (tmp_path / "results" / "README.md").read_text()
    figures = readme.split("## Figures")[1].split("## Verdict counts")[0]
    assert figures.count("| **not reproduced** |") == 4
    assert "**not reproduced** (direction: MPT-NCE worse)" in readme
    pr = out["tables"]["prediction_rate"]
    sel = (pr["method"] == "mptnce") & (pr["definition"] == "random_detector_in_box")
    assert pr.loc[sel & (pr["scenes"] == 1000), "verdict_over_90"].item() == "not reproduced"


def test_one_seed_quick_runs_of_one_experiment_are_inconclusive_missing_and_flagged(tmp_path):
    only = {("prediction", "maddpg"), ("prediction", "mptnce")}
    root = write_runs(tmp_path / "runs", BETTER, seeds=[0], only=only, quick=True)
    out = make_all(root, tmp_path / "results")
    for name in ("table4", "table5"):
        df = out["tables"][name]
        pred = df[df["experiment"] == "prediction"]
        assert (pred["verdict"] == "inconclusive").all()
        assert (df.loc[df["experiment"] == "tracking", "verdict"] == "missing").all()
    assert out["figures"]["fig9_tracking_curves"] == []
    assert (tmp_path / "results" / "figures" / "fig5_prediction_curves.png").stat().st_size
    readme = (tmp_path / "results" / "README.md").read_text()
    assert "SMOKE RUN (`--quick`)" in readme
    assert "fig9_tracking_curves | " in readme and "missing (no runs)" in readme
    assert "| tracking | MADDPG | 0 | missing |" in readme


@pytest.mark.parametrize(
    ("lo", "hi", "n", "want"),
    [
        (0.5, 9.0, 5, "MPT-NCE better"),
        (-9.0, -0.5, 5, "MPT-NCE worse"),
        (-1.0, 1.0, 5, "no clear difference"),
        (0.5, 9.0, 2, "NA"),
        (float("nan"), float("nan"), 5, "NA"),
    ],
)
def test_direction_rules(lo, hi, n, want):
    assert tables.direction(lo, hi, n, 10) == want and want in tables.DIRECTIONS


@pytest.mark.parametrize(
    ("verdicts", "never", "curves", "seeds", "want"),
    [
        (["reproduced", "reproduced"], 0, False, 3, "reproduced"),
        (["reproduced", "reproduced"], 1, True, 3, "not reproduced"),
        (["reproduced", "reproduced"], 1, False, 3, "reproduced"),
        (["inconclusive", "inconclusive"], 1, True, 2, "inconclusive"),
        (["reproduced", "direction only"], 0, False, 3, "direction only"),
        (["direction only", "inconclusive"], 0, False, 3, "inconclusive"),
        (["inconclusive", "not reproduced"], 0, False, 3, "not reproduced"),
        (["not reproduced", "missing"], 0, True, 3, "missing"),
    ],
)
def test_figure_verdict_rules(verdicts, never, curves, seeds, want):
    from reproduce.analysis.tables import figure_verdict

    assert figure_verdict(verdicts, never, curves, seeds) == want


def test_no_runs_at_all_still_writes_every_table(tmp_path):
    out = make_all(tmp_path / "nothing", tmp_path / "results")
    assert out["runs"] == 0
    for name in ("table4", "table5"):
        assert (out["tables"][name]["verdict"] == "missing").all()
        assert (tmp_path / "results" / "tables" / f"{name}.md").exists()
    assert "No finished runs" in (tmp_path / "results" / "README.md").read_text()


@pytest.mark.parametrize(
    ("lo", "hi", "paper", "n", "want"),
    [
        (10.0, 30.0, 23.52, 10, "reproduced"),
        (23.53, 23.53, 23.52, 10, "reproduced"),  # a point interval, within 0.01 pp
        (30.0, 50.0, 23.52, 10, "direction only"),
        (1.0, 5.0, 23.52, 10, "direction only"),
        (-5.0, 10.0, 23.52, 10, "not reproduced"),
        (-30.0, -10.0, 23.52, 10, "not reproduced"),
        (-5.0, 30.0, 23.52, 10, "inconclusive"),
        (10.0, 30.0, 23.52, 2, "inconclusive"),
        (math.nan, math.nan, 23.52, 10, "inconclusive"),
        (10.0, 30.0, 23.52, 0, "missing"),
    ],
)
def test_verdict_rules(lo, hi, paper, n, want):
    assert tables.verdict(lo, hi, paper, n, 10) == want


def test_every_committed_csv_reads_with_default_arguments():
    root = Path(__file__).resolve().parents[1] / "results"
    paths = sorted(root.rglob("*.csv"))
    assert len(paths) >= 8
    for path in paths:
        df = pd.read_csv(path)
        assert len(df.columns) > 1 and not any(str(c).startswith("#") for c in df.columns), path


def test_paper_numbers_kept_outside_the_checkout_are_linked_from_a_copy(tmp_path):
    """The Docker image keeps the paper's numbers outside the mounted results folder; the
    README written there links a copy beside it, so the link works on the host too."""
    (tmp_path / "image").mkdir()
    paper = fake_paper(tmp_path / "image", BETTER)
    (paper / "README.md").write_text("# the paper's numbers\n")
    runs = write_runs(tmp_path / "runs", BETTER, seeds=range(3))
    results = tmp_path / "mounted"
    make_all(runs, results, figures=False, paper_dir=paper)
    readme = (results / "README.md").read_text()
    assert "are in [paper/](paper/README.md)" in readme
    assert (results / "paper" / "README.md").read_bytes() == (paper / "README.md").read_bytes()
