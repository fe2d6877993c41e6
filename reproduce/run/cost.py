"""What a plan will cost, printed before it trains: the runs, the CPUs, and the wall time
estimated from the committed runs of the same configs (their manifests' ``wall_time_s``,
matched by config hash). Where a committed rerun (``results/reruns/<name>/``) was trained
on this CPU model in the plan's mode (seeds in lockstep or one run a process, the same
kernels), its times are the estimate instead: they were measured here, in that mode.
Torch-free; reads only JSON."""

from __future__ import annotations

import heapq
import os
from pathlib import Path

from ..store.identity import CHECKOUT, processor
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


def measured_here(
    reference: Path, lockstep: bool, kernels: str, cpu: str | None = None
) -> tuple[dict[str, tuple[float, str]], str]:
    """Config hash -> (wall time in s, CPU model) of the committed reruns trained on ``cpu``
    (this machine's model) with ``kernels`` in every sitting and in lockstep in every
    sitting or in none, as ``lockstep`` says; and the rerun folders they come from. A
    lockstep run's ``wall_time_s`` is its share of its process, so a group of them takes
    their sum."""
    cpu = processor() if cpu is None else cpu
    reruns = Path(reference) / "reruns"
    out: dict[str, tuple[float, str]] = {}
    names: set[str] = set()
    if not reruns.is_dir() or not cpu:
        return out, ""
    every = [finished_by_hash(d).items() for d in sorted(reruns.iterdir()) if d.is_dir()]
    for h, folder in (pair for rerun in every for pair in rerun):
        m = read_manifest(folder)
        hw = m.get("hardware", {})
        sittings = m.get("kernels") or [hw.get("kernels", "exact")]
        shared = m.get("lockstep_seeds") or []
        if (hw.get("processor") != cpu or not m.get("wall_time_s")
                or any(k != kernels for k in sittings)
                or (all(n > 1 for n in shared) if shared else False) != lockstep):  # fmt: skip
            continue
        out[h] = (float(m["wall_time_s"]), cpu)
        names.add(folder.relative_to(reruns).parts[0])
    return out, ", ".join(f"results/reruns/{n}" for n in sorted(names))


def twins(
    reference: Path, lockstep: bool | None, kernels: str | None = None
) -> tuple[dict[str, tuple[float, str]], str]:
    """The times an estimate uses and what they are: the same-mode reruns measured on this
    CPU where there are any (``lockstep`` None: none sought), else the committed runs
    (one run a process)."""
    if not Path(reference).is_dir():
        return {}, ""
    if lockstep is not None:
        mode = kernels or os.environ.get("REPRODUCE_KERNELS", "exact")
        here, names = measured_here(reference, lockstep, mode)
        if here:
            how = "in lockstep" if lockstep else "one run a process"
            return here, f"measured on this CPU {how} with {mode} kernels ({names})"
    return committed_times(reference), "committed"


def makespan(times: list[float], jobs: int) -> float:
    """Wall time of ``times`` run in plan order on ``jobs`` slots, each run taking the
    first slot to come free (as the process pool does)."""
    slots = [0.0] * max(1, min(jobs, len(times)))
    for t in times:
        heapq.heapreplace(slots, slots[0] + t)
    return max(slots)


def line(
    configs: list,
    jobs: int,
    reference: Path = REFERENCE,
    groups: list[int] | None = None,
    lockstep: bool | None = None,
) -> str:
    """One line: runs to train, jobs, CPUs, and the estimate (or why there is none).
    ``groups``: the runs' process sizes in plan order (lockstep; default one run each),
    a group taking its runs' times summed; ``lockstep``: the mode whose same-CPU reruns
    to prefer (``twins``)."""
    n, free = len(configs), cpus()
    head = f"{n} run(s) to train, {jobs} at a time, {free} CPU(s) here (one torch thread each)"
    if jobs > free:
        head += "; more jobs than CPUs: runs share cores and each takes longer"
    known, source = twins(reference, lockstep)
    hashes = [c.hash() for c in configs]
    found = [known[h] for h in hashes if h in known]
    if not found:
        return f"{head}; no estimate: no committed run under {reference} has these configs"
    filled = run_times(configs, reference, known, scaled=source != "committed")
    wall = makespan(grouped(filled, groups), jobs)
    mean = sum(t for t, _ in found) / len(found)
    machines = ", ".join(sorted({cpu for _, cpu in found}))
    part = "" if len(found) == n else f" ({n - len(found)} without a twin taken at the mean)"
    if source != "committed" and len(found) < n:
        part = f" ({n - len(found)} without one: their committed twins' times scaled alike)"
    if source == "committed":
        basis = (f"from the {len(found)} committed twin(s)' times{part}, {mean / 60:.1f} min "
                 f"a run on {machines}, one run a process")  # fmt: skip
        if lockstep:
            basis += " (lockstep takes less)"
    else:
        basis = (f"from {len(found)} twin(s) {source}{part}, {mean / 60:.1f} min a run's "
                 f"share on {machines}")  # fmt: skip
    return (f"{head}; estimated wall time {wall / 3600:.1f} h {basis}; "
            "another or busier machine differs, and resumed runs take less")  # fmt: skip


def grouped(times: list[float], groups: list[int] | None) -> list[float]:
    """``times`` summed over consecutive ``groups`` (one process's runs each)."""
    if not groups:
        return times
    if sum(groups) != len(times):
        raise ValueError(f"groups cover {sum(groups)} runs, the plan has {len(times)}")
    out, i = [], 0
    for g in groups:
        out.append(sum(times[i : i + g]))
        i += g
    return out


def run_times(
    configs: list, reference: Path = REFERENCE, known: dict | None = None, scaled: bool = False
):
    """Each config's twin's wall time in s, or None where none has a twin: the protocol
    ETA before a run has finished. ``known``: the times to use (``twins``), by default the
    committed runs'. A config without one takes the twins' mean, or with ``scaled`` (times
    measured here, ``measured_here``) its committed twin's time times the ratio of the
    measured to the committed times where both exist."""
    committed = committed_times(reference) if Path(reference).is_dir() else {}
    if known is None:
        known = committed
    hashes = [c.hash() for c in configs]
    times = [known[h][0] for h in hashes if h in known]
    if not times:
        return None
    mean = sum(times) / len(times)
    both = [h for h in known if h in committed]
    ratio = None
    if scaled and both:
        ratio = sum(known[h][0] for h in both) / sum(committed[h][0] for h in both)

    def one(h: str) -> float:
        if h in known:
            return known[h][0]
        return committed[h][0] * ratio if ratio is not None and h in committed else mean

    return [one(h) for h in hashes]
