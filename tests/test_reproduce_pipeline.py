"""The experiment pipeline end to end: the quick protocol, resuming, and bad input."""

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from reproduce.cli import main, main_all
from reproduce.run.config import ExperimentConfig, explain, quick
from reproduce.run.train import RunConflict, train
from reproduce.store.runfolder import run_folder
from reproduce.studies.protocol.plan import resolve

pytestmark = pytest.mark.slow


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    against = Path(__file__).resolve().parents[1] / "results"
    assert main_all(["--quick", "--results", str(out), "--against", str(against)]) == 0
    return out


def test_quick_runs_have_no_committed_twin_so_the_rerun_step_says_so_and_skips(quick_results):
    from reproduce.studies.protocol import commands
    from reproduce.studies.reruns import commands as reruns

    screen = reruns.rerun_step(quick_results, Path(__file__).resolve().parents[1] / "results")
    assert screen.startswith("rerun comparison skipped: none of its 8 finished run(s) has a")
    assert not (quick_results / reruns.RERUN_FILE).exists()
    assert "| prediction rate > 90% |" in commands.summary_screen(quick_results)


def test_quick_protocol_writes_every_figure_and_table(quick_results):
    figures = {p.name for p in (quick_results / "figures").iterdir()}
    for stem in ("fig5_prediction_curves", "fig6_prediction_bars", "fig9_tracking_curves",
                 "fig10_tracking_bars"):  # fmt: skip
        assert {f"{stem}.png", f"{stem}.pdf"} <= figures
    for stem in ("fig4_prediction_scenes", "fig7_tracking_no_mutation", "fig8_tracking_mutation"):
        assert f"{stem}.png" in figures  # rendered scenes (Figs. 4, 7, 8)
    for name in ("table4", "table5", "prediction_rate"):
        for ext in ("csv", "md"):
            assert (quick_results / "tables" / f"{name}.{ext}").stat().st_size > 0
    for name in ("table4", "table5"):
        df = pd.read_csv(quick_results / "tables" / f"{name}.csv")
        assert len(df) == 6  # 2 experiments x 3 curves
        assert df["verdict"].notna().all() and (df["verdict"].str.len() > 0).all()
        numeric = df.select_dtypes("number").to_numpy()
        assert numeric.size and np.isfinite(numeric[~np.isnan(numeric)]).all()
        assert not df.filter(like="mean").isna().any().any()
    readme = (quick_results / "README.md").read_text()
    assert "SMOKE RUN" in readme.upper()
    runs = sorted((quick_results / "runs").glob("*/*/seed*/manifest.json"))
    assert len(runs) == 8  # 2 experiments x 2 methods x 2 seeds
    for m in runs:
        manifest = json.loads(m.read_text())
        assert manifest["status"] == "finished" and manifest["learn_rounds"] > 0
        evaluation = json.loads((m.parent / "eval.json").read_text())["final"]
        assert math.isfinite(evaluation["mean_return"]["overall"])


def test_mid_training_policy_is_not_the_final_one(quick_results):
    # Figure 4(b): the half-way policy must survive the last episode (a multiple of it too)
    for folder in sorted(
        p.parent for p in (quick_results / "runs").glob("*/*/seed*/manifest.json")
    ):
        mid = (folder / "policy_mid.pt").read_bytes()
        assert mid != (folder / "policy_final.pt").read_bytes(), folder


def test_learn_log_has_per_team_columns(quick_results):
    from reproduce.store.runfolder import load_learn

    for m in (quick_results / "runs").glob("*/*/seed*/manifest.json"):
        log = load_learn(m.parent)
        for stat in ("critic_loss", "actor_loss", "q_mean", "target_mean"):
            per_team = [log[f"{stat}_{team}"] for team in ("detection", "interference")]
            assert np.isfinite(per_team).all() and per_team[0].size == log[stat].size > 0
            assert not np.allclose(per_team[0], per_team[1])
        own = log["own_critic_loss_detection"]
        assert np.isfinite(own).all() == ("mptnce" in str(m)), m


def test_second_invocation_trains_nothing(quick_results, capsys):
    before = _digest(quick_results / "runs")
    assert main(["all", "--quick", "--results", str(quick_results)]) == 0
    assert "8 finished, 0 to train" in capsys.readouterr().out
    assert _digest(quick_results / "runs") == before


def test_tables_are_byte_identical_when_regenerated(quick_results):
    tables = quick_results / "tables"
    before = _digest(tables)
    assert main(["tables", "--results", str(quick_results)]) == 0
    assert _digest(tables) == before


def _cfg(seed=3, **over):
    cfg = quick(ExperimentConfig(experiment="tracking", method="mptnce", seed=seed))
    return cfg.with_overrides(over) if over else cfg


RESULT_FILES = ("returns.npz", "eval.json", "policy_final.pt", "policy_mid.pt", "learn.npz")


