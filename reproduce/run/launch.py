"""Running a plan of runs: the local process pool, the progress line and a plan's status
(``launch_ray.py`` is the Ray launcher, ``worker.py`` what either's worker does)."""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import active_children, get_context
from pathlib import Path

from ..store.lock import RunBusy
from ..store.runfolder import folder_state, read_manifest, run_folder
from . import cost
from .config import ExperimentConfig
from .process import check_device
from .worker import call_group, pool_worker_init


def check_results(path: Path) -> None:
    """Before training: ``--results`` is a folder (or can become one) this process may write."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"--results {path} is a file, not a folder")
    probe = path if path.exists() else next((p for p in path.parents if p.exists()), Path("."))
    if not os.access(probe, os.W_OK):
        raise ValueError(f"--results {path}: {probe} is not writable")


def run_all(
    plan: list,
    results: Path,
    jobs: int,
    label: str = "protocol",
    launcher: str = "local",
    address: str | None = None,
    lockstep: bool = True,
) -> int:
    """Train every run of ``plan`` not yet finished: ``jobs`` local processes at a time, or
    one Ray task per process's work (``launcher="ray"``, ``reproduce/run/launch_ray.py``).
    With ``lockstep`` the seeds of one config train in one process (``lockstep_groups``),
    else one process per run. A plan item is a config (trained under ``results``) or a
    ``(config, results_root)`` pair. A run that another driver is training (its folder's
    lock is held) is skipped, not failed."""
    from .train import prepare

    if address and launcher != "ray":
        raise ValueError("--address needs --launcher ray")
    check_results(Path(results))

    items = [p if isinstance(p, tuple) else (p, Path(results)) for p in plan]
    if launcher == "local":  # under Ray the workers check the GPU Ray gives them
        for cfg, _ in items[:1]:
            check_device(cfg)
    todo = []
    for cfg, root in items:
        # read-only check first: refuses conflicting configs before anything trains
        if prepare(run_folder(root, cfg), cfg, create=False) != "finished":
            todo.append((cfg, root))
    print(f"{label}: {len(plan)} runs, {len(plan) - len(todo)} finished, {len(todo)} to train")
    if not todo:
        return 0
    if launcher == "local":  # under Ray the cluster's size decides, not this machine's
        print(f"{label}: cost: {cost.line([c for c, _ in todo], jobs)}", flush=True)
    progress = Progress(label, len(todo))
    groups = lockstep_groups(todo, jobs if launcher == "local" else len(todo), lockstep)
    if launcher == "ray":
        from .launch_ray import run_ray

        run_ray(groups, progress, address)
    elif jobs == 1:
        for group in groups:
            progress.started(len(group))
            cfgs, root = [c for c, _ in group], group[0][1]
            for cfg, error in zip(cfgs, call_group(cfgs, root, True), strict=True):
                progress.finished(cfg, root, error)
    else:
        with ProcessPoolExecutor(jobs, mp_context=get_context("spawn"),
                                 initializer=pool_worker_init) as pool:  # fmt: skip
            futures = {
                pool.submit(call_group, [c for c, _ in g], g[0][1], False): g for g in groups
            }
            progress.started(sum(len(g) for g in groups[:jobs]))
            try:
                for fut in as_completed(futures):
                    for (cfg, root), error in zip(futures[fut], fut.result(), strict=True):
                        progress.finished(cfg, root, error)
            except KeyboardInterrupt:
                stop_pool(pool)
                progress.bar.close()
                raise
    return progress.close()


MAX_LOCKSTEP = 10
"""Most seeds in one process: each holds its replay memory (about 250 MB at the paper's
1e5 transitions), and the protocol's 10 seeds of a config fit."""


