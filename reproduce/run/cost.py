"""What a plan will cost, printed before it trains: the runs, the CPUs, and the wall time
estimated from the committed runs of the same configs (their manifests' ``wall_time_s``,
matched by config hash). Where a committed rerun (``results/reruns/<name>/``) was trained
on this CPU model in the plan's mode (seeds in lockstep or one run a process, the same
kernels), its times are the estimate instead: they were measured here, in that mode.
Torch-free; reads only JSON."""

from __future__ import annotations

import heapq
import os
from dataclasses import dataclass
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


def _hardware(m: dict) -> dict:
    hw = m.get("hardware")
    return hw if isinstance(hw, dict) else {}


def committed_times(reference: Path = REFERENCE) -> dict[str, tuple[float, str]]:
    """Config hash -> (wall time in s, CPU model) of every finished run under ``reference``,
    but for its ``reruns/`` (retrained under other kernels, some emulated, so slower)."""
    out: dict[str, tuple[float, str]] = {}
    for h, folder in finished_by_hash(reference, skip_reruns=True).items():
        m = read_manifest(folder)
        if m.get("wall_time_s"):
            cpu = str(_hardware(m).get("processor") or "an unrecorded CPU")
            out[h] = (float(m["wall_time_s"]), cpu)
    return out


def in_lockstep(manifest: dict) -> bool | None:
    """True if a run trained in lockstep (more than one seed a process) in every sitting,
    False if in none (or before lockstep existed), None if in some."""
    shared = manifest.get("lockstep_seeds") or []
    if shared and all(n > 1 for n in shared):
        return True
    return False if all(n == 1 for n in shared) else None


def measured_here(
    reference: Path, lockstep: bool, kernels: str, cpu: str | None = None
) -> tuple[dict[str, tuple[float, str]], list[str]]:
    """Config hash -> (wall time in s, CPU model) of the committed reruns trained on ``cpu``
    (default: this machine's model) with ``kernels`` in every sitting and in lockstep in
    every sitting or in none, as ``lockstep`` says (the first in path order, as
    ``finished_by_hash``); and the rerun folders they come from. A lockstep run's
    ``wall_time_s`` is its share of its process, so a group of them takes their sum."""
    cpu = processor() if cpu is None else cpu
    reruns = Path(reference) / "reruns"
    out: dict[str, tuple[float, str]] = {}
    names: list[str] = []
    if not reruns.is_dir() or not cpu:
        return out, names
    for rerun in sorted(d for d in reruns.iterdir() if d.is_dir()):
        for h, folder in finished_by_hash(rerun).items():
            m = read_manifest(folder)
            hw = _hardware(m)
            sittings = m.get("kernels") or [hw.get("kernels", "exact")]
            same = hw.get("processor") == cpu and in_lockstep(m) == lockstep
            if h in out or not same or not m.get("wall_time_s") or set(sittings) != {kernels}:
                continue
            out[h] = (float(m["wall_time_s"]), cpu)
            if f"results/reruns/{rerun.name}" not in names:
                names.append(f"results/reruns/{rerun.name}")
    return out, names


@dataclass
class Estimate:
    """A plan's runs' times in s (plan order) and what they rest on."""

    times: list[float]
    basis: str  # for the cost line: where the times come from, how the rest were filled
    mean: float  # the mean time of the runs with a twin of their own
    machines: str
    measured: bool  # from reruns measured on this CPU in the plan's mode


def estimate(
    configs: list, reference: Path = REFERENCE, lockstep: bool | None = None,
    kernels: str | None = None,
) -> Estimate | None:  # fmt: skip
    """The plan's runs' times, or None where no run has a twin. With ``lockstep`` (True or
    False: the plan's mode), from the committed reruns measured on this CPU in that mode
    (``measured_here``) where they cover a config, a config they do not cover taking its
    committed twin's time times the measured / committed ratio of the configs with both;
    else (or with ``lockstep`` None) from the committed runs (one run a process). A config
    with neither takes the mean."""
    if not Path(reference).is_dir():
        return None
    committed = committed_times(reference)
    hashes = [c.hash() for c in configs]
    if lockstep is not None:
        mode = kernels or os.environ.get("REPRODUCE_KERNELS", "exact")
        here, names = measured_here(reference, lockstep, mode)
        both = [h for h in here if h in committed]
        ratio = sum(here[h][0] for h in both) / sum(committed[h][0] for h in both) if both else None
        scale = {h for h in hashes if h not in here and h in committed and ratio is not None}
        times = [here[h][0] if h in here else committed[h][0] * ratio if h in scale else None
                 for h in hashes]  # fmt: skip
        own = [here[h] for h in hashes if h in here]
        if own or scale:
            scaled = len(scale)
            how = "in lockstep" if lockstep else "one run a process"
            basis = (f"from {len(own)} twin(s) measured on this CPU {how} with {mode} kernels "
                     f"({', '.join(names)})")  # fmt: skip
            if scaled:
                basis += (f" and {scaled} committed twin(s)' times scaled by their measured "
                          f"ratio {ratio:.2f}")  # fmt: skip
            return _filled(times, basis, own or [here[h] for h in both], True)
    times = [committed[h][0] if h in committed else None for h in hashes]
    own = [committed[h] for h in hashes if h in committed]
    basis = f"from the {len(own)} committed twin(s)' times"
    return _filled(times, basis, own, False) if own else None


def _filled(times: list, basis: str, own: list, measured: bool) -> Estimate:
    known = [t for t in times if t is not None]
    fill = sum(known) / len(known)
    missing = sum(1 for t in times if t is None)
    if missing:
        basis += f" ({missing} without a twin taken at the mean)"
    mean = sum(t for t, _ in own) / len(own)
    machines = ", ".join(sorted({cpu for _, cpu in own}))
    return Estimate([fill if t is None else t for t in times], basis, mean, machines, measured)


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
    a group taking its runs' times summed; ``lockstep``: the plan's mode, whose reruns
    measured on this CPU to prefer (``estimate``)."""
    return say(len(configs), jobs, estimate(configs, reference, lockstep), groups, lockstep,
               reference)  # fmt: skip


def say(
    n: int, jobs: int, est: Estimate | None, groups: list[int] | None = None,
    lockstep: bool | None = None, reference: Path = REFERENCE,
) -> str:  # fmt: skip
    """``line`` for ``n`` runs whose ``estimate`` is ``est`` (computed once by a caller that
    needs it again for the ETA)."""
    free = cpus()
    head = f"{n} run(s) to train, {jobs} at a time, {free} CPU(s) here (one torch thread each)"
    if jobs > free:
        head += "; more jobs than CPUs: runs share cores and each takes longer"
    if est is None:
        return f"{head}; no estimate: no committed run under {reference} has these configs"
    wall = makespan(grouped(est.times, groups), jobs)
    share = "a run's share" if est.measured and lockstep else "a run"
    tail = f", {est.mean / 60:.1f} min {share} on {est.machines}"
    if not est.measured:
        tail += ", one run a process" + (" (lockstep takes less)" if lockstep else "")
    return (f"{head}; estimated wall time {wall / 3600:.1f} h {est.basis}{tail}; "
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
