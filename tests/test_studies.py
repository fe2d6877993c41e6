"""The two studies of issue "is MPT-NCE's advantage anywhere?": the standard benchmark
(``reproduce/studies/benchmark/``) and the readings grid (``reproduce/studies/robustness/``): their
plans, and their tables filled end to end by ``--quick`` runs."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from reproduce.cli import main
from reproduce.store.runfolder import teams_of
from reproduce.studies.benchmark import plan as benchmark
from reproduce.studies.calibration import plan as cal
from reproduce.studies.robustness import plan as robustness

ENV = {"half_extent": 0.5, "arena_scaling": "layout", "collision_bonus": 5.0}


def _select(results, provisional=False):
    (results / "calibration").mkdir(parents=True, exist_ok=True)
    chosen = {e: {"env": ENV, "provisional": provisional} for e in cal.EXPERIMENTS}
    (results / "calibration" / "selection.json").write_text(json.dumps(chosen))


def test_benchmark_plan_is_mpe2_exact_with_both_methods_and_ten_seeds(tmp_path):
    plan = benchmark.plan(tmp_path)
    assert len(plan) == 2 * 2 * 10
    assert {(c.experiment, c.method) for c, _ in plan[:4]} == {
        (s, m) for s in benchmark.SCENES for m in ("maddpg", "mptnce")
    }
    for cfg, root in plan:
        physics = cfg.scene_config().physics
        assert physics.integrator == "farama" and physics.sign == "farama"  # as mpe2
        assert root == tmp_path / "benchmark" and cfg.episodes == 25_000
    with pytest.raises(ValueError, match="benchmark scenes must be among"):
        benchmark.plan(tmp_path, scenes=["prediction"])


def test_mpe_adversaries_are_the_chasing_team():
    names = ["leadadversary_0", "adversary_0", "agent_0", "detector_1", "interferer_0"]
    assert teams_of(names) == ["detection", "detection", "interference", "detection",
                               "interference"]  # fmt: skip


def test_robustness_plan_shares_the_calibrated_runs_and_isolates_the_rest(tmp_path):
    with pytest.raises(ValueError, match="calibrate table"):
        robustness.plan(tmp_path)
    _select(tmp_path, provisional=True)
    with pytest.raises(ValueError, match="no final calibrated reading for prediction"):
        robustness.plan(tmp_path)
    _select(tmp_path)
    calibrated = {c.hash(): r for c, r in cal.protocol_plan(tmp_path)}
    plan = robustness.plan(tmp_path)
    # default: 2 experiments x 2 methods x 5 seeds, all the calibrated protocol's runs;
    # three MPT-NCE-only readings x 10; literal-terminal: both methods x 10 (D15)
    assert len(plan) == 20 + 3 * 10 + 20
    shared = [(c, r) for c, r in plan if c.hash() in calibrated]
    assert len(shared) == 20 and all(calibrated[c.hash()] == r for c, r in shared)
    own = [(c, r) for c, r in plan if c.hash() not in calibrated]
    assert {r.name for _, r in own} == set(robustness.NAMES) - {"default"}
    for c, r in own:
        assert c.scene_config().half_extent == 0.5  # the calibrated scene
        assert c.maddpg.truncation_as_done == (r.name == "literal-terminal")  # D15 only there
        assert (c.method == "maddpg") == (r.name == "literal-terminal" and c.method == "maddpg")
        if r.name == "literal-terminal":
            assert c.maddpg.truncation_as_done and (
                c.method == "maddpg" or c.mptnce.target_form == "literal"
            )
    strong = [c for c, r in own if r.name == "table3-strong"][0].mptnce
    assert (strong.alpha, strong.delta, strong.beta, strong.phi) == (0.6, 0.4, 0.6, 0.4)


@pytest.mark.slow
def test_quick_studies_fill_every_cell(tmp_path):
    _select(tmp_path)
    args = ["--quick", "--seeds", "0-2", "--results", str(tmp_path)]
    assert main(["robustness", "train", "--jobs", "2", *args]) == 0
    assert main(["robustness", "report", *args]) == 0
    assert not (tmp_path / "calibrated").exists()  # smoke runs stay out of the real folders
    df = pd.read_csv(tmp_path / "robustness" / "quick" / "table.csv")
    assert set(df["reading"]) == set(robustness.NAMES)
    assert len(df) == len(robustness.NAMES) * (1 + 12)  # prediction rate + 12 table rows
    assert not df["verdict"].isin(["missing"]).any()
    assert (df["mptnce_seeds"] == 3).all() and (df["maddpg_seeds"] == 3).all()
    md = (tmp_path / "robustness" / "quick" / "table.md").read_text()
    assert "SMOKE RUN" in md and "| table5 tracking detection |" in md
    assert "| **headline claims** |" in md and "missing" not in md.split("**all rows**")[1]
    assert (tmp_path / "robustness" / "quick" / "fig_robustness.png").stat().st_size > 0
    assert set(df["table"]) == {"rate", "table4", "table5"}

    assert main(["benchmark", "train", "--jobs", "2", *args]) == 0
    assert main(["benchmark", "report", *args]) == 0
    bench = pd.read_csv(tmp_path / "benchmark" / "quick" / "table.csv")
    assert len(bench) == 2 * 3 * 2  # scenes x curves x measures
    assert (bench["maddpg_n"] == 3).all() and (bench["mptnce_n"] == 3).all()
    assert bench["direction"].isin(["MPT-NCE better", "MPT-NCE worse",
                                    "no clear difference"]).all()  # fmt: skip
    assert (tmp_path / "benchmark" / "quick" / "fig_benchmark.png").stat().st_size > 0
    assert "SMOKE RUN" in (tmp_path / "benchmark" / "quick" / "table.md").read_text()
    assert not (tmp_path / "benchmark" / "runs").exists()
    returns = tmp_path / "benchmark" / "quick" / "runs" / "simple_world_comm" / "maddpg" / "seed0"
    assert json.loads((returns / "config.json").read_text())["env"]["physics"]["integrator"] == (
        "farama"
    )


def test_study_cli_names_bad_subsets():
    with pytest.raises(SystemExit, match=r"--only must be a comma-separated subset of "
                       r"\('simple_tag', 'simple_world_comm'\)"):  # fmt: skip
        main(["benchmark", "status", "--only", "simple_spread"])
    with pytest.raises(SystemExit, match=r"--only must be a comma-separated subset of "
                       r"\('default', 'own-masked'"):  # fmt: skip
        main(["robustness", "status", "--only", "masked"])


def test_benchmark_rows_of_a_paper_scene_equal_its_protocol_tables():
    """The benchmark table's paper-scene rows are the protocol's Table 4 / 5 numbers, not
    a second bootstrap of the same seeds."""
    from reproduce.analysis.tables import table4, table5
    from reproduce.studies.benchmark.table import benchmark_table
    from tests.test_tables_figures import BETTER, SEEDS, synthetic_run

    runs = [synthetic_run("tracking", m, s, BETTER[("tracking", m)])
            for m in ("maddpg", "mptnce") for s in range(SEEDS)]  # fmt: skip
    bench = benchmark_table({"tracking (default reading)": runs})
    for name, table, measure in (("table4", table4(runs), "stable_reward"),
                                 ("table5", table5(runs), "stable_time")):  # fmt: skip
        for _, row in table[table["experiment"] == "tracking"].iterrows():
            b = bench[(bench["curve"] == row["curve"]) & (bench["measure"] == measure)].iloc[0]
            for col in ("maddpg_mean_lo", "mptnce_mean_hi", "our_pct", "our_pct_lo", "our_pct_hi"):
                assert b[col] == row[col], (name, row["curve"], col)
            assert b["direction"] == row["direction"]


def test_robustness_tally_counts_every_row_once():
    """The tally rows under the robustness table: per reading, each verdict's count over
    all 13 rows and over the five headline claims, with rows lacking runs as missing."""
    from reproduce.studies.robustness.table import HEADLINE, table_markdown, tally

    claims = list(HEADLINE) + [f"table4 row {i}" for i in range(8)]
    verdicts = ["reproduced", "not reproduced", "inconclusive", "missing", "direction only"]
    df = pd.DataFrame([
        {"claim": c, "reading": name, "verdict": verdicts[(i + k) % 5], "value": 1.0,
         "lo": 0.0, "hi": 2.0, "mptnce_seeds": 5, "maddpg_seeds": 5}
        for k, name in enumerate(("default", "own-masked")) for i, c in enumerate(claims)
    ])  # fmt: skip
    t = tally(df, ("default", "own-masked")).set_index(["reading", "scope"])
    assert t.loc[("default", "all")].to_dict() == {
        "rows": 13, "reproduced": 3, "direction only": 2, "not reproduced": 3,
        "inconclusive": 3, "missing": 2,
    }  # fmt: skip
    assert t.loc[("default", "headline")].to_dict() == {
        "rows": 5, "reproduced": 1, "direction only": 1, "not reproduced": 1,
        "inconclusive": 1, "missing": 1,
    }  # fmt: skip
    assert t.loc[("own-masked", "all"), "reproduced"] == 2  # shifted by one verdict
    md = table_markdown(df, ("default", "own-masked"))
    assert ("| **headline claims** | 1 of 5 reproduced (1 direction only, 1 not, 1 "
            "inconclusive), 1 missing |") in md  # fmt: skip


def test_the_summary_gives_no_interval_from_one_seed(tmp_path):
    """One seed per method: the bootstrap interval of MPT-NCE's % is that one value twice
    (it read 'inconclusive: 0.00% [0.00, 0.00]'); the cell says there is none. Two seeds
    give one."""
    import shutil
    from pathlib import Path

    from reproduce.analysis.tables import compute_tables
    from reproduce.protocol import EXPERIMENTS, METHODS
    from reproduce.store.runfolder import finished_runs
    from reproduce.studies.calibration.report import ROWS, verdict_cell
    from reproduce.studies.summary import summary_section

    committed = Path(__file__).resolve().parents[1] / "results" / "runs"
    for e in EXPERIMENTS:
        for m in METHODS:
            shutil.copytree(committed / e / m / "seed0", tmp_path / "runs" / e / m / "seed0")
    tables = compute_tables(finished_runs(tmp_path / "runs"))
    text = "\n".join(summary_section(tmp_path, tables, None))
    assert text.count("(1 seed: no interval)") == len(ROWS)
    assert "[0.00, 0.00]" not in text
    row = tables["table4"].iloc[0].copy()
    row["maddpg_n"] = row["mptnce_n"] = 2
    assert verdict_cell(row).endswith(f"[{row['our_pct_lo']:.2f}, {row['our_pct_hi']:.2f}]")