def test_interrupted_run_resumes_to_the_same_result(tmp_path):
    cfg = _cfg()
    whole = run_folder(train(cfg, tmp_path / "a", progress=False).parent.parent.parent.parent, cfg)
    part = train(cfg, tmp_path / "b", progress=False, stop_after=20)
    assert (part / "resume.pt").exists() and not (part / "manifest.json").exists()
    train(cfg, tmp_path / "b", progress=False)
    for name in RESULT_FILES:
        assert (whole / name).read_bytes() == (part / name).read_bytes(), name
    first, second = (json.loads((f / "manifest.json").read_text()) for f in (whole, part))
    assert (first["resumes"], second["resumes"]) == (0, 1)
    for m in (first, second):
        assert m["started_utc"] <= m["finished_utc"] and m["finished_utc"].endswith("Z")
    # every sitting's CPU kernels are recorded; one machine, so nothing is flagged
    cap = torch.backends.cpu.get_cpu_capability()
    assert (first["cpu_capabilities"], second["cpu_capabilities"]) == ([cap], [cap, cap])
    assert not first["cpu_capability_changed"] and not second["cpu_capability_changed"]


def test_killed_process_resumes_to_the_same_result(tmp_path):
    cfg_args = ["--experiment", "prediction", "--method", "maddpg", "--seed", "1", "--quick",
                "--set", "episodes=160", "--set", "checkpoint_every=8"]  # fmt: skip
    cmd = [sys.executable, "-m", "reproduce", "train", *cfg_args]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run([*cmd, "--results", str(tmp_path / "a")], check=True, env=env,
                   capture_output=True)  # fmt: skip
    proc = subprocess.Popen([*cmd, "--results", str(tmp_path / "b")], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    folder = tmp_path / "b" / "runs" / "prediction" / "maddpg" / "seed1"
    deadline = time.time() + 120
    while not (folder / "resume.pt").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    if (folder / "manifest.json").exists():
        pytest.skip("the run finished before it could be killed")
    subprocess.run([*cmd, "--results", str(tmp_path / "b")], check=True, env=env,
                   capture_output=True)  # fmt: skip
    whole = tmp_path / "a" / "runs" / "prediction" / "maddpg" / "seed1"
    for name in RESULT_FILES:
        assert (whole / name).read_bytes() == (folder / name).read_bytes(), name


def test_finished_run_is_never_overwritten_by_another_config(tmp_path):
    cfg = _cfg(seed=4)
    folder = train(cfg, tmp_path, progress=False)
    before = _digest(folder)
    other = cfg.with_overrides({"mptnce": {"alpha": 0.5}})
    with pytest.raises(RunConflict, match="never overwritten"):
        train(other, tmp_path, progress=False)
    assert (
        main(
            [
                "train",
                "--experiment",
                "tracking",
                "--method",
                "mptnce",
                "--seed",
                "4",
                "--quick",
                "--set",
                "mptnce.alpha=0.5",
                "--results",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert _digest(folder) == before
    assert train(cfg, tmp_path, progress=False) == folder  # same config: skipped
    assert _digest(folder) == before


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--experiment", "chase", "--method", "maddpg"], "invalid choice: 'chase'"),
        (["train", "--experiment", "tracking", "--method", "ppo"], "invalid choice: 'ppo'"),
        (["all", "--methods", "maddpg,ppo"], "--methods must be a comma-separated subset"),
        (["all", "--seeds", "9-3"], "--seeds must look like"),
    ],
)
def test_cli_rejects_unknown_names(argv, message, capsys):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code != 0
    captured = capsys.readouterr()
    assert message in captured.err + captured.out + str(err.value.code)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"episode": 10}, "unknown field 'episode'"),
        ({"maddpg": {"lr": 0.1}}, "unknown field 'maddpg.lr'"),
        ({"mptnce": {"alpha": 1.5}},
         "mptnce.alpha: input should be less than or equal to 1, got 1.5"),
        ({"mptnce": {"target_form": "x"}},
         "mptnce.target_form: input should be 'discounted', 'literal' or 'joint_discounted'"),
        ({"env": {"arena": "torus"}}, "env.arena: input should be 'walls' or 'open', got 'torus'"),
        ({"episodes": 0}, "episodes: input should be greater than or equal to 1, got 0"),
        ({"episodes": 10, "n_worlds": 4}, "episodes (10) must be a multiple of n_worlds (4)"),
        ({"method": "ppo"}, "method: input should be 'maddpg' or 'mptnce', got 'ppo'"),
    ],
)  # fmt: skip
def test_malformed_config_is_rejected_before_training(overrides, message, tmp_path):
    with pytest.raises(ValueError) as err:
        resolve("prediction", "maddpg", 0, True, overrides)
    assert message in explain(err.value)
    assert not (tmp_path / "runs").exists()


