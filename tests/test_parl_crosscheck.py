"""The PARL crosscheck driver (``reproduce/parl_crosscheck/``, issue 23): PARL 2.2.1's own
MADDPG on our ``simple_tag``, writing our run folder. The end-to-end test needs the PARL
environment (``make parl-venv``) and is skipped, with that reason, where it is absent."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reproduce.analysis.metrics import run_metrics
from reproduce.cli import main
from reproduce.parl_crosscheck import settings
from reproduce.store.runfolder import load_run
from reproduce.studies.parl_crosscheck import launcher

ROOT = Path(__file__).resolve().parents[1]
PARL_PY = ROOT / ".parl-venv" / "bin" / "python"
BENCHMARK_SEED0 = ROOT / "results/benchmark/runs/simple_tag/maddpg/seed0/config.json"

# a short run on which learn rounds happen: 100 episodes = 2,500 steps, warm after 500,
# rounds at steps 600, 700, ..., 2,500
EPISODES, WINDOW, LEARN_START, BATCH = 100, 10, 500, 256
ROUNDS = (EPISODES * 25 - (LEARN_START // 100 + 1) * 100) // 100 + 1
SETS = [
    f"episodes={EPISODES}",
    f"window={WINDOW}",
    f"maddpg.learn_start={LEARN_START}",
    f"maddpg.batch_size={BATCH}",
]


def test_defaults_are_parls_and_the_scene_is_our_benchmarks():
    cfg = settings.resolve(3)
    m = cfg["maddpg"]
    assert (cfg["method"], cfg["experiment"], cfg["seed"]) == ("parl_maddpg", "simple_tag", 3)
    assert (cfg["episodes"], cfg["window"]) == (25000, 1000)
    assert (m["gamma"], m["tau"], m["optim"]) == (0.95, 0.01, {"actor_lr": 0.01, "critic_lr": 0.01})
    assert (m["batch_size"], m["buffer_size"], m["learn_every"]) == (1024, 100000, 100)
    assert m["learn_start"] == 25 * m["batch_size"] and m["truncation_as_done"] is False
    ours = json.loads(BENCHMARK_SEED0.read_text())
    assert cfg["env"] == ours["env"]
    assert (cfg["episodes"] * 25 - m["learn_start"]) // m["learn_every"] == 5994
    manifest = json.loads(BENCHMARK_SEED0.with_name("manifest.json").read_text())
    assert manifest["learn_rounds"] == 5994


def test_the_driver_sees_the_scenes_our_trainer_sees():
    """``SceneParallelEnv.reset(seed=settings.env_seed(k))`` then unseeded resets give the
    episodes of our trainer's ``VectorEnv`` (``reproduce/run/train.py`` seeds its RNG so)."""
    from paper_env import SceneParallelEnv, VectorEnv

    cfg = settings.resolve(3)
    ours = VectorEnv("simple_tag", n_worlds=1, config=cfg["env"])
    ours.rng = np.random.default_rng(np.random.SeedSequence([3, 1]))
    parl = SceneParallelEnv("simple_tag", config=cfg["env"])
    act = np.full((1, 4, 5), 0.2, np.float32)
    for episode in range(3):
        a = ours.reset()
        b, _ = parl.reset(seed=settings.env_seed(3) if episode == 0 else None)
        for i, n in enumerate(parl.possible_agents):
            np.testing.assert_array_equal(a[i][0], b[n])
        for _ in range(25):
            ours.step(act)
            parl.step({n: act[0, i] for i, n in enumerate(parl.possible_agents)})


def test_settings_reject_unknown_fixed_and_mistyped_overrides():
    changed = settings.resolve(0, {"maddpg": {"learn_start": 7}})
    assert changed["config_hash"] != settings.resolve(0)["config_hash"]
    for bad, said in [
        ({"maddpg": {"lr": 0.1}}, "unknown setting 'maddpg.lr'"),
        ({"method": "maddpg"}, "fixed by the driver"),
        ({"maddpg": {"update_order": "simultaneous"}}, "fixed by the driver"),
        ({"maddpg": {"batch_size": "big"}}, "maddpg.batch_size must be int"),
        ({"episodes": 0}, "episodes must be a positive integer"),
    ]:
        with pytest.raises(ValueError, match=said):
            settings.resolve(0, bad)


