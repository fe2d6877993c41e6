"""Faults a long protocol meets, injected (not by hand): SIGKILL in the middle of a
checkpoint write and of a run folder's final writes, a full disk (ENOSPC) inside the
atomic writer, a run folder deleted while its run trains, Ctrl-C or SIGTERM during a
parallel protocol (reaching the whole process group or the driver alone) or a single
``train``, and a driver killed under its workers. For each: what the user
sees, what survives (never a finished run, at most the unfinished part of one run since
its last checkpoint), and that running the command again ends byte-identical to a run
that met no fault."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import pytest

from reproduce.cli import main
from reproduce.run import checkpoint as run_checkpoint
from reproduce.run.check import check_folder
from reproduce.run.config import ExperimentConfig, quick
from reproduce.run.train import train
from reproduce.store import atomic
from reproduce.store.runfolder import run_folder

ROOT = Path(__file__).resolve().parents[1]
RESULT_FILES = ("returns.npz", "learn.npz", "eval.json", "policy_final.pt", "policy_mid.pt")
ARGS = ["train", "--experiment", "tracking", "--method", "maddpg", "--seed", "0", "--quick",
        "--no-tensorboard"]  # fmt: skip
"""A --quick run: 48 episodes, checkpoints after episodes 16 and 32."""

KILLER = textwrap.dedent("""
    import os, signal, sys
    target, nth = sys.argv[1], int(sys.argv[2])
    real, seen = os.replace, [0]
    def replace(src, dst, *a, **k):  # the atomic writer's last step: temp file -> name
        if os.path.basename(dst) == target:
            seen[0] += 1
            if seen[0] == nth:  # the temp file is written in full, the rename not done
                os.kill(os.getpid(), signal.SIGKILL)
        return real(src, dst, *a, **k)
    os.replace = replace
    from reproduce.cli import main
    sys.exit(main(sys.argv[3:]))
