"""``reproduce check`` reads every run folder once and lists every problem in one pass,
with an exit code a script can use: the committed results have none; a copy with several
damaged runs gets each of them named, by file and by what is wrong."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from reproduce.cli import main
from reproduce.run.check import check, check_folder
from reproduce.store.atomic import atomic_save_npz

ROOT = Path(__file__).resolve().parents[1]
GROUP = Path("runs") / "tracking" / "maddpg"


@pytest.fixture
def copy(tmp_path) -> Path:
    shutil.copytree(ROOT / "results" / GROUP, tmp_path / GROUP)
    return tmp_path


def _returns(folder: Path) -> dict:
    with np.load(folder / "returns.npz") as z:
        return {k: z[k] for k in z.files}


def test_the_committed_results_have_no_problem(capsys):
    assert main(["check", "--results", str(ROOT / "results")]) == 0
    assert "run folder(s) under" in capsys.readouterr().out.splitlines()[-1]


def test_every_damaged_run_is_listed_in_one_pass(copy, capsys):
    runs = copy / GROUP
    data = (runs / "seed1" / "returns.npz").read_bytes()
    (runs / "seed1" / "returns.npz").write_bytes(data[: len(data) // 2])  # truncated
    nan = _returns(runs / "seed4")
    nan["returns"][7, 1] = np.nan
    atomic_save_npz(runs / "seed4" / "returns.npz", **nan)
    m = json.loads((runs / "seed6" / "manifest.json").read_text())
    (runs / "seed6" / "manifest.json").write_text(json.dumps({**m, "config_hash": "0" * 16}))
    (runs / "seed8" / "eval.json").unlink()  # a finished run's file gone
    short = _returns(runs / "seed9")
    short["returns"] = short["returns"][:100]
    atomic_save_npz(runs / "seed9" / "returns.npz", **short)
    cfg = json.loads((runs / "seed2" / "config.json").read_text())
    cfg["maddpg"]["batch_size"] += 1  # edited after training: the hash no longer fits
    (runs / "seed2" / "config.json").write_text(json.dumps(cfg))

    assert main(["check", "--results", str(copy)]) == 1
    out = capsys.readouterr().out
    expect = {
        "seed1": "returns.npz: unreadable or truncated",
        "seed4": "returns.npz: 1 non-finite value(s)",
        "seed6": "manifest.json: config_hash 0000000000000000 is not config.json's",
        "seed8": "eval.json: missing, but manifest.json marks the run finished",
        "seed9": "returns.npz: 100 episodes, but the finished run has 25000",
        "seed2": "config.json: config_hash",
    }
    for seed, text in expect.items():
        assert f"{runs / seed}: {text}" in out, (seed, out)
    assert out.splitlines()[-1].endswith("6 problem(s) in 6 folder(s)")
    for seed in ("seed0", "seed3", "seed5", "seed7"):
        assert f"{runs / seed}:" not in out


def test_unreadable_json_and_a_folder_without_its_config_are_named(copy):
    folder = copy / GROUP / "seed0"
    (folder / "manifest.json").write_text('{"status": "finished", ')
    (folder / "config.json").unlink()
    problems = check_folder(folder)
    assert any(p.startswith("manifest.json: unreadable (JSONDecodeError") for p in problems)
    assert "config.json: missing (every run folder starts with it)" in problems
    assert check(copy)[0] == 1


def test_a_missing_results_folder_is_a_usage_error(tmp_path, capsys):
    assert main(["check", "--results", str(tmp_path / "nowhere")]) == 2
    assert "is not a folder" in capsys.readouterr().err
