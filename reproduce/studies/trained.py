"""The subcommand of a study that trains a plan of its own and reports it (``benchmark``,
``robustness``): ``train`` (resumable), ``status``, ``report``."""

from __future__ import annotations

from .. import cli_args


def add_study(sub, name: str, what: str, subset: str):
    """``subset``: what ``--only`` picks among, as its help says it."""
    p = sub.add_parser(name, help=what)
    p.add_argument("step", choices=("train", "status", "report"),
                   help="train (resumable), status, or report: tables and figure")  # fmt: skip
    cli_args.results(p)
    cli_args.jobs(p)
    cli_args.seeds(p, "default: the study's")
    p.add_argument("--quick", action="store_true", help="minutes-long shrunken runs")
    p.add_argument("--only", default=None, help="comma-separated subset of the " + subset)
    cli_args.launcher(p)
    return p


def handle_study(args, plan, table, allowed: tuple[str, ...], only_field: str) -> int:
    """``plan.plan(results, **kwargs)`` and ``table.write(results, **kwargs)``, where
    ``--only`` becomes the keyword ``only_field`` (a subset of ``allowed``)."""
    from ..run.launch import run_all, status

    kwargs: dict = {"is_quick": args.quick}
    if args.seeds is not None:
        kwargs["seeds"] = args.seeds
    if args.only is not None:
        kwargs[only_field] = cli_args.choices(args.only, allowed, "--only")
    if args.step == "report":
        return cli_args.printed(table.write(args.results, **kwargs))
    runs = plan.plan(args.results, **kwargs)
    if args.step == "status":
        return status(runs, args.results)
    return run_all(runs, args.results, args.jobs, args.command, args.launcher, args.address,
                   cli_args.lockstep(args))  # fmt: skip