def lockstep_groups(todo: list, slots: int, lockstep: bool = True) -> list[list]:
    """The ``(config, root)`` pairs of ``todo`` as the work of one process each: the seeds
    of one config (same root, configs equal but for the seed) together, in plan order, at
    most ``MAX_LOCKSTEP`` a group; a group is halved while there are fewer groups than
    ``slots`` so that every process slot gets work. ``lockstep=False``: one run a group."""
    if not lockstep:
        return [[item] for item in todo]
    by_key: dict = {}
    for cfg, root in todo:
        # --env runs train one a process (train_group trains the paper scenes)
        paper = isinstance(cfg, ExperimentConfig)
        shared = cfg.with_overrides({"seed": 0}).hash() if paper else id(cfg)
        by_key.setdefault((str(root), shared), []).append((cfg, root))
    groups = []
    for members in by_key.values():
        groups += [members[i : i + MAX_LOCKSTEP] for i in range(0, len(members), MAX_LOCKSTEP)]
    while len(groups) < slots and max(len(g) for g in groups) > 1:
        big = max(range(len(groups)), key=lambda i: len(groups[i]))
        g = groups.pop(big)
        groups[big:big] = [g[: len(g) // 2], g[len(g) // 2 :]]
    return groups


class Progress:
    """The protocol's progress (runs finished, running, queued; ETA): a bar in a terminal,
    plain lines otherwise (Docker logs, ``make run > log``)."""

    def __init__(self, label: str, total: int) -> None:
        from tqdm import tqdm

        self.label, self.total = label, total
        self.done = self.running = self.failures = self.busy = 0
        self.t0 = time.time()
        self.bar = tqdm(total=total, desc=label, unit="run", disable=None)

    def started(self, n: int = 1) -> None:
        self.running += n

    def finished(self, cfg, root, error: Exception | None) -> None:
        folder = run_folder(root, cfg)
        self.done += 1
        self.running = max(0, self.running - 1)
        if isinstance(error, RunBusy):
            self.busy += 1
            print(f"run {folder} skipped: {error}", flush=True)
        elif error is not None:
            self.failures += 1
            print(f"run {folder} failed: {error}", flush=True)
        queued = self.total - self.done - self.running
        if queued > 0:
            self.running += 1  # the next queued run takes the freed slot
            queued -= 1
        self.bar.update()
        if self.bar.disable:
            eta = (time.time() - self.t0) / self.done * (self.total - self.done)
            print(f"{self.label}: {self.done}/{self.total} finished, {self.running} running, "
                  f"{queued} queued; ETA {eta / 60:.0f} min ({folder})", flush=True)  # fmt: skip

    def close(self) -> int:
        """1 if a run failed; ``BUSY_EXIT`` if runs were left to another driver (so that
        ``reproduce-all`` does not go on to verdicts without them); else 0."""
        self.bar.close()
        if self.busy:
            print(f"{self.label}: {self.busy} run(s) were being trained by another driver; "
                  "run the command again once it is done")  # fmt: skip
        return 1 if self.failures else BUSY_EXIT if self.busy else 0


BUSY_EXIT = 3


def status(plan: list, results: Path) -> int:
    done, partial, missing, walls, conflicts = [], [], [], [], []
    for item in plan:
        cfg, root = item if isinstance(item, tuple) else (item, Path(results))
        folder = run_folder(root, cfg)
        label = "/".join(folder.parts[-3:])  # <experiment or env folder>/<method>/seed<k>
        state = folder_state(folder, cfg.hash())
        if state == "other":
            conflicts.append(label)
        elif state == "finished":
            done.append(label)
            walls.append(read_manifest(folder).get("wall_time_s", 0.0))
        elif state == "resume":
            partial.append(label)
        else:
            missing.append(label)
    print(f"finished {len(done)}, partial {len(partial)}, not started {len(missing)}"
          + (f", other config {len(conflicts)}" if conflicts else ""))  # fmt: skip
    for label in conflicts:
        print(f"  other config (not this plan's run; e.g. --quick differs): {label}")
    for label in partial:
        print(f"  partial: {label}")
    if walls and (partial or missing):
        mean = sum(walls) / len(walls)
        eta = mean * (len(partial) + len(missing))
        print(f"mean wall time per run {mean / 60:.1f} min; remaining about {eta / 3600:.2f} h "
              "on one process (divide by --jobs)")  # fmt: skip
    return 0


def stop_pool(pool) -> None:
    """On Ctrl-C in the driver: no queued run starts, and the running ones stop now (each
    resumes from its last checkpoint; the atomic writer leaves at most a temp file, the
    run lock goes with the process), whether the signal reached the whole process group
    (a terminal) or the driver alone (``kill -INT``, a container without a terminal)."""
    workers = active_children()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in workers:
        proc.terminate()
    for proc in workers:
        proc.join(timeout=30)
