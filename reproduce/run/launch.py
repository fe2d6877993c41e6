"""Running a plan of runs: the local process pool, the progress line and a plan's status
(``launch_ray.py`` is the Ray launcher, ``worker.py`` what either's worker does)."""

from __future__ import annotations

import os
import signal
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import active_children, get_context
from pathlib import Path

from ..store.lock import RunBusy
from ..store.runfolder import folder_state, read_manifest, run_folder
from . import cost, sittings, stopping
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
    lockstep: bool | int = True,
) -> int:
    """Train every run of ``plan`` not yet finished: ``jobs`` local processes at a time, or
    one Ray task per process's work (``launcher="ray"``, ``reproduce/run/launch_ray.py``).
    With ``lockstep`` the seeds of one config train in one process (``lockstep_groups``;
    an integer: at most that many a process), else one process per run. A plan item is
    a config (trained under ``results``) or a ``(config, results_root)`` pair. A run that
    another driver is training (its folder's lock is held) is skipped, not failed."""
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
    most = MAX_LOCKSTEP if lockstep is True else max(1, int(lockstep))
    slots = jobs if launcher == "local" else len(todo)
    groups = lockstep_groups(todo, slots, lockstep is not False, most)
    in_lockstep = any(len(g) > 1 for g in groups)
    ordered = [c for g in groups for c, _ in g]
    # the cost line and the ETA before a run has finished: the twins' times (none under
    # Ray: the cluster's size and speed decide), a process taking its runs' times summed
    # (exact for shares measured in lockstep, an upper bound for one-a-process twins; a
    # plan mixing lockstep and single runs takes the lockstep shares for all)
    est = cost.estimate(ordered, lockstep=in_lockstep) if launcher == "local" else None
    if launcher == "local":
        line = cost.say(len(ordered), jobs, est, [len(g) for g in groups], in_lockstep)
        print(f"{label}: cost: {line}", flush=True)
    progress = Progress(label, groups, est, jobs)  # run_ray sets the cluster's slots
    # a driver that trains in-process stops its run at a checkpoint; one that waits for
    # workers or Ray tasks leaves the wait at once to pass the stop on (stopping.py)
    in_process = launcher == "local" and jobs == 1
    began, outcome = time.time(), "failed"
    try:
        with stopping.handled(raising=not in_process):
            if launcher == "ray":
                from .launch_ray import run_ray

                run_ray(groups, progress, address)
            elif in_process:
                for group in groups:
                    progress.start(1)
                    cfgs, root = [c for c, _ in group], group[0][1]
                    for cfg, error in zip(cfgs, call_group(cfgs, root, True), strict=True):
                        progress.finished(cfg, root, error, next_starts=False)
            else:
                _run_pool(groups, jobs, progress)
        outcome = "finished"
    except KeyboardInterrupt:  # stopping.Stopped too
        outcome = "stopped"
        progress.bar.close()
        raise
    finally:
        sittings.record(
            results, began, outcome, label=label, runs_to_train=len(todo),
            runs_finished=progress.done - progress.failures - progress.busy,
            processes=[len(g) for g in groups], jobs=jobs, launcher=launcher,
        )  # fmt: skip
    return progress.close()


MAX_LOCKSTEP = 10
"""Most seeds in one process: each holds its replay memory (about 250 MB at the paper's
1e5 transitions), and the protocol's 10 seeds of a config fit."""


