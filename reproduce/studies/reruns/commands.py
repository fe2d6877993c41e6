"""``reproduce verify-run`` and ``compare-rerun``, and the rerun verdict that ends
``reproduce-all --against`` (``rerun_step``)."""

from __future__ import annotations

import json
from pathlib import Path

from ... import cli_args


def add_verify_run(sub):
    p = sub.add_parser("verify-run", help="retrain a committed run's first episodes here "
                       "and say whether they are byte-identical (exit 0) or differ "
                       "(exit 1)")  # fmt: skip
    p.add_argument("run", type=Path, help="a finished run folder, e.g. "
                   "results/runs/prediction/maddpg/seed0")  # fmt: skip
    p.add_argument("--episodes", type=cli_args.positive, default=None,
                   help="how many (default: past the first learn round)")  # fmt: skip
    p.add_argument("--scratch", type=Path, default=None,
                   help="keep the rerun here (default: a temporary folder)")  # fmt: skip
    p.add_argument("--against", type=Path, default=None, metavar="RERUN",
                   help="compare a finished rerun folder of the same config instead of "
                        "retraining")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    return p


def handle_verify_run(args) -> int:
    """Exit 0 if the retrained episodes (or those of ``--against``, an existing rerun
    folder) are byte-identical to the committed ones, else 1."""
    from . import verify_run as vr

    if args.against is not None:
        result = vr.against(args.run, args.against)
    else:
        result = vr.verify(args.run, args.episodes, args.scratch)
    print(json.dumps(result, indent=2) if args.json else vr.report(result))
    return vr.IDENTICAL if result["identical"] else vr.DIFFERS


def add_compare_rerun(sub):
    p = sub.add_parser("compare-rerun", help="a rerun results folder against the "
                       "committed runs of the same configs (markdown; exit 1 differs, "
                       "0 consistent or not testable with so few seeds)")  # fmt: skip
    p.add_argument("other", type=Path, help="the rerun's results folder")
    cli_args.results(p, "the committed results folder")
    p.add_argument("--out", type=Path, default=None, help="also write the markdown here")
    return p


def handle_compare_rerun(args) -> int:
    """Exit 1 if a row of the rerun differs from the committed runs, else 0 (consistent,
    or not testable with so few seeds)."""
    from ...store.atomic import atomic_write_bytes
    from . import compare as rc

    pairs, _ = rc.pair(args.other, args.results)
    df = rc.compare(args.other, args.results, pairs)
    text = rc.markdown(df, args.other, rc.machines(pairs))
    if args.out is not None:
        atomic_write_bytes(args.out, text.encode())
    print(text, end="")
    return 1 if rc.overall(df)[0] == "differs" else 0  # "not testable" is no failure


RERUN_FILE = "compare_rerun.md"
"""Where ``reproduce-all --against`` writes the rerun comparison, in the results folder."""


def rerun_step(results: Path, against: Path) -> str:
    """``compare-rerun`` of ``results`` against the committed ``against``, written to
    ``results/compare_rerun.md``; a screen saying why it was skipped where no finished run
    has a committed twin (a --quick run, another reading), never a failure."""
    from ...store.atomic import atomic_write_bytes
    from . import compare as rc

    out = Path(results) / RERUN_FILE
    if Path(results).resolve() == Path(against).resolve():
        return (f"rerun comparison skipped: --results {results} is the committed folder "
                "itself (nothing was retrained; `make run` retrains into out/run)\n")  # fmt: skip
    pairs, lonely = rc.pair(results, against, lenient=True)
    if not pairs:
        why = (f"none of its {len(lonely)} finished run(s) has a committed twin under "
               f"{against} (no committed run has their config: a --quick run or another "
               "reading)" if lonely else "it holds no finished run")  # fmt: skip
        if out.exists():
            out.unlink()  # a comparison of earlier runs no longer describes this folder
        return f"rerun comparison skipped: {why}.\n"
    df = rc.compare(results, against, pairs)
    if df.empty:
        return "rerun comparison skipped: the runs share no compared quantity.\n"
    text = rc.markdown(df, results, rc.machines(pairs))
    atomic_write_bytes(out, text.encode())
    verdict, n, p = rc.overall(df)
    named = rc.verdict_line(df).split("; ", 1)[1:]  # the untestable groups, where named
    lines = [f"Rerun against the committed runs ({against}): {verdict.upper()}"
             + "".join(f"; {x}" for x in named),
             f"{n} of {len(df)} rows differ (family-wise p = {p:.3f}), "
             f"{len(pairs)} run(s) compared" + (f", {len(lonely)} without a committed twin "
                                                "left out" if lonely else ""),
             rc.power_line(df), ""]  # fmt: skip
    shown = df[df["verdict"] == "differs"] if n else df
    for _, r in shown.iterrows():
        lines.append(f"  {r['verdict']:>10}  {r['group']}  {r['quantity']}: rerun "
                     f"{rc.fmt_value(r['rerun_mean'])} (seeds {r['rerun_seeds']}) vs committed "
                     f"{rc.fmt_value(r['committed_mean'])} ({r['committed_seeds']} seeds), "
                     f"p = {r['p_family']:.3f}")  # fmt: skip
    return "\n".join(lines) + f"\n\n(every row, the rules and the machines: {out})\n"