def test_an_unknown_field_is_named_with_the_fields_allowed_beside_it():
    for data, allowed in [
        ({"episode": 10}, "'episodes'"),
        ({"maddpg": {"lr": 0.1}}, "'batch_size'"),
        ({"maddpg": {"optim": {"betas": [0.9, 0.99]}}}, "'adam_betas'"),
        ({"env": {"mutation": {"grow": 2}}, "experiment": "tracking"}, "'growth'"),
        ({"env": {"max_cycle": 25}}, "'max_cycles'"),
    ]:
        with pytest.raises(ValueError) as err:
            ExperimentConfig.from_dict(data)
        said = explain(err.value)
        assert "unknown field" in said and "allowed: [" in said and allowed in said, said


def test_malformed_set_reports_the_field(tmp_path, capsys):
    rc = main(["train", "--experiment", "prediction", "--method", "maddpg", "--quick",
               "--set", "maddpg.batch_size=-3", "--results", str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "maddpg.batch_size: input should be greater than or equal to 1" in err
    assert "\n" not in err.strip() and "got -3" in err


def test_corrupted_run_folder_gives_a_clear_message(tmp_path, capsys):
    cfg = _cfg(seed=5)
    folder = train(cfg, tmp_path, progress=False)
    (folder / "returns.npz").write_bytes(b"not a zip file")
    others = {k: v for k, v in _digest(folder).items() if k != "returns.npz"}
    assert main(["tables", "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "corrupted run file" in err and "returns.npz" in err
    assert {k: v for k, v in _digest(folder).items() if k != "returns.npz"} == others
    (folder / "config.json").write_text("{ broken")
    with pytest.raises(ValueError, match="corrupted run file .*config.json"):
        train(cfg, tmp_path, progress=False)


def test_demo_writes_frames_and_gifs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--seed", "3"]) == 0
    for scene in ("prediction", "tracking"):
        assert (tmp_path / scene / f"{scene}.gif").stat().st_size > 0
        assert len(list((tmp_path / scene).glob("*.png"))) == 26  # reset + 25 steps
    assert str(tmp_path) in capsys.readouterr().out


def test_several_worlds_keep_the_episode_count_and_learn_cadence(tmp_path):
    one = train(_cfg(seed=6), tmp_path / "one", progress=False)
    four = train(_cfg(seed=6, n_worlds=4), tmp_path / "four", progress=False)
    with np.load(one / "returns.npz") as a, np.load(four / "returns.npz") as b:
        assert a["returns"].shape == b["returns"].shape == (48, 7)
    rounds = [json.loads((f / "manifest.json").read_text())["learn_rounds"] for f in (one, four)]
    assert rounds[0] == rounds[1] > 0  # one round per learn_every transitions, over all worlds


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keep_heap_is_accepted_by_glibc():
    # each of the three mallopt calls must return 1 (accepted); run in a child process so
    # the test runner's own allocator is left as it is
    code = "from reproduce.run.memory import keep_heap; print(keep_heap())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_bench_runs_beside_the_reference(capsys):
    from tests.benchmarks.speed import run_bench

    run_bench(quick=True)
    out = capsys.readouterr().out
    assert out.count("per-agent reference (mpe2 + PARL)") == 2 and out.count("speed-up") == 2


def test_regenerated_mid_policy_is_the_half_way_one(tmp_path):
    from reproduce.run.mid_policy import regenerate

    cfg = _cfg(seed=4)
    folder = train(cfg, tmp_path / "a", progress=False)
    true_mid = (folder / "policy_mid.pt").read_bytes()
    # a run from before the fix: its mid file holds the final policy
    (folder / "policy_mid.pt").write_bytes((folder / "policy_final.pt").read_bytes())
    assert "returns equal for 24 episodes" in regenerate(folder)
    assert (folder / "policy_mid.pt").read_bytes() == true_mid
    with np.load(folder / "returns.npz") as z:
        returns = dict(z)
    returns["returns"][3, 0] += 1.0  # returns that this config does not produce
    np.savez_compressed(folder / "returns.npz", **returns)
    with pytest.raises(RuntimeError, match="differ from the committed returns"):
        regenerate(folder)


def test_readme_formats_the_figure_verdicts_the_tables_computed(quick_results):
    figs = pd.read_csv(quick_results / "tables" / "figure_verdicts.csv")
    bands = pd.read_csv(quick_results / "tables" / "curve_bands.csv")
    readme = (quick_results / "README.md").read_text()
    assert len(figs) == 4 and set(bands["experiment"]) == {"prediction", "tracking"}
    for r in figs.itertuples():
        assert f"| {r.stem} |" in readme and f"| **{r.verdict}** |" in readme
    assert (bands["lo"] <= bands["mean"] + 1e-9).all() and (
        bands["mean"] <= bands["hi"] + 1e-9
    ).all()
