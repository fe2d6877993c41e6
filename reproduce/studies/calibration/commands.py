"""``reproduce calibrate``: the pre-registered scene calibration (``plan.py``) and the
calibrated protocol it selects."""

from __future__ import annotations

from ... import cli_args

STEPS = ("screen", "train", "status", "table", "protocol", "protocol-status", "report")
NOTE = ("**Calibrated reading**: the scene readings selected by the pre-registered "
        "calibration (../calibration/PREREGISTRATION.md, selection.json there); "
        "the default reading's results are in ../README.md.")  # fmt: skip
"""The line under the calibrated README's title."""


def add_calibrate(sub):
    p = sub.add_parser("calibrate", help="the scene calibration (results/calibration/)")
    p.add_argument("step", choices=STEPS,
                   help="screen: scripted envelopes; train: MADDPG on the survivors "
                        "(resumable); status; table: the calibration table, figure and "
                        "selection; protocol: 2 methods x 10 seeds on the selected readings "
                        "(resumable); report: its tables, figures and README")  # fmt: skip
    cli_args.results(p)
    cli_args.jobs(p)
    cli_args.launcher(p)
    return p


def handle_calibrate(args) -> int:
    from ...run.launch import run_all, status
    from . import plan as calibration

    step, results = args.step, args.results
    if step == "screen":
        return cli_args.printed(calibration.screen(results))
    if step == "table":
        from .table import write_calibration

        return cli_args.printed(write_calibration(results))
    if step == "report":
        from ...analysis.report import make_all

        root = calibration.calibrated_root(results)
        out = make_all(root / "runs", root, note=NOTE)
        print(f"{out['readme']} ({out['runs']} finished runs)")
        return 0
    if step.startswith("protocol"):
        plan = calibration.protocol_plan(results)
        if step == "protocol-status":
            return status(plan, results)
        return run_all(plan, results, args.jobs, "calibrated protocol", args.launcher,
                       args.address, cli_args.lockstep(args))  # fmt: skip
    plan = calibration.training_plan(results)
    if step == "status":
        return status(plan, results)
    return run_all(plan, results, args.jobs, "calibration", args.launcher, args.address,
                   cli_args.lockstep(args))  # fmt: skip