""")


def _cfg() -> ExperimentConfig:
    return quick(ExperimentConfig(experiment="tracking", method="maddpg", seed=0))


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    """The same run, with no fault."""
    return train(_cfg(), tmp_path_factory.mktemp("clean"), progress=False)


def _same(a: Path, b: Path) -> None:
    for name in RESULT_FILES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def _killed_at(results: Path, target: str, nth: int) -> Path:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-c", KILLER, target, str(nth), *ARGS,
                          "--results", str(results)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == -signal.SIGKILL, res.stdout + res.stderr
    return run_folder(results, _cfg())


@pytest.mark.parametrize(
    ("target", "nth", "left"),
    [
        ("resume.pt", 1, None),  # the first checkpoint: nothing to resume, starts again
        ("resume.pt", 2, 16),  # the second: resumes from the first, at episode 16
        ("returns.npz", 1, 32),  # the final writes: resumes from the last checkpoint
        ("manifest.json", 1, 32),  # the very last write: all but the manifest written
    ],
)
def test_sigkill_during_an_atomic_write_loses_only_the_unfinished_part(
    tmp_path, clean, target, nth, left
):
    folder = _killed_at(tmp_path, target, nth)
    assert not (folder / "manifest.json").exists()  # never a half-finished "finished" run
    stray = sorted(p.name for p in folder.glob(f".{target}.*.tmp"))
    assert len(stray) == 1  # the killed write's temp file; the file it would replace is intact
    if left is None:
        assert not (folder / "resume.pt").exists()
    else:
        assert run_checkpoint.load_checkpoint(folder / "resume.pt")["episode"] == left
    assert main([*ARGS, "--results", str(tmp_path)]) == 0  # the same command again
    _same(clean, folder)
    assert check_folder(folder) == []


def test_a_full_disk_inside_the_atomic_writer_keeps_the_old_file_and_leaves_no_temp(
    tmp_path, monkeypatch, clean, capsys
):
    target = tmp_path / "x.json"
    atomic.atomic_write_json(target, {"old": True})
    real_mkstemp, real_fsync, last = tempfile.mkstemp, os.fsync, {}

    def mkstemp(*a, **k):
        last["prefix"] = k.get("prefix", "")
        return real_mkstemp(*a, **k)

    def fsync(fd):
        if last.get("prefix", "").startswith((".x.json.", ".resume.pt.")):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_fsync(fd)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OSError, match="No space left on device"):
        atomic.atomic_write_json(target, {"new": True})
    assert atomic.read_json(target) == {"old": True}
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]
    # a run whose checkpoint meets the full disk: the CLI names it, the run can go on later
    assert main([*ARGS, "--results", str(tmp_path / "r")]) == 2
    assert "No space left on device" in capsys.readouterr().err
    folder = run_folder(tmp_path / "r", _cfg())
    assert not (folder / "resume.pt").exists() and not list(folder.glob(".*.tmp"))
    monkeypatch.undo()  # space freed
    assert main([*ARGS, "--results", str(tmp_path / "r")]) == 0
    _same(clean, folder)


def test_a_run_folder_deleted_while_its_run_trains_is_not_recreated_without_its_config(
    tmp_path, monkeypatch, clean, capsys
):
    import shutil

    real = run_checkpoint.RunState.checkpoint
    folder = run_folder(tmp_path, _cfg())

    def checkpoint(self, where, agent, env):
        if self.episode == 32:
            shutil.rmtree(where)  # someone removes the folder between two checkpoints
        return real(self, where, agent, env)

    monkeypatch.setattr(run_checkpoint.RunState, "checkpoint", checkpoint)
    assert main([*ARGS, "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "was deleted or moved while the run trained" in err and str(folder) in err
    assert not folder.exists()  # nothing written into a folder without its config
    monkeypatch.undo()
    assert main([*ARGS, "--results", str(tmp_path)]) == 0  # trains it again from episode 0
    _same(clean, folder)


@pytest.mark.parametrize("to", ["group", "driver"])
def test_ctrl_c_stops_a_parallel_protocol_and_starts_no_queued_run(tmp_path, to):
    """A terminal's Ctrl-C reaches every process of the foreground group (``group``);
    ``kill -INT`` or a container without a terminal reaches the driver alone (``driver``).
    The pool used to hand each worker's KeyboardInterrupt back as a result and give it the
    next queued run, so an interrupted protocol went on training its whole queue (and with
    the driver alone signalled it waited for the running runs); now the running runs stop
    at once (with a checkpoint where they were:
    ``test_a_stopped_parallel_protocol_checkpoints_each_running_run_where_it_was``), no
    queued run starts, and the command again finishes the protocol."""
    results = tmp_path / "r"
    cmd = [
        sys.executable,
        "-m",
        "reproduce",
        "all",
        "--quick",
        "--jobs",
        "2",
        "--results",
        str(results),
        "--no-tensorboard",
        "--set",
        "episodes=160",
        "--no-lockstep",
    ]  # fmt: skip  (one run a process: a queue of single runs)

    def start():
        os.setpgrp()  # a foreground job of its own
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # as a terminal starts it

    proc = subprocess.Popen(cmd, cwd=ROOT, preexec_fn=start, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.time() + 300
    while len(list(results.glob("runs/*/*/seed*/manifest.json"))) < 2:
        assert time.time() < deadline and proc.poll() is None, "no run finished"
        time.sleep(0.2)
    (os.killpg if to == "group" else os.kill)(proc.pid, signal.SIGINT)
    started_then = len(list(results.glob("runs/*/*/seed*/config.json")))
    t0 = time.time()
    _, err = proc.communicate(timeout=120)
    assert time.time() - t0 < 30  # not after the running runs finished
    assert proc.returncode == 130, err
    assert "interrupted. Finished runs are kept" in err
    started = len(list(results.glob("runs/*/*/seed*/config.json")))
    assert started <= started_then + 1 < 8  # the queue was not trained (one may have begun)
    rerun = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stdout[-2000:] + rerun.stderr[-2000:]
    assert len(list(results.glob("runs/*/*/seed*/manifest.json"))) == 8


STOP_CMD = [sys.executable, "-m", "reproduce", "all", "--quick", "--jobs", "2",
            "--experiments", "prediction", "--seeds", "0,1", "--no-tensorboard",
            "--set", "episodes=400", "--set", "checkpoint_every=400"]  # fmt: skip
"""Four runs, two processes at a time (one run each with ``--no-lockstep``, so two are
queued; else each method's two seeds in lockstep); no periodic checkpoint before the end
(every 400 of 400 episodes), so a run's ``resume.pt`` can only be the stop's, at the
episode it reached."""


class _Driver:
    """``STOP_CMD`` as a foreground job of its own (its own process group, SIGINT at its
    default, as a terminal starts it), its output read as it comes: each run's last
    progress line (``<run>: episode N/400``)."""

    def __init__(self, results: Path, lockstep: bool = False) -> None:
        import re
        import threading

        def start():
            os.setpgrp()
            signal.signal(signal.SIGINT, signal.SIG_DFL)

        cmd = [*STOP_CMD, "--results", str(results)] + ([] if lockstep else ["--no-lockstep"])
        self.cmd = cmd
        self.proc = subprocess.Popen(cmd, cwd=ROOT, preexec_fn=start, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)  # fmt: skip
        self.results, self.lines, self.reached = results, [], {}
        # one run's line (prediction/maddpg/seed0) or a lockstep batch's (.../seeds 0-1)
        line = re.compile(r"^(\w+/\w+)/(seed\d+|seeds (\d+)-(\d+)): episode ([\d,]+)/")

        def read():
            for text in self.proc.stdout:
                self.lines.append(text)
                if m := line.match(text):
                    lo, hi = m.group(3), m.group(4)
                    seeds = [m.group(2)] if lo is None else [
                        f"seed{k}" for k in range(int(lo), int(hi) + 1)]  # fmt: skip
                    for seed in seeds:
                        self.reached[f"{m.group(1)}/{seed}"] = int(m.group(5).replace(",", ""))

        self.reader = threading.Thread(target=read, daemon=True)
        self.reader.start()

    def wait_for_two_runs_under_way(self) -> None:
        deadline = time.time() + 300
        while len(self.reached) < 2:
            assert time.time() < deadline and self.proc.poll() is None, "".join(self.lines)
            time.sleep(0.05)

    def group_gone(self) -> bool:
        """No process of the job's group is left (its workers included), within a minute."""
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                os.killpg(self.proc.pid, 0)
            except ProcessLookupError:
                return True
            time.sleep(0.1)
        return False

    def stopped_runs(self) -> dict[str, int]:
        """Each started, unfinished run's checkpointed episode (None: no ``resume.pt``)."""
        out = {}
        for cfg_file in self.results.glob("runs/*/*/seed*/config.json"):
            folder = cfg_file.parent
            assert not (folder / "manifest.json").exists()
            ck = folder / "resume.pt"
            label = "/".join(folder.parts[-3:])
            out[label] = run_checkpoint.load_checkpoint(ck)["episode"] if ck.exists() else None
        return out


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """``STOP_CMD``'s runs, each trained in one sitting (on demand: run label -> folder)."""
    root, made = tmp_path_factory.mktemp("uninterrupted"), {}

    def get(label: str) -> Path:
        if label not in made:
            experiment, method, seed = label.split("/")
            cfg = quick(ExperimentConfig(experiment=experiment, method=method,
                                         seed=int(seed[4:]))).with_overrides(
                {"episodes": 400, "checkpoint_every": 400})  # fmt: skip
            made[label] = train(cfg, root, progress=False)
        return made[label]

    return get


@pytest.mark.parametrize(
    ("sig", "to", "lockstep"),
    [
        (signal.SIGTERM, "driver", False),  # kill PID: a scheduler, systemd
        (signal.SIGINT, "group", False),  # Ctrl-C in a terminal
        (signal.SIGTERM, "group", False),  # docker stop through tini -g
        (signal.SIGINT, "group", True),  # Ctrl-C of make run (seeds in lockstep)
    ],
    ids=["SIGTERM-driver", "SIGINT-group", "SIGTERM-group", "SIGINT-group-lockstep"],
)
def test_a_stopped_parallel_protocol_checkpoints_each_running_run_where_it_was(
    tmp_path, uninterrupted, sig, to, lockstep
):
    """SIGTERM or SIGINT, to the driver alone or to its process group: each running run
    writes ``resume.pt`` at the episode it reached (before, the workers ignored SIGINT
    and the driver terminated them, and SIGTERM killed the driver alone, leaving its
    workers training), no queued run starts, no worker is left, the exit code is the
    signal's (130 / 143), and the same command resumes both runs to the files of an
    uninterrupted run."""
    driver = _Driver(tmp_path, lockstep)
    driver.wait_for_two_runs_under_way()
    (os.killpg if to == "group" else os.kill)(driver.proc.pid, sig)
    assert driver.proc.wait(timeout=120) == 128 + sig, "".join(driver.lines)
    assert driver.group_gone(), "a worker outlived its driver"
    driver.reader.join(timeout=10)
    out = "".join(driver.lines)
    assert "interrupted. Finished runs are kept" in out and signal.Signals(sig).name in out
    stopped = driver.stopped_runs()
    if lockstep:  # no queue: every run started, some before their first progress line
        assert set(driver.reached) <= set(stopped) and len(stopped) == 4
    else:
        assert sorted(stopped) == sorted(driver.reached)  # the queued runs never started
    for label, episode in stopped.items():
        assert episode is not None, f"{label}: no resume.pt"
        assert driver.reached.get(label, 0) <= episode < 400, label  # where it was
    rerun = subprocess.run(driver.cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stdout[-2000:] + rerun.stderr[-2000:]
    assert len(list(tmp_path.glob("runs/*/*/seed*/manifest.json"))) == 4
    for label in stopped:
        _same(uninterrupted(label), tmp_path / "runs" / label)


def test_workers_whose_driver_is_killed_checkpoint_and_exit(tmp_path):
    """SIGKILL of the driver (no handler can run): each worker sees that its driver is
    gone, checkpoints its run at the episode it reached and exits, instead of training
    on, unwatched, into the results folder."""
    driver = _Driver(tmp_path)
    driver.wait_for_two_runs_under_way()
    os.kill(driver.proc.pid, signal.SIGKILL)
    assert driver.proc.wait(timeout=60) == -signal.SIGKILL
    assert driver.group_gone(), "a worker outlived its driver"
    stopped = driver.stopped_runs()
    assert sorted(stopped) == sorted(driver.reached)
    for label, episode in stopped.items():
        assert episode is not None, f"{label}: no resume.pt"
        assert driver.reached[label] <= episode < 400, label


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stopped_single_train_checkpoints_where_it_was_and_resumes(tmp_path, uninterrupted, sig):
    """``reproduce train`` (no pool): the signal ends the run with a checkpoint at the
    episode it reached (SIGTERM used to kill it with nothing written, SIGINT to raise
    mid-episode, losing everything since the last periodic checkpoint), exit 143 / 130;
    the same command resumes it to an uninterrupted run's files."""
    cmd = [sys.executable, "-m", "reproduce", "train", "--experiment", "prediction",
           "--method", "maddpg", "--seed", "0", "--quick", "--no-tensorboard",
           "--set", "episodes=400", "--set", "checkpoint_every=400",
           "--results", str(tmp_path)]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)  # fmt: skip
    reached, lines = 0, []
    for text in proc.stdout:  # the first progress line: the run is under way
        lines.append(text)
        if ": episode " in text:
            reached = int(text.split(": episode ")[1].split("/")[0].replace(",", ""))
            break
    assert reached, "".join(lines)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, "".join(lines) + out
    folder = tmp_path / "runs" / "prediction" / "maddpg" / "seed0"
    assert not (folder / "manifest.json").exists()
    assert reached <= run_checkpoint.load_checkpoint(folder / "resume.pt")["episode"] < 400
    rerun = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stdout[-2000:] + rerun.stderr[-2000:]
    _same(uninterrupted("prediction/maddpg/seed0"), folder)