def test_committed_parl_runs_resolve_to_their_config_and_hash():
    """The PARL side of ``test_committed_configs.py`` (whose ``ExperimentConfig`` cannot read
    a ``parl_maddpg`` config): every committed PARL run is the default driver's."""
    files = sorted((ROOT / "results/parl_crosscheck/runs").glob("*/*/seed*/config.json"))
    for path in files:
        stored = json.loads(path.read_text())
        assert settings.config_hash(stored) == stored["config_hash"], path
        assert settings.resolve(stored["seed"]) == stored, path


def test_checkpoint_every_enters_config_and_hash_only_off_its_default():
    """The runs started before ``checkpoint_every`` existed keep their config and hash."""
    pinned = {0: "90fa96e748db95de", 1: "86abca3313722ee4"}
    for seed, digest in pinned.items():
        cfg = settings.resolve(seed)
        assert cfg["config_hash"] == digest and "checkpoint_every" not in cfg
        assert settings.resolve(seed, {"checkpoint_every": 5000}) == cfg
        assert settings.checkpoint_every(cfg) == 5000
    other = settings.resolve(0, {"checkpoint_every": 50})
    assert other["checkpoint_every"] == settings.checkpoint_every(other) == 50
    assert other["config_hash"] != pinned[0]
    assert settings.config_hash({**settings.resolve(0), "checkpoint_every": 5000}) == pinned[0]
    for bad, said in [(0, "checkpoint_every must be a positive integer"), (2.5, "must be int")]:
        with pytest.raises(ValueError, match=said):
            settings.resolve(0, {"checkpoint_every": bad})


def test_another_configs_folder_is_refused(tmp_path):
    folder = settings.run_folder(tmp_path, 0)
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"config_hash": "0" * 16}))
    with pytest.raises(ValueError, match="holds a run with config"):
        settings.read_state(folder, settings.resolve(0))


