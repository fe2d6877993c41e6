"""``reproduce parl-crosscheck train|status|report|control|control-status``."""

from __future__ import annotations

from pathlib import Path

from ... import cli_args


def add_parl_crosscheck(sub):
    p = sub.add_parser("parl-crosscheck", help="PARL 2.2.1's own MADDPG on our simple_tag, "
                       "run in .parl-venv (results/parl_crosscheck/)")  # fmt: skip
    p.add_argument("step", choices=("train", "status", "report", "control", "control-status"),
                   help="train (skips finished seeds), status, or report: the table, figure "
                        "and wall times against our MADDPG; control: our MADDPG in PARL's "
                        "update order (resumable), control-status")  # fmt: skip
    cli_args.results(p)
    cli_args.jobs(p)
    cli_args.seeds(p, "default 0-9")
    p.add_argument("--episodes", type=cli_args.positive, default=None, help="default 25,000")
    cli_args.sets(p, "override a driver setting, e.g. maddpg.learn_start=1000")
    p.add_argument("--venv", type=Path, default=None, help="the PARL venv (default .parl-venv)")
    return p


def handle_parl_crosscheck(args) -> int:
    from ...run.launch import check_results
    from . import launcher

    if args.step in ("train", "control"):
        check_results(args.results)
    return launcher.dispatch(args)
