"""The Ray launcher on a real local Ray head with 2 CPUs: the same files as the local
launcher, a worker killed mid-run (SIGKILL) that Ray retries into the same result, and two
drivers on one results folder that never train the same run at once."""

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from reproduce.cli import main
from reproduce.run.config import ExperimentConfig, quick
from reproduce.run.train import train
from reproduce.store.lock import RunBusy, run_lock
from reproduce.store.runfolder import run_folder

ray = pytest.importorskip("ray")

RESULT_FILES = ("returns.npz", "eval.json", "policy_final.pt", "policy_mid.pt", "learn.npz")


def _digests(root: Path) -> dict:
    return {
        str(p.relative_to(root)): p.read_bytes()
        for name in RESULT_FILES
        for p in sorted(root.glob(f"runs/*/*/seed*/{name}"))
    }


@pytest.fixture(scope="module")
def head():
    """A real local Ray head with 2 CPUs, started by this process (``ray.init``) so that
    shutting it down stops only its own processes (``ray stop`` would stop every Ray
    instance here, such as another pytest worker's). Drivers in subprocesses join it by
    address, with its session folder (short: Ray's unix sockets live under it)."""
    tmp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    before = os.environ.get("RAY_TMPDIR")
    os.environ["RAY_TMPDIR"] = tmp  # subprocess drivers look for the session here
    ctx = ray.init(num_cpus=2, include_dashboard=False, _temp_dir=tmp, log_to_driver=False)
    yield ctx.address_info["gcs_address"]
    ray.shutdown()
    shutil.rmtree(tmp, ignore_errors=True)
    if before is None:
        os.environ.pop("RAY_TMPDIR", None)
    else:
        os.environ["RAY_TMPDIR"] = before


@pytest.fixture(scope="module")
def local_quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    assert main(["all", "--quick", "--jobs", "2", "--results", str(out)]) == 0
    return out


def test_ray_launcher_writes_the_same_files_as_the_local_one(head, local_quick, tmp_path):
    argv = ["all", "--quick", "--launcher", "ray", "--address", head, "--results", str(tmp_path)]
    assert main(argv) == 0
    ours, theirs = _digests(tmp_path), _digests(local_quick)
    assert len(ours) == 8 * len(RESULT_FILES) and ours == theirs


def _driver(results: Path, *extra: str) -> subprocess.Popen:
    argv = [sys.executable, "-m", "reproduce", "all", "--quick", "--results", str(results),
            *extra]  # fmt: skip
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_a_killed_ray_worker_is_retried_into_the_same_result(head, tmp_path):
    cfg = quick(ExperimentConfig(experiment="tracking", method="mptnce", seed=3))
    cfg = cfg.with_overrides({"episodes": 96})  # long enough to be caught mid-run
    reference = train(cfg, tmp_path / "ref", progress=False)
    folder = run_folder(tmp_path / "ray", cfg)
    proc = _driver(tmp_path / "ray", "--launcher", "ray", "--address", head,
                   "--experiments", "tracking", "--methods", "mptnce", "--seeds", "3",
                   "--set", "episodes=96")  # fmt: skip
    killed = None
    deadline = time.time() + 240
    while killed is None and time.time() < deadline and proc.poll() is None:
        if (folder / "resume.pt").exists() and (folder / ".lock").exists():
            pid = int((folder / ".lock").read_text().split()[-1])
            os.kill(pid, signal.SIGKILL)
            killed = pid
        time.sleep(0.02)
    out, _ = proc.communicate(timeout=300)
    assert killed is not None, f"the run was never caught mid-run:\n{out}"
    assert proc.returncode == 0, out
    for name in RESULT_FILES:
        assert (folder / name).read_bytes() == (reference / name).read_bytes(), name
    import json

    assert json.loads((folder / "manifest.json").read_text())["resumes"] >= 1


def test_two_drivers_on_one_results_folder(local_quick, tmp_path):
    drivers = [_driver(tmp_path, "--jobs", "1") for _ in range(2)]
    outs = [d.communicate(timeout=600)[0] for d in drivers]
    # 3: this driver left runs to the other one (and so stops before figures and verdicts)
    assert {d.returncode for d in drivers} <= {0, 3}, outs
    for rc, out in zip([d.returncode for d in drivers], outs, strict=True):
        assert (rc == 3) == ("being trained by another driver" in out), out
    assert _digests(tmp_path) == _digests(local_quick)  # every run, each exactly once
    import json

    for m in tmp_path.glob("runs/*/*/seed*/manifest.json"):
        assert json.loads(m.read_text())["resumes"] == 0  # never interrupted or shared


def test_a_held_run_lock_refuses_a_second_trainer(tmp_path):
    cfg = quick(ExperimentConfig(experiment="prediction", method="maddpg", seed=1))
    with run_lock(run_folder(tmp_path, cfg)):
        with pytest.raises(RunBusy, match=f"being trained by another process .*pid {os.getpid()}"):
            train(cfg, tmp_path, progress=False)
    assert train(cfg, tmp_path, progress=False).joinpath("manifest.json").exists()
