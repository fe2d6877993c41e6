"""A reviewer's rerun: ``verify-run`` says byte-identical on the kernels that trained a run
and finds a difference made by other kernels or in the data; ``compare-rerun`` pairs runs
by config hash, refuses a rerun without a committed twin by name, and judges a rerun
against the committed seeds; manifest commands carry no machine's paths."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from reproduce.cli import main
from reproduce.run.config import ExperimentConfig, quick
from reproduce.run.train import train
from reproduce.store.atomic import atomic_save_npz, read_json
from reproduce.store.manifest_paths import relative_command, rewrite
from reproduce.studies.reruns import compare as rerun_compare
from reproduce.studies.reruns.verify_run import compare_returns

ROOT = Path(__file__).resolve().parents[1]


def _run(results: Path, seed: int = 0, method: str = "maddpg") -> Path:
    cfg = quick(ExperimentConfig(experiment="tracking", method=method, seed=seed))
    return train(cfg, results, progress=False)


def test_verify_run_is_identical_where_the_run_was_trained(tmp_path, capsys):
    folder = _run(tmp_path / "committed")
    capsys.readouterr()
    assert main(["verify-run", str(folder)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("byte-identical: the first 48 episodes")
    assert "torch CPU capability" in out


def test_verify_run_finds_a_changed_episode(tmp_path, capsys):
    folder = _run(tmp_path / "committed")
    with np.load(folder / "returns.npz") as z:
        data = {k: z[k] for k in z.files}
    data["returns"][30, 2] += 1e-3
    atomic_save_npz(folder / "returns.npz", **data)
    capsys.readouterr()
    assert main(["verify-run", str(folder), "--episodes", "40"]) == 1
    assert "first difference at episode 30" in capsys.readouterr().out


@pytest.mark.skipif(
    torch.backends.cpu.get_cpu_capability() == "DEFAULT",
    reason="this CPU already runs torch's DEFAULT kernels: nothing to force",
)
def test_verify_run_finds_the_difference_other_kernels_make(tmp_path):
    folder = _run(tmp_path / "committed")
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "default", "OMP_NUM_THREADS": "1"}
    res = subprocess.run(
        [sys.executable, "-m", "reproduce", "verify-run", str(folder)],
        env=env, capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert res.returncode == 1, res.stdout + res.stderr
    assert "first difference at episode 0" in res.stdout
    assert "capability DEFAULT" in res.stdout


def test_verify_run_against_an_existing_rerun(tmp_path, capsys):
    folder = _run(tmp_path / "committed")
    copy = tmp_path / "rerun" / "seed0"
    shutil.copytree(folder, copy)
    capsys.readouterr()
    assert main(["verify-run", str(folder), "--against", str(copy)]) == 0
    assert "- rerun:" in capsys.readouterr().out
    other = _run(tmp_path / "committed", seed=1)
    assert main(["verify-run", str(folder), "--against", str(other)]) == 2
    assert "another config" in capsys.readouterr().err


def test_compare_returns_reports_where_and_how_much():
    a = np.zeros((10, 3), np.float32)
    b = a.copy()
    b[4:, 1] = 0.5
    out = compare_returns(a, b)
    assert not out["identical"] and out["first_difference"] == 4
    assert out["identical_episodes"] == 4 and out["max_abs_diff"] == 0.5
    assert compare_returns(a, a.copy())["identical"]


def test_verify_run_refuses_what_is_not_a_finished_run(tmp_path, capsys):
    assert main(["verify-run", str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_compare_rerun_pairs_by_hash_and_judges_against_the_committed_seeds(tmp_path, capsys):
    committed = tmp_path / "results"
    for seed in range(4):
        _run(committed, seed)
    rerun = tmp_path / "rerun"
    for seed in (1, 2, 3):
        shutil.copytree(committed / "runs" / "tracking" / "maddpg" / f"seed{seed}",
                        rerun / "runs" / "tracking" / "maddpg" / f"seed{seed}")  # fmt: skip
    df = rerun_compare.compare(rerun, committed)
    assert set(df["group"]) == {"runs/tracking/maddpg"}
    assert (df["seeds"] == 3).all() and (df["verdict"] == "consistent").all()
    assert (df["committed_seeds"] == 4).all() and (df["rerun_seeds"] == "1,2,3").all()
    capsys.readouterr()
    assert main(["compare-rerun", str(rerun), "--results", str(committed)]) == 0
    assert capsys.readouterr().out.startswith("# Rerun against the committed runs: **consistent**")
    # reruns far outside the committed seeds' spread differ: 3 of 7 pooled runs can be
    # told apart (p = 1/35), where 1 of 5 could not (p >= 1/5, and the report says so)
    for seed in (1, 2, 3):
        folder = rerun / "runs" / "tracking" / "maddpg" / f"seed{seed}"
        with np.load(folder / "returns.npz") as z:
            data = {k: z[k] for k in z.files}
        data["returns"] = data["returns"] + 1000.0
        atomic_save_npz(folder / "returns.npz", **data)
    df = rerun_compare.compare(rerun, committed)
    assert (df.loc[df["quantity"].str.startswith("table4"), "verdict"] == "differs").all()
    assert main(["compare-rerun", str(rerun), "--results", str(committed)]) == 1
    shutil.rmtree(rerun / "runs" / "tracking" / "maddpg" / "seed2")
    shutil.rmtree(rerun / "runs" / "tracking" / "maddpg" / "seed3")
    capsys.readouterr()
    assert main(["compare-rerun", str(rerun), "--results", str(committed)]) == 0
    assert "cannot flag any shift" in capsys.readouterr().out


def test_a_rerun_kept_inside_the_results_is_not_its_own_twin(tmp_path):
    committed = tmp_path / "results"
    _run(committed, 0)
    rerun = committed / "reruns" / "other-cpu"
    shutil.copytree(committed / "runs", rerun / "runs")
    [(rerun_folder, twin)], _ = rerun_compare.pair(rerun, committed)
    assert twin == committed / "runs" / "tracking" / "maddpg" / "seed0"
    assert rerun_folder == rerun / "runs" / "tracking" / "maddpg" / "seed0"


def test_compare_rerun_refuses_a_config_without_a_committed_twin(tmp_path, capsys):
    committed, rerun = tmp_path / "results", tmp_path / "rerun"
    _run(committed, 0)
    _run(rerun, 0, method="mptnce")
    assert main(["compare-rerun", str(rerun), "--results", str(committed)]) == 2
    err = capsys.readouterr().err
    assert "has the config of" in err and "mptnce/seed0" in err


def test_commands_are_recorded_without_machine_paths(tmp_path):
    root = Path("/somewhere/checkout")
    argv = ["/somewhere/checkout/reproduce/__main__.py", "all", "--results",
            "/elsewhere/main/results", "--out=/somewhere/checkout/out/x"]  # fmt: skip
    assert relative_command(argv, root) == "python -m reproduce all --results results --out=out/x"
    m = tmp_path / "runs" / "a" / "manifest.json"
    m.parent.mkdir(parents=True)
    m.write_text('{\n  "command": "/x/reproduce/__main__.py all --results /x/results",\n'
                 '  "seed": 0\n}\n')  # fmt: skip
    assert rewrite(tmp_path, Path("/x")) == [m]
    assert read_json(m) == {"command": "python -m reproduce all --results results", "seed": 0}
    assert rewrite(tmp_path, Path("/x")) == []  # already relative: untouched


def test_results_readme_lists_each_rerun_verdict(tmp_path):
    from reproduce.studies.readme import study_sections

    row = {"group": "runs/tracking/maddpg", "rerun_seeds": "0", "rerun_mean": 1.0,
           "committed_same_seeds_mean": 1.0, "committed_mean": 1.0, "committed_seeds": 10,
           "distance_se": 9.0, "p_family": 0.01, "differs_beyond": 2.0, "critical_se": 3.0,
           "smallest_p": 0.003, "se": 1.0, "seeds": 3}  # fmt: skip
    df = pd.DataFrame([
        {**row, "quantity": "table4 overall", "verdict": "differs"},
        *({**row, "quantity": f"table5 {c}", "verdict": "differs"} for c in ("a", "b")),
    ])  # fmt: skip
    folder = tmp_path / "reruns" / "laptop"
    folder.mkdir(parents=True)
    (folder / "compare.md").write_text(rerun_compare.markdown(df, Path("reruns/laptop")))
    text = "\n".join(study_sections(tmp_path))
    assert "- [reruns/laptop/compare.md](reruns/laptop/compare.md): **differs**; 3 of 3" in text
    assert study_sections(tmp_path / "nothing") == []
    with pytest.raises(ValueError, match="not a compare-rerun output"):
        rerun_compare.headline("# Something else\n")
