"""``reproduce robustness train|status|report``."""

from __future__ import annotations

from ..trained import add_study, handle_study


def add_robustness(sub):
    return add_study(sub, "robustness", "MPT-NCE's readings D9-D11 and Table 3 on the "
                     "calibrated scenes (results/robustness/)", "readings")  # fmt: skip


def handle_robustness(args) -> int:
    from . import plan, table

    return handle_study(args, plan, table, plan.NAMES, "readings")
