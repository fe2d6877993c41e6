"""What each ``reproduce`` subcommand does (the CLI only parses arguments)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .run.config import ExperimentConfig, quick
from .run.launch import BUSY_EXIT, Progress, run_all, status
from .run.process import check_device
from .run.worker import train_one
from .store.runfolder import is_finished

__all__ = ["BUSY_EXIT", "Progress", "check_device", "run_all", "status", "train_one"]


def resolve(experiment: str, method: str, seed: int, is_quick: bool, overrides: dict):
    cfg = ExperimentConfig(experiment=experiment, method=method, seed=seed)
    if is_quick:
        cfg = quick(cfg)
    return cfg.with_overrides(overrides) if overrides else cfg


def protocol(experiments, methods, seeds, is_quick: bool, overrides: dict) -> list:
    """Every run of the protocol, seed by seed: each seed's MADDPG/MPT-NCE pair of every
    experiment finishes before the next seed starts, so an unfinished protocol still
    covers both experiments with the same seeds."""
    return [
        resolve(e, m, s, is_quick, overrides) for s in seeds for e in experiments for m in methods
    ]


def calibrate(
    step: str, results: Path, jobs: int, launcher: str = "local", address: str | None = None
) -> int:
    """``reproduce calibrate``: the pre-registered scene calibration
    (reproduce/run/calibration.py)."""
    from .run import calibration

    if jobs < 1:
        raise SystemExit(f"--jobs must be >= 1, got {jobs}")
    if step == "screen":
        for path in calibration.screen(results):
            print(path)
        return 0
    if step == "table":
        from .analysis.calibration_table import write_calibration

        for path in write_calibration(results):
            print(path)
        return 0
    if step == "report":
        from .analysis.report import make_all

        root = calibration.calibrated_root(results)
        note = ("**Calibrated reading**: the scene readings selected by the pre-registered "
                "calibration (../calibration/PREREGISTRATION.md, selection.json there); "
                "the default reading's results are in ../README.md.")  # fmt: skip
        out = make_all(root / "runs", root, note=note)
        print(f"{out['readme']} ({out['runs']} finished runs)")
        return 0
    if step.startswith("protocol"):
        plan = calibration.protocol_plan(results)
        if step == "protocol-status":
            return status(plan, results)
        return run_all(plan, results, jobs, "calibrated protocol", launcher, address)
    plan = calibration.training_plan(results)
    if step == "status":
        return status(plan, results)
    return run_all(plan, results, jobs, "calibration", launcher, address)


def study(
    name: str,
    step: str,
    results: Path,
    jobs: int,
    is_quick: bool = False,
    seeds=None,
    only=None,
    launcher: str = "local",
    address: str | None = None,
) -> int:
    """``reproduce benchmark|robustness train|status|report``: the two studies of whether
    MPT-NCE's advantage shows anywhere (``reproduce/run/{benchmark,robustness}.py`` plan
    them, ``reproduce/analysis/{benchmark,robustness}_table.py`` report them).
    ``only``: a subset of the study's scenes (benchmark) or readings (robustness)."""
    from .analysis import benchmark_table, robustness_table
    from .run import benchmark, robustness

    module = {"benchmark": benchmark, "robustness": robustness}[name]
    tables = {"benchmark": benchmark_table, "robustness": robustness_table}[name]
    kwargs: dict = {"is_quick": is_quick}
    if seeds is not None:
        kwargs["seeds"] = seeds
    if only is not None:
        kwargs["scenes" if name == "benchmark" else "readings"] = only
    if step == "report":
        for path in tables.write(results, **kwargs):
            print(path)
        return 0
    plan = module.plan(results, **kwargs)
    if step == "status":
        return status(plan, results)
    return run_all(plan, results, jobs, name, launcher, address)


def eval_runs(plan: list, results: Path, scenes: int) -> int:
    """Re-evaluate finished runs' final policies on ``scenes`` scenes; writes
    ``eval_scenes<N>.json`` beside (never over) the run's own ``eval.json``."""
    from paper_env import VectorEnv

    from .run.evaluate import evaluate
    from .run.train import load_policy
    from .store.atomic import atomic_write_json
    from .store.runfolder import run_folder

    skipped = 0
    for cfg in plan:
        folder = run_folder(results, cfg)
        if not is_finished(folder):
            continue
        policy = folder / "policy_final.pt"
        if not policy.exists():
            skipped += 1
            print(
                f"reproduce eval: skipped {folder}: {policy.name} is missing (actors of seeds "
                "other than 0 are not committed); train the run again to regenerate it: "
                f"reproduce train --experiment {cfg.experiment} --method {cfg.method} "
                f"--seed {cfg.seed}",
                file=sys.stderr,
            )
            continue
        env = VectorEnv(cfg.experiment, config=cfg.scene_config())
        agent = load_policy(cfg, env.obs_dims, policy, env.action_dims)
        out = evaluate(lambda o, a=agent: a.act(o, explore=False), cfg.scene_config(), scenes,
                       cfg.seed)  # fmt: skip
        atomic_write_json(folder / f"eval_scenes{scenes}.json", out)
        print(folder, out.get("prediction", out.get("tracking")))
    return 2 if skipped else 0