def lockstep_groups(
    todo: list, slots: int, lockstep: bool = True, most: int = MAX_LOCKSTEP
) -> list[list]:
    """The ``(config, root)`` pairs of ``todo`` as the work of one process each: the seeds
    of one config (same root, configs equal but for the seed) together, at most ``most``
    a group; a group is halved while there are fewer groups than ``slots`` so that every
    process slot gets work. Groups come block by block: every config's first ``most``
    seeds, then every config's next ones, so that an unfinished plan covers its configs
    with the same seeds (as the protocol's seed-by-seed order does). ``lockstep=False``:
    one run a group, in plan order."""
    if not lockstep:
        return [[item] for item in todo]
    by_key: dict = {}
    for cfg, root in todo:
        # --env runs train one a process (train_group trains the paper scenes)
        paper = isinstance(cfg, ExperimentConfig)
        shared = cfg.with_overrides({"seed": 0}).hash() if paper else id(cfg)
        by_key.setdefault((str(root), shared), []).append((cfg, root))
    chunks = [[m[i : i + most] for i in range(0, len(m), most)] for m in by_key.values()]
    groups = [c[i] for i in range(max(map(len, chunks))) for c in chunks if i < len(c)]
    while len(groups) < slots and max(len(g) for g in groups) > 1:
        big = max(range(len(groups)), key=lambda i: len(groups[i]))
        g = groups.pop(big)
        groups[big:big] = [g[: len(g) // 2], g[len(g) // 2 :]]
    return groups


class Progress:
    """The protocol's progress: one line per finished run (runs done / total, running,
    queued, the protocol's ETA), or a bar with the same numbers where a terminal shows it
    (``tqdm``; plain lines in Docker logs, CI, ``make run > log``).

    ``groups``: the plan's processes in the order they start (each a list of ``(config,
    root)``: a lockstep batch, or one run), on ``slots`` processes at a time. The ETA is
    the makespan of what is left on those slots, a process taking the sum of its runs'
    costs: each run's cost the mean of the runs finished here (their manifests'
    ``wall_time_s``: a run's share of its process over all its sittings, so a resumed
    run counts whole), or, before one has, its twin's time (``cost.estimate``; none
    where no run has a twin). A group reported before it was thought started (Ray
    promises no order) starts then."""

    def __init__(
        self, label: str, groups: list[list], estimate: cost.Estimate | None = None,
        slots: int = 1,
    ) -> None:  # fmt: skip
        from tqdm import tqdm

        self.label, self.slots = label, max(1, slots)
        self.groups = [list(g) for g in groups]
        self.total = sum(len(g) for g in self.groups)
        self.estimate = estimate
        self.where = {run_folder(r, c): i for i, g in enumerate(self.groups) for c, r in g}
        self.waiting = list(range(len(self.groups)))  # groups not started, in order
        self.done = self.failures = self.busy = 0
        self.began: dict[int, float] = {}  # running group -> its start time
        self.left: dict[int, int] = {}  # running group -> its runs not finished
        self.costs: list[float] = []  # cost of each run finished here (s of a core)
        self.bar = tqdm(total=self.total, desc=label, unit="run", disable=None)

    @property
    def running(self) -> int:
        return sum(self.left.values())

    def start(self, n: int = 1, show: bool = True) -> None:
        """The next ``n`` groups of the plan start."""
        for i in self.waiting[:n]:
            self._begin(i)
        if show:
            self._show(None)

    def _begin(self, i: int) -> None:
        self.waiting.remove(i)
        self.began[i], self.left[i] = time.time(), len(self.groups[i])

    def finished(self, cfg, root, error: Exception | None, next_starts: bool = True) -> None:
        """A run ended; ``next_starts``: when its group is done, the next group takes its
        slot if one is free (the pool), not where the caller starts groups itself."""
        folder = run_folder(root, cfg)
        self.done += 1
        i = self.where.get(folder)
        if i is not None and i in self.waiting:
            self._begin(i)
        if i is not None and i in self.left:
            self.left[i] -= 1
            if error is None:
                self.costs.append(self._cost(folder, i))
            if self.left[i] == 0:
                del self.left[i], self.began[i]
                if next_starts and len(self.left) < self.slots:
                    self.start(1, show=False)
        self._report(folder, error)

    def _cost(self, folder: Path, i: int) -> float:
        """What the run cost a core: its manifest's ``wall_time_s``, else its share of the
        time its group has run."""
        try:
            wall = read_manifest(folder).get("wall_time_s")
        except (OSError, ValueError):
            wall = None
        return float(wall) if wall else (time.time() - self.began[i]) / len(self.groups[i])

    def _report(self, folder: Path, error: Exception | None) -> None:
        if isinstance(error, RunBusy):
            self.busy += 1
            print(f"run {folder} skipped: {error}", flush=True)
        elif error is not None:
            self.failures += 1
            print(f"run {folder} failed: {error}", flush=True)
        self.bar.update()
        self._show(folder)

    def queued(self) -> int:
        return sum(len(self.groups[i]) for i in self.waiting)

    def eta(self) -> tuple[float, str] | None:
        """Seconds left for the whole plan, and what the estimate rests on."""
        now = time.time()
        sizes = [len(g) for g in self.groups]
        if self.costs:
            mean = sum(self.costs) / len(self.costs)
            per_group = [mean * n for n in sizes]
            basis = f"from the {len(self.costs)} run(s) finished here"
        elif self.estimate:
            per_group = cost.grouped(self.estimate.times, sizes)
            basis = "from the times measured on this CPU" if self.estimate.measured else (
                "from the committed twins' times")  # fmt: skip
        else:
            return None
        # the running groups first (what they have left), then the queue, slot by slot
        rest = [max(0.0, per_group[i] - (now - t)) for i, t in sorted(self.began.items())]
        rest += [per_group[i] for i in self.waiting]
        return cost.makespan(rest, self.slots) if rest else 0.0, basis

    def line(self, folder: Path | None) -> str:
        eta = self.eta()
        when = "ETA unknown (no run finished yet, no committed twin)" if eta is None else (
            f"protocol ETA {_span(eta[0])} ({eta[1]})")  # fmt: skip
        done = f"{self.done}/{self.total} runs finished"
        tail = f" ({folder})" if folder is not None else ""
        return f"{self.label}: {done}, {self.running} running, {self.queued()} queued; {when}{tail}"

    def _show(self, folder: Path | None) -> None:
        if self.bar.disable:
            print(self.line(folder), flush=True)
        else:
            eta = self.eta()
            self.bar.set_postfix_str("" if eta is None else f"ETA {_span(eta[0])}")

    def close(self) -> int:
        """1 if a run failed; ``BUSY_EXIT`` if runs were left to another driver (so that
        ``reproduce-all`` does not go on to verdicts without them); else 0."""
        self.bar.close()
        if self.busy:
            print(f"{self.label}: {self.busy} run(s) were being trained by another driver; "
                  "run the command again once it is done")  # fmt: skip
        return 1 if self.failures else BUSY_EXIT if self.busy else 0


def _span(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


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


def _run_pool(groups: list, jobs: int, progress: Progress) -> None:
    """Each group (``lockstep_groups``) a task of the pool; each run reported as its
    group's task finishes."""
    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn"),
                             initializer=pool_worker_init) as pool:  # fmt: skip
        try:
            futures = {
                pool.submit(call_group, [c for c, _ in g], g[0][1], False): g for g in groups
            }
            progress.start(jobs)
            for fut in as_completed(futures):
                for (cfg, root), error in zip(futures[fut], fut.result(), strict=True):
                    progress.finished(cfg, root, error)
        except KeyboardInterrupt as err:  # stopping.Stopped, or Ctrl-C before its handler
            stop_pool(pool, getattr(err, "signum", signal.SIGINT))
            raise


STOP_WAIT_S = 60.0
"""How long a stopped driver waits for its workers' checkpoints (a --quick run's take
milliseconds, a full run's, with its replay memory, seconds)."""


def stop_pool(pool, sig: int = signal.SIGINT, wait_s: float = STOP_WAIT_S) -> None:
    """On SIGINT or SIGTERM to the driver: no queued run starts, and each running run
    checkpoints at the episode it reached and stops (``stopping.py``), whether the
    signal reached the whole process group (a terminal, ``docker stop`` through tini) or
    the driver alone (``kill PID``, ``kill -INT``): the driver passes it on to every
    worker (one that had it already ignores it), then waits up to ``wait_s`` for them
    to exit (further signals are absorbed: make and tini may each send one). A worker
    still alive then is terminated (it resumes from its last checkpoint; the atomic
    writer leaves at most a temp file, the run lock goes with the process). No worker
    outlives the driver."""
    workers = active_children()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in workers:
        try:
            os.kill(proc.pid, sig)
        except ProcessLookupError:  # exited already
            pass
    deadline = time.time() + wait_s
    for proc in workers:
        proc.join(max(0.0, deadline - time.time()))
    for proc in workers:
        if proc.is_alive():
            proc.terminate()
    for proc in workers:
        proc.join(timeout=30)
