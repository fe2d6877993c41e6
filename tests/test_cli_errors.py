"""What a user who gets something wrong sees: a message naming the problem (never a raw
traceback), and no file written or changed."""

import json
import os
import re
import shutil

import numpy as np
import pytest
import torch

from reproduce.cli import build_parser, main, main_all
from reproduce.run import worker
from reproduce.run.config import ExperimentConfig, quick
from reproduce.run.train import train

TRAIN = ["train", "--experiment", "prediction", "--method", "maddpg", "--quick"]


def _files(root):
    return {p: p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    root = tmp_path_factory.mktemp("finished")
    cfg = quick(ExperimentConfig(experiment="prediction", method="maddpg", seed=2))
    train(cfg, root, progress=False)
    return root


@pytest.fixture
def results(finished, tmp_path):
    shutil.copytree(finished, tmp_path / "r")
    return tmp_path / "r"


def _run_folder(root):
    return root / "runs" / "prediction" / "maddpg" / "seed2"


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without a GPU")
def test_cuda_without_a_gpu_fails_before_writing_anything(tmp_path, capsys):
    assert main([*TRAIN, "--device", "cuda", "--results", str(tmp_path)]) == 2
    assert "no such CUDA device here" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([*TRAIN, "--set", "experiment=tracking"], "override ['experiment']: use --experiment"),
        ([*TRAIN, "--set", "seed=7"], "use --seed instead"),
        ([*TRAIN, "--set", "quick=false"], "use --quick instead"),
        (["all", "--quick", "--set", "method=mptnce"], "use --methods instead"),
    ],
)  # fmt: skip
def test_set_cannot_override_fields_with_their_own_flag(argv, message, tmp_path, capsys):
    assert main([*argv, "--results", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_interrupt_says_how_to_resume(monkeypatch, tmp_path, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(worker, "train_one", interrupted)
    assert main([*TRAIN, "--results", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "run the same command again to resume" in err


TRAINING_VERBS = [
    TRAIN,
    ["all", "--quick", "--experiments", "prediction", "--seeds", "0"],
    ["benchmark", "train", "--quick", "--only", "simple_tag", "--seeds", "0"],
]
"""Verbs that train a plan: the launcher checks their results folder and launcher (a
verb's own plan may refuse first: robustness and calibrate protocol without a calibration)."""


@pytest.mark.parametrize("argv", TRAINING_VERBS, ids=lambda a: " ".join(a[:2]))
def test_results_path_that_is_a_file(argv, tmp_path, capsys):
    target = tmp_path / "results"
    target.write_text("x")
    assert main([*argv, "--results", str(target)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert target.read_text() == "x"


@pytest.mark.parametrize("argv", TRAINING_VERBS[1:], ids=lambda a: " ".join(a[:2]))
def test_address_without_the_ray_launcher_is_refused(argv, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([*argv, "--results", str(out), "--address", "auto"]) == 2
    assert "--address needs --launcher ray" in capsys.readouterr().err
    assert not out.exists()


def test_read_only_results_folder(monkeypatch, tmp_path, capsys):
    # root ignores permission bits, so the check's own probe is made to say "not writable"
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    assert main([*TRAIN, "--results", str(tmp_path / "out")]) == 2
    assert "is not writable" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("truncated", r"corrupted run file .*returns.npz"),
        ("empty_config", r"corrupted run file .*config.json: missing field\(s\)"),
        ("nan", r"returns must be finite .* 1 non-finite"),
        ("short", r"10 episodes, but .*manifest.json marks the run finished after 48"),
    ],
)
def test_damaged_run_files_are_refused_naming_the_file(results, damage, message, capsys):
    folder = _run_folder(results)
    path = folder / ("config.json" if damage == "empty_config" else "returns.npz")
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:100])
    elif damage == "empty_config":
        path.write_text("{}")
    else:
        with np.load(path) as z:
            arrays = dict(z)
        arrays["returns"] = arrays["returns"][:10] if damage == "short" else arrays["returns"]
        if damage == "nan":
            arrays["returns"][3, 1] = np.nan
        np.savez_compressed(path, **arrays)
    before = _files(results)
    assert main(["tables", "--results", str(results)]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert _files(results) == before  # nothing written beside the refusal


def test_eval_without_the_final_policy_and_with_zero_scenes(results, capsys):
    (_run_folder(results) / "policy_final.pt").unlink()
    argv = ["eval", "--quick", "--experiments", "prediction", "--methods", "maddpg",
            "--seeds", "2", "--results", str(results)]  # fmt: skip
    assert main(argv) == 2
    assert "policy_final.pt is missing" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*argv, "--scenes", "0"])
    assert "--scenes: must be an integer >= 1, got '0'" in capsys.readouterr().err


def test_status_tells_quick_runs_from_full_ones(results, capsys):
    argv = ["status", "--experiments", "prediction", "--methods", "maddpg", "--seeds", "2",
            "--results", str(results)]  # fmt: skip
    assert main([*argv, "--quick"]) == 0
    assert capsys.readouterr().out.startswith("finished 1")
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("finished 0") and "other config 1" in out


def test_every_option_has_help_and_reproduce_all_takes_set_and_device(monkeypatch):
    parser = build_parser()
    subs = next(a for a in parser._actions if a.dest == "command").choices
    for name, sub in subs.items():
        for action in sub._actions:
            if action.dest != "help":
                assert action.help, f"reproduce {name} {action.option_strings or action.dest}"
    seen = []
    monkeypatch.setattr("reproduce.cli.main", lambda argv: seen.append(argv) or 0)
    assert main_all(["--quick", "--set", "env.arena=open", "--device", "cpu"]) == 0
    argv = " ".join(seen[0])
    assert "--set env.arena=open --device cpu --launcher local" in argv


def test_config_json_of_a_finished_run_is_untouched_by_a_refused_config(results):
    before = json.loads((_run_folder(results) / "config.json").read_text())
    assert main([*TRAIN, "--seed", "2", "--set", "maddpg.batch_size=16",
                 "--results", str(results)]) == 2  # fmt: skip
    assert json.loads((_run_folder(results) / "config.json").read_text()) == before


def test_config_describe_shows_every_field_its_default_and_its_reading(capsys):
    assert main(["config", "--describe", "--experiment", "tracking"]) == 0
    out = capsys.readouterr().out
    for name, default, reading in (
        ("env.arena_scaling", "'walls_only'", "D26"),
        ("env.eq11_targets", "'all'", "D28"),
        ("env.mutation.growth", "2.0", "D19"),
        ("mptnce.alpha", "0.8", "Eq. 7"),
        ("maddpg.gamma", "0.95", "D2"),
    ):
        block = out.split(f"\n{name} = {default}\n", 1)
        assert len(block) == 2, name
        assert reading in block[1].split("\n\n")[0].split("\n")[0], (name, reading)
    assert out.count("\nenv.") > 30 and out.count("\nmaddpg.") > 10
