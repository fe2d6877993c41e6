"""Where a run's code and machine come from, for its manifest: the checkout's commit and
dirty flag, the CPU's model and vector instruction sets, and the settings that pick other
kernels. Torch-free, so that PARL's driver (``reproduce/parl_crosscheck/``, run in a venv
without torch) records them the same way as our trainer."""

from __future__ import annotations

import functools
import os
import platform
import subprocess
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[2]
"""The checkout this code was loaded from, the folder holding ``reproduce/`` (its git
commit is the runs' provenance; its whole tree but ``results/`` decides "dirty")."""


def _git(*args: str) -> str:
    try:
        out = subprocess.run(
            ["git", *args], capture_output=True, text=True, timeout=10, cwd=CHECKOUT
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


@functools.cache
def code_identity() -> tuple[str, bool | None]:
    """(commit, dirty) of the code this process runs, taken when its first run starts and
    kept for the process's life: a commit made later (e.g. of finished results while
    ``reproduce all`` runs) does not change the code a process has loaded. results/ is data
    the pipeline writes, not code: regenerated tables do not make it dirty. Where the
    checkout is not at hand, ``REPRODUCE_COMMIT`` / ``REPRODUCE_DIRTY`` say: the Docker
    image (the commit baked in at build) and Ray workers (the driver's,
    reproduce/run/launch_ray.py); dirty is None when the builder did not say."""
    if os.environ.get("REPRODUCE_COMMIT"):
        dirty = {"true": True, "false": False}.get(os.environ.get("REPRODUCE_DIRTY", ""))
        return os.environ["REPRODUCE_COMMIT"], dirty
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)results")
    return _git("rev-parse", "HEAD"), bool(status)


KERNEL_ENV = ("ATEN_CPU_CAPABILITY", "MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS",
              "NPY_DISABLE_CPU_FEATURES")  # fmt: skip
"""Settings that make torch, MKL or numpy pick other kernels (``tests/benchmarks/cpu_bits.py``)."""
ISA_FLAGS = ("avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16", "amx_tile")


def _cpuinfo(key: str) -> str:
    """The value of ``/proc/cpuinfo``'s first ``key`` line (Linux); "" where there is none."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(key):
                return line.split(":", 1)[1]
    except OSError:
        pass
    return ""


def cpu_isa() -> list[str]:
    """The vector instruction sets this CPU reports (Linux), of those MKL and torch pick
    kernels by."""
    flags = set(_cpuinfo("flags").split())
    return [f for f in ISA_FLAGS if f in flags]


def cpu_model() -> str:
    """The CPU's model name (Linux), where ``platform.processor()`` says nothing."""
    return _cpuinfo("model name").strip()


def processor() -> str:
    """The CPU as a run's manifest names it (``hardware.processor``): its model name, or
    where there is none what ``platform.processor()`` says (``uname -p`` on Linux says
    ``x86_64``, which names no model)."""
    return cpu_model() or platform.processor()
