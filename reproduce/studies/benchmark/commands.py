"""``reproduce benchmark train|status|report``."""

from __future__ import annotations

from ...protocol import BENCHMARKS
from ..trained import add_study, handle_study


def add_benchmark(sub):
    return add_study(sub, "benchmark", "MADDPG vs MPT-NCE on MPE's simple_tag and "
                     "simple_world_comm (results/benchmark/)",
                     "scenes: " + ",".join(BENCHMARKS))  # fmt: skip


def handle_benchmark(args) -> int:
    from . import plan, table

    return handle_study(args, plan, table, BENCHMARKS, "scenes")