# ----- analysis: figures, tables, verdicts (reproduce/analysis/report.py) ---------------------
def figures(results: Path) -> int:
    from .analysis.report import make_figures

    for path in make_figures(Path(results) / "runs", Path(results)):
        print(path)
    return 0


def tables(results: Path) -> int:
    from .analysis.report import make_tables

    for path in make_tables(Path(results) / "runs", Path(results)):
        print(path)
    return 0


def compare(results: Path) -> int:
    from .analysis.report import make_readme

    print(make_readme(Path(results) / "runs", Path(results)))
    return 0


def stability(step: str, results: Path, scene: str, fields: dict) -> int:
    """``report``: results/stability/ (the fit and its verdicts); ``table``: Table 5 of one
    scene reading under the rule ``fields`` (D30-D32), printed as markdown."""
    from .analysis import stability_report

    if step == "report":
        for path in stability_report.write(results):
            print(path)
        return 0
    from .analysis.stability import StabilityRule
    from .analysis.stability_fit import scene_runs
    from .analysis.tables import compare_markdown, seed_metrics, table5

    rule = StabilityRule.from_dict(fields)
    runs = scene_runs(results)[scene]
    if not runs:
        raise ValueError(f"--scene {scene}: no finished runs under {results}")
    title = f"Table 5 under the stability rule `{rule.name}` ({scene} scene reading)"
    print(compare_markdown(table5(seed_metrics(runs, rule=rule)), title, 0), end="")
    return 0


def verify_run(
    run: Path, episodes: int | None, scratch: Path | None, as_json: bool, rerun: Path | None
) -> int:
    """Exit 0 if the retrained episodes (or those of ``rerun``, an existing rerun folder)
    are byte-identical to the committed ones, else 1."""
    from .run import verify_run as vr

    result = vr.against(run, rerun) if rerun is not None else vr.verify(run, episodes, scratch)
    print(json.dumps(result, indent=2) if as_json else vr.report(result))
    return vr.IDENTICAL if result["identical"] else vr.DIFFERS


def compare_rerun(other: Path, results: Path, out: Path | None) -> int:
    """Exit 0 if the rerun is consistent with the committed runs, else 1."""
    from .analysis import rerun_compare as rc
    from .store.atomic import atomic_write_bytes

    pairs = rc.pair(other, results)
    df = rc.compare(other, results, pairs)
    text = rc.markdown(df, other, rc.machines(pairs))
    if out is not None:
        atomic_write_bytes(out, text.encode())
    print(text, end="")
    return 0 if rc.overall(df)[0] == "consistent" else 1


def render(results: Path) -> int:
    from .analysis.render_figures import render_paper_scenes

    for path in render_paper_scenes(Path(results)):
        print(path)
    return 0


def demo(out: Path, seed: int) -> list[Path]:
    """One random-policy episode of each paper scene, saved as PNG frames and a GIF."""
    from paper_env import parallel_env
    from paper_env.render import save_episode

    written = []
    for scenario in ("prediction", "tracking"):
        env = parallel_env(scenario, render_mode="rgb_array")
        paths = save_episode(env, out / scenario, seed=seed, stem=scenario)
        written += [paths[0], paths[-2], paths[-1]]
    return written


# ----- the end of reproduce-all: the reviewer's last screen ----------------------------------
RERUN_FILE = "compare_rerun.md"
"""Where ``reproduce-all --against`` writes the rerun comparison, in the results folder."""


def summary_screen(results: Path) -> str:
    """The paper-claim summary of ``results/README.md`` (its "## Summary" section)."""
    readme = Path(results) / "README.md"
    text = readme.read_text() if readme.exists() else ""
    start = text.find("\n## Summary")
    if start < 0:
        return f"(no summary: {readme} has no '## Summary' section)\n"
    end = text.find("\n## ", start + 1)
    return text[start + 1 : end if end > 0 else None].rstrip() + f"\n\n(from {readme})\n"


def rerun_step(results: Path, against: Path) -> str:
    """``compare-rerun`` of ``results`` against the committed ``against``, written to
    ``results/compare_rerun.md``; a screen saying why it was skipped where no finished run
    has a committed twin (a --quick run, another reading), never a failure."""
    from .analysis import rerun_compare as rc
    from .store.atomic import atomic_write_bytes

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
    lines = [f"Rerun against the committed runs ({against}): {verdict.upper()}",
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
