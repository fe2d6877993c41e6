"""What a plan will cost, printed before it trains: the runs, the CPUs, and the wall time
estimated from the committed runs of the same configs (their manifests' ``wall_time_s``,
matched by config hash). Torch-free; reads only JSON."""

from __future__ import annotations

import heapq
import os
from pathlib import Path

from ..store.identity import CHECKOUT
from ..store.runfolder import finished_by_hash, read_manifest

REFERENCE = CHECKOUT / "results"
"""The committed runs whose wall times the estimate uses (absent in an installed package:
then there is no estimate)."""


def cpus() -> int:
    """The CPUs this process may run on (its affinity, as ``nproc`` counts them)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def committed_times(reference: Path = REFERENCE) -> dict[str, tuple[float, str]]:
    """Config hash -> (wall time in s, CPU model) of every finished run under ``reference``,
    but for its ``reruns/`` (retrained under other kernels, some emulated, so slower)."""
    out: dict[str, tuple[float, str]] = {}
    for h, folder in finished_by_hash(reference, skip_reruns=True).items():
        m = read_manifest(folder)
        if m.get("wall_time_s"):
            cpu = str(m.get("hardware", {}).get("processor") or "an unrecorded CPU")
            out[h] = (float(m["wall_time_s"]), cpu)
    return out


def makespan(times: list[float], jobs: int) -> float:
    """Wall time of ``times`` run in plan order on ``jobs`` slots, each run taking the
    first slot to come free (as the process pool does)."""
    slots = [0.0] * max(1, min(jobs, len(times)))
    for t in times:
        heapq.heapreplace(slots, slots[0] + t)
    return max(slots)


def line(configs: list, jobs: int, reference: Path = REFERENCE) -> str:
    """One line: runs to train, jobs, CPUs, and the estimate (or why there is none)."""
    n, free = len(configs), cpus()
    head = f"{n} run(s) to train, {jobs} at a time, {free} CPU(s) here (one torch thread each)"
    if jobs > free:
        head += "; more jobs than CPUs: runs share cores and each takes longer"
    known = committed_times(reference) if Path(reference).is_dir() else {}
    hashes = [c.hash() for c in configs]
    twins = [known[h] for h in hashes if h in known]
    if not twins:
        return f"{head}; no estimate: no committed run under {reference} has these configs"
    filled = run_times(configs, reference, known)
    mean = sum(t for t, _ in twins) / len(twins)
    wall = makespan(filled, jobs)
    machines = ", ".join(sorted({cpu for _, cpu in twins}))
    part = "" if len(twins) == n else f" ({n - len(twins)} without a twin taken at the mean)"
    return (f"{head}; estimated wall time {wall / 3600:.1f} h from the {len(twins)} "
            f"committed twin(s)' times{part}, {mean / 60:.1f} min a run on {machines}; "
            "another or busier machine differs, and resumed runs take less")  # fmt: skip


def run_times(configs: list, reference: Path = REFERENCE, known: dict | None = None):
    """Each config's committed twin's wall time in s (the twins' mean for one without a
    twin), or None where none has a twin: the protocol ETA before a run has finished."""
    if known is None:
        known = committed_times(reference) if Path(reference).is_dir() else {}
    hashes = [c.hash() for c in configs]
    times = [known[h][0] for h in hashes if h in known]
    if not times:
        return None
    mean = sum(times) / len(times)
    return [known[h][0] if h in known else mean for h in hashes]