def test_the_driver_side_imports_no_torch():
    code = (
        "import sys; import paper_env, reproduce.store.runfolder, "
        "reproduce.parl_crosscheck.settings, "
        "reproduce.parl_crosscheck.runfolder, reproduce.studies.parl_crosscheck.launcher; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('torch', 'agents')]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    for name in ("driver", "model", "agent", "checkpoint"):  # need paddle: read, not imported
        text = (ROOT / "reproduce/parl_crosscheck" / f"{name}.py").read_text()
        assert "import torch" not in text and "from agents" not in text
        assert "reproduce.run.train" not in text and "..run.train" not in text


def test_launcher_refuses_a_missing_venv_naming_make_parl_venv(tmp_path, capsys):
    missing = tmp_path / "no-venv"
    rc = main(["parl-crosscheck", "train", "--venv", str(missing), "--results", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and "make parl-venv" in err and str(missing) in err
    assert not (tmp_path / "parl_crosscheck").exists()


# ------------------------------------------------------------------ needs .parl-venv
def _need_parl() -> Path:
    if not PARL_PY.exists():
        pytest.skip(f"the PARL environment {PARL_PY.parent.parent} is absent: run `make parl-venv`")
    probe = "import importlib.util as u, sys; sys.exit(not all(u.find_spec(m) for m in " \
            "('paddle', 'parl', 'paper_env', 'reproduce.parl_crosscheck')))"  # fmt: skip
    if subprocess.run([str(PARL_PY), "-c", probe], cwd=ROOT).returncode:
        pytest.skip("paddle, parl or paper_env not importable in .parl-venv: run `make parl-venv`")
    return PARL_PY


def _driver(py: Path, results: Path) -> subprocess.Popen:
    cmd = launcher.command(py, 0, results, SETS)
    env = {**os.environ, **launcher.THREAD_ENV}
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)  # fmt: skip


def test_parl_driver_and_our_trainer_write_the_same_kind_of_run(tmp_path, capsys):
    py = _need_parl()
    a, b = tmp_path / "parl_a", tmp_path / "parl_b"
    procs = [_driver(py, a), _driver(py, b)]  # the same seed twice, side by side

    from reproduce.run.config import ExperimentConfig
    from reproduce.run.train import train
    from reproduce.studies.benchmark.plan import ENV

    ours_cfg = ExperimentConfig(experiment="simple_tag", method="maddpg", seed=0, env=dict(ENV))
    ours_cfg = ours_cfg.with_overrides({
        "episodes": EPISODES, "window": WINDOW, "final_scenes": 1, "eval_every": 10**6,
        "checkpoint_every": 10**6, "maddpg": {"learn_start": LEARN_START, "batch_size": BATCH},
    })  # fmt: skip
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as our runs (torch_threads 1), beside the two drivers
    try:
        ours = load_run(train(ours_cfg, tmp_path / "ours", progress=False))
    finally:
        torch.set_num_threads(threads)

    for p in procs:
        out, _ = p.communicate(timeout=300)
        assert p.returncode == 0, out
    runs = [load_run(settings.run_folder(r, 0)) for r in (a, b)]
    np.testing.assert_array_equal(runs[0].returns, runs[1].returns)  # deterministic
    parl = runs[0]
    assert parl.method == "parl_maddpg" and parl.experiment == "simple_tag"
    assert parl.agent_names == ours.agent_names and parl.teams == ours.teams
    assert parl.returns.shape == ours.returns.shape == (EPISODES, 4)
    assert parl.returns.dtype == np.float32
    manifests = [json.loads((r.folder / "manifest.json").read_text()) for r in (parl, ours)]
    assert manifests[0]["learn_rounds"] == manifests[1]["learn_rounds"] == ROUNDS
    assert manifests[0]["env_steps"] == manifests[1]["env_steps"] == EPISODES * 25
    m = manifests[0]
    assert m["status"] == "finished" and m["versions"]["paddle"] == "2.6.2"
    assert m["versions"]["parl"] == "2.2.1" and m["hardware"]["omp_threads"] == 1
    assert m["command"].startswith(".parl-venv/bin/python -m reproduce.parl_crosscheck.driver")
    for run in (parl, ours):
        metrics = run_metrics(run)
        assert set(metrics) == {"overall", "detection", "interference"}
        assert all(v["window"] == WINDOW and v["episodes"] == EPISODES for v in metrics.values())
    # a finished folder is skipped by the launcher, without starting the driver
    before = (a / "parl_crosscheck/runs/simple_tag/parl/seed0/manifest.json").read_bytes()
    assert launcher.train(a, [0], 1, SETS, venv=py.parent.parent) == 0
    assert (parl.folder / "manifest.json").read_bytes() == before
    assert "seed 0: finished, skipped" in capsys.readouterr().out


def test_an_interrupted_parl_run_resumes_bit_for_bit(tmp_path):
    """120 episodes straight through, and the same run crashed (``--stop-after``) after 60
    episodes, 10 past its checkpoint at 50, then resumed: the same returns, bit for bit.
    Learning starts at episode 21, so the checkpoint holds Adam's state and a replay."""
    py = _need_parl()
    sets = SETS[1:] + ["episodes=120", "checkpoint_every=50"]
    env = {**os.environ, **launcher.THREAD_ENV}

    def driver(results, *extra):
        cmd = launcher.command(py, 0, results, sets) + list(extra)
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stdout + out.stderr
        return out.stdout.splitlines()[-1].split()[0]  # PARL logs to stdout before it

    straight, crashed = tmp_path / "straight", tmp_path / "crashed"
    assert driver(straight) == "trained"  # one at a time: the two cores are busy
    assert driver(crashed, "--stop-after", "60") == "stopped"
    folder = settings.run_folder(crashed, 0)
    assert (folder / "resume.npz").exists() and not (folder / "manifest.json").exists()
    assert settings.read_state(folder, settings.resolve(0, settings.parse_set(sets))) == (
        "unfinished"
    )
    # an older driver's pickled resume.pkl is refused by name, never unpickled
    hostile = tmp_path / "hostile"
    shutil.copytree(crashed, hostile)
    marker = tmp_path / "code-ran"
    payload = b"cos\nsystem\n(S'touch " + str(marker).encode() + b"'\ntR."
    (settings.run_folder(hostile, 0) / "resume.pkl").write_bytes(payload)
    cmd = launcher.command(py, 0, hostile, sets)
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "resume.pkl: a pickled checkpoint" in out.stdout + out.stderr
    assert not marker.exists()
    assert driver(crashed) == "trained"
    runs = [load_run(settings.run_folder(r, 0)) for r in (straight, crashed)]
    np.testing.assert_array_equal(runs[0].returns, runs[1].returns)
    assert runs[0].returns.shape == (120, 4)
    m = [json.loads((r.folder / "manifest.json").read_text()) for r in runs]
    rounds = (120 * 25 - (LEARN_START // 100 + 1) * 100) // 100 + 1
    assert m[0]["learn_rounds"] == m[1]["learn_rounds"] == rounds
    assert m[0]["env_steps"] == m[1]["env_steps"] == 120 * 25
    assert (m[0]["resumes"], m[1]["resumes"]) == (0, 1)
    assert m[1]["wall_time_s"] > 0 and m[1]["config_hash"] == m[0]["config_hash"]
    assert not any((r.folder / "resume.npz").exists() for r in runs)


# ---------------------------------------------------------------- the report (no paddle)
def _side(results, where, method, seeds, shift=0.0, wall=100.0):
    from reproduce.store.atomic import atomic_write_json
    from reproduce.store.runfolder import save_returns

    names = ["adversary_0", "adversary_1", "adversary_2", "agent_0"]
    teams = ["detection"] * 3 + ["interference"]
    for seed in seeds:
        rng = np.random.default_rng(seed)
        t = np.arange(2000)[:, None]
        level = np.array([10.0, 10.0, 10.0, -10.0]) * (1 + 0.2 * rng.normal()) + shift
        ret = np.where(t < 300 + 50 * (seed % 3), 0.0, level) + rng.normal(0, 0.1, (2000, 4))
        folder = results / where / "runs" / "simple_tag" / method / f"seed{seed}"
        save_returns(folder, ret.astype(np.float32), names, teams)
        atomic_write_json(folder / "config.json", {"experiment": "simple_tag", "method": method,
                                                   "seed": seed, "window": 100})  # fmt: skip
        atomic_write_json(folder / "manifest.json", {"status": "finished", "wall_time_s": wall,
                                                     "episodes": 2000})  # fmt: skip


def test_report_calls_the_same_learner_equivalent_and_a_shifted_one_different(tmp_path):
    from reproduce.studies.parl_crosscheck import table as pct

    _side(tmp_path, "benchmark", "maddpg", range(10), wall=250.0)
    _side(tmp_path, "parl_crosscheck", "parl", range(10), wall=2000.0)
    df = pct.crosscheck_table(pct.side_runs(tmp_path))
    rewards = df[df["measure"] == "stable_reward"]
    assert (rewards["verdict"] == "equivalent").all() and (abs(rewards["diff"]) < 1e-9).all()
    _side(tmp_path, "parl_crosscheck", "parl", range(10), shift=30.0, wall=2000.0)
    df = pct.crosscheck_table(pct.side_runs(tmp_path))
    assert (df[df["measure"] == "stable_reward"]["verdict"] == "differs").all()
    paths = pct.write(tmp_path)
    text = (tmp_path / "parl_crosscheck" / "table.md").read_text()
    assert "PARL / ours = **8.00x**" in text
    unknown = "start or finish not recorded"
    assert (f"Verdict rule (committed in 9098fd5 at 2026-12-17 05:01 UTC, our side's 10 runs: "
            f"{unknown}, PARL's 10 runs: {unknown})") in text  # fmt: skip
    assert "**Verdict, PARL - ours** (10 and 10 seeds): " in text
    assert "They differ in stable reward (D23) for all agents" in text
    assert {p.name for p in paths} >= {"table.md", "table.csv", "wall_times.csv", "fig_curves.png"}
    # runs beside other work (load above two) are left out of the second, quiet ratio
    from reproduce.store.atomic import atomic_write_json

    for seed in range(10):
        m = tmp_path / "parl_crosscheck" / "runs" / "simple_tag" / "parl" / f"seed{seed}"
        quiet = seed < 5
        atomic_write_json(m / "manifest.json", {
            "status": "finished", "episodes": 2000, "wall_time_s": 1000.0 if quiet else 2000.0,
            "hardware": {"load_avg_1min": 2.05 if quiet else 3.4},
        })  # fmt: skip
    pct.write(tmp_path)
    text = (tmp_path / "parl_crosscheck" / "table.md").read_text()
    assert "PARL / ours = **6.00x**" in text
    assert "give or take): 5 runs, mean 1000 s, PARL / ours = **4.00x**" in text


def _times(results, where, method, starts, ends, processor="CPU X"):
    """Give the runs of ``_side`` start and finish times (minutes after 00:00) and a CPU."""
    from reproduce.store.atomic import atomic_write_json

    for seed, (start, end) in enumerate(zip(starts, ends, strict=True)):
        m = results / where / "runs" / "simple_tag" / method / f"seed{seed}" / "manifest.json"
        atomic_write_json(m, {**json.loads(m.read_text()),
                              "started_utc": f"2026-12-17T{start // 60:02d}:{start % 60:02d}:00Z",
                              "finished_utc": f"2026-12-17T{end // 60:02d}:{end % 60:02d}:00Z",
                              "hardware": {"processor": processor, "cpus": 4}})  # fmt: skip


def test_the_rule_line_says_when_the_rule_came_from_the_manifests(tmp_path):
    """Not a written-in "before the runs": which runs of each side had finished, were
    training or had not started when the rule's commit was made."""
    from reproduce.studies.parl_crosscheck import table as pct

    _side(tmp_path, "benchmark", "maddpg", range(4))
    _side(tmp_path, "parl_crosscheck", "parl", range(5))
    _times(tmp_path, "benchmark", "maddpg", [0, 10, 20, 30], [9, 19, 29, 39])
    _times(tmp_path, "parl_crosscheck", "parl", [0, 50, 50, 70, 80], [60, 100, 55, 90, 99])
    by_side = pct.side_runs(tmp_path)
    at_58 = pct.rule_timing(by_side, ("abc1234", "2026-12-17T00:58:00Z"))
    assert at_58 == ("committed in abc1234 at 2026-12-17 00:58 UTC, after our side's 4 runs had "
                     "finished, after PARL's seed 2 had finished, while PARL's seeds 0 and 1 "
                     "trained, before PARL's seeds 3 and 4 started")  # fmt: skip
    before = pct.rule_timing(by_side, ("abc1234", "2026-12-16T23:00:00Z"))
    assert before.endswith("before our side's 4 runs started, before PARL's 5 runs started")
    pct.write(tmp_path)
    text = (tmp_path / "parl_crosscheck" / "table.md").read_text()
    assert f"Verdict rule ({pct.rule_timing(by_side)})." in text
    assert "(ours on 'CPU X', 4 CPUs, started 2026-12-17; PARL on 'CPU X', 4 CPUs" in text


def test_the_spread_the_rule_quotes_is_computed_from_the_runs(tmp_path):
    """The rule's "that spread is a-b% of the mean" is each side's across-seed sd of the
    stable reward over its mean, per curve, as the runs give it, not a written-in range."""
    from reproduce.studies.parl_crosscheck import table as pct

    _side(tmp_path, "benchmark", "maddpg", range(10))
    _side(tmp_path, "parl_crosscheck", "parl", range(10), shift=30.0)
    _check_spread(tmp_path, pct.write(tmp_path)[2].read_text())


def test_the_committed_table_quotes_the_committed_runs_spread():
    _check_spread(ROOT / "results", (ROOT / "results/parl_crosscheck/table.md").read_text())


def _check_spread(results: Path, text: str) -> None:
    from reproduce.studies.parl_crosscheck import table as pct

    by_side = pct.side_runs(results)
    want = {}
    for side in ("ours", "parl"):
        vals = pct._values(by_side[side])
        for curve in pct.CURVES:
            x = vals[curve, "stable_reward"]
            want[side, curve] = round(100 * np.std(x, ddof=1) / abs(np.mean(x)), 1)
    m = re.search(r"that spread is ([\d.]+)-([\d.]+)% of the mean stable reward in these runs, "
                  r"ours ([\d.]+) / ([\d.]+) / ([\d.]+)%, PARL ([\d.]+) / ([\d.]+) / ([\d.]+)%",
                  text)  # fmt: skip
    assert m, "the rule's spread sentence changed: update this test with it"
    got = [float(g) for g in m.groups()]
    assert got[2:] == [want[s, c] for s in ("ours", "parl") for c in pct.CURVES]
    assert got[:2] == [min(want.values()), max(want.values())]
    n = len(by_side["ours"])
    half = 1.96 * math.sqrt(2 / n) if n == len(by_side["parl"]) else None
    if half is not None and half * min(want.values()) > 10:
        assert f"a fixed 10% margin could not be met with {n} seeds a side" in text


@pytest.mark.parametrize(
    ("lo", "hi", "margin", "n", "want"),
    [(-1, 1, 2, 10, "equivalent"), (0.5, 3, 2, 10, "differs"), (-3, 1, 2, 10, "inconclusive"),
     (-1, 1, 2, 2, "inconclusive"), (0.1, 0.5, 2, 10, "equivalent")],
)  # fmt: skip
def test_verdict_rule(lo, hi, margin, n, want):
    from reproduce.studies.parl_crosscheck.table import verdict

    assert verdict(lo, hi, margin, n) == want


def _rows(verdicts, diffs):
    from reproduce.studies.parl_crosscheck.table import CURVES, MEASURES

    keys = [(m, c) for m in MEASURES for c in CURVES][: len(verdicts)]
    return pd.DataFrame([
        {"measure": m, "curve": c, "parl_n": 10, "ours_n": 9, "diff": d, "diff_lo": d - 1,
         "diff_hi": d + 1, "std_diff": d / 4, "verdict": v}
        for (m, c), v, d in zip(keys, verdicts, diffs, strict=True)
    ])  # fmt: skip


def test_the_verdict_sentence_counts_the_rows_and_names_those_that_differ():
    from reproduce.studies.parl_crosscheck.table import verdict_sentence

    mixed = verdict_sentence(_rows(["differs", "inconclusive", "equivalent"], [3.0, 0.5, 0.1]))
    assert mixed.startswith("**Verdict, PARL - ours** (10 and 9 seeds): 1 of 3 rows equivalent, "
                            "1 differ, 1 inconclusive.")  # fmt: skip
    assert "They differ in stable reward (D23) for all agents, 3.00 [2.00, 4.00]." in mixed
    assert "adversaries" not in mixed
    none = verdict_sentence(_rows(["inconclusive", "equivalent"], [-2.0, 1.0]))
    assert "0 differ" in none and "none was found" in none
    assert "is shown for stable reward (D23) for adversaries only;" in none
    assert "run from -0.50 to 0.25 sd" in none
    assert "is shown for no row; the standardized differences run from 0.50 to 0.50 sd." in (
        verdict_sentence(_rows(["inconclusive"], [2.0]))
    )
    every = verdict_sentence(_rows(["equivalent"] * 2, [0.0, 0.1]))
    assert every.endswith("2 of 2 rows equivalent, 0 differ, 0 inconclusive. Every difference "
                          "lies within one pooled across-seed sd.")  # fmt: skip


# ------------------------------------------------------ the control: ours in PARL's order
def test_the_control_is_the_benchmarks_maddpg_but_for_the_update_order():
    from reproduce.studies.benchmark import plan as benchmark
    from reproduce.studies.parl_crosscheck import control as crosscheck_control

    ours = [
        c
        for c, _ in benchmark.plan(ROOT / "results", scenes=("simple_tag",))
        if c.method == "maddpg"
    ]
    ctrl = crosscheck_control.plan(ROOT / "results")
    assert [c.seed for c, _ in ctrl] == [c.seed for c in ours] == list(range(10))
    for (c, where), base in zip(ctrl, ours, strict=True):
        assert where == ROOT / "results" / "parl_crosscheck" / "control"
        a, b = c.to_dict(), base.to_dict()
        assert a["maddpg"].pop("update_order") == "sequential"
        assert b["maddpg"].pop("update_order") == "simultaneous"
        assert a == b and c.hash() != base.hash()
    # the base is the committed benchmark run's config, hash for hash
    assert ours[0].hash() == json.loads(BENCHMARK_SEED0.read_text())["config_hash"]


def test_the_control_takes_no_settings(tmp_path, capsys):
    for extra in (["--set", "maddpg.batch_size=64"], ["--episodes", "10"]):
        rc = main(["parl-crosscheck", "control", "--results", str(tmp_path), *extra])
        err = capsys.readouterr().err
        assert rc == 2 and "takes no --set, --episodes or --venv" in err
    assert not (tmp_path / "parl_crosscheck").exists()


def test_the_report_adds_the_controls_section_only_where_its_runs_exist(tmp_path):
    from reproduce.studies.parl_crosscheck import table as pct

    _side(tmp_path, "benchmark", "maddpg", range(10), wall=250.0)
    _side(tmp_path, "parl_crosscheck", "parl", range(10), shift=30.0, wall=2000.0)
    pct.write(tmp_path)
    before = {p: (tmp_path / "parl_crosscheck" / p).read_bytes()
              for p in ("table.md", "table.csv", "wall_times.csv")}  # fmt: skip
    assert "Control" not in before["table.md"].decode()
    assert not (tmp_path / "parl_crosscheck" / "table_control.csv").exists()
    # the control lands where PARL lands: the order explains the whole difference
    _side(tmp_path, "parl_crosscheck/control", "maddpg", range(10), shift=30.0, wall=400.0)
    pct.write(tmp_path)
    out = tmp_path / "parl_crosscheck"
    text = (out / "table.md").read_text()
    assert text.startswith(before["table.md"].decode().rstrip("\n"))  # the main part unchanged
    assert (out / "table.csv").read_bytes() == before["table.csv"]
    assert "### Control: our MADDPG in PARL's update order" in text
    assert "PARL - ours in PARL's order [95% CI]" in text
    assert "ours in PARL's order - ours [95% CI]" in text
    assert "ours in PARL's order (torch): 10 runs, mean 400 s" in text
    ctrl = pd.read_csv(out / "table_control.csv")
    rewards = ctrl[ctrl["measure"] == "stable_reward"]
    by = dict(tuple(rewards.groupby("comparison")))
    assert (by["parl - ours_sequential"]["verdict"] == "equivalent").all()
    assert (by["ours_sequential - ours"]["verdict"] == "differs").all()
    assert (by["ours_sequential - ours"]["diff"] > 0).all()
