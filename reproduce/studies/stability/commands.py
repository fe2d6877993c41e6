"""``reproduce stability report|table``: the fit of Table 5's stability rule, and Table 5
under any one reading of it."""

from __future__ import annotations

from ... import cli_args


def add_stability(sub):
    p = sub.add_parser("stability", help="Table 5's stability rule: readings D30-D32 fitted "
                       "on MADDPG (results/stability/)")  # fmt: skip
    p.add_argument("step", choices=("report", "table"),
                   help="report: the fit, selection, verdict grid and noise tables; table: "
                        "Table 5 under the rule given by --set, printed")  # fmt: skip
    cli_args.results(p)
    p.add_argument("--scene", choices=("default", "calibrated"), default="default",
                   help="table: whose runs (results/runs or results/calibrated/runs)")  # fmt: skip
    cli_args.sets(p, "table: a field of the rule, e.g. reference=range, entry=stays, "
                  "stay_windows=5, smoothing=3 (default: D22)")  # fmt: skip
    return p


def handle_stability(args) -> int:
    """``report``: results/stability/ (the fit and its verdicts); ``table``: Table 5 of one
    scene reading under the rule ``--set`` gives (D30-D32), printed as markdown."""
    fields = cli_args.parse_set(args.set)
    if args.step == "report":
        from . import report

        return cli_args.printed(report.write(args.results))
    from ...analysis.stability import StabilityRule
    from ...analysis.tables import compare_markdown, seed_metrics, table5
    from .fit import scene_runs

    rule = StabilityRule.from_dict(fields)
    runs = scene_runs(args.results)[args.scene]
    if not runs:
        raise ValueError(f"--scene {args.scene}: no finished runs under {args.results}")
    title = f"Table 5 under the stability rule `{rule.name}` ({args.scene} scene reading)"
    print(compare_markdown(table5(seed_metrics(runs, rule=rule)), title, 0), end="")
    return 0
