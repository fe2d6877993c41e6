"""``reproduce``: train, run the whole protocol, evaluate, and regenerate every figure and table.

    reproduce train --experiment prediction --method mptnce --seed 0
    reproduce train --env mpe2.simple_spread_v3:parallel_env --method maddpg   # any ParallelEnv
    reproduce all --jobs 2                 # 2 experiments x 2 methods x 10 seeds, resumable
    reproduce figures | tables | compare   # from existing run data, no training
    reproduce render                       # Figures 4, 7, 8 from saved policies
    reproduce status | eval | demo
    reproduce check                        # every run folder read once, every problem listed
    reproduce calibrate screen|train|status|table|protocol|protocol-status|report
                                                    # the scene calibration
    reproduce benchmark train|status|report         # MPE's simple_tag, simple_world_comm
    reproduce robustness train|status|report        # MPT-NCE's readings (D9-D11, Table 3)
    reproduce stability report|table                # Table 5's stability rule (D30-D32)
    reproduce verify-run RUN [--episodes N]         # rerun a committed run's start here
    reproduce compare-rerun OTHER_RESULTS           # a rerun folder against results/
    reproduce parl-crosscheck train|status|report   # PARL 2.2.1's MADDPG on our simple_tag
    reproduce parl-crosscheck control               # ours in PARL's update order (the control)
    reproduce config --describe            # every config field, default and D-ID
    reproduce regenerate-mid               # seed 0's mid-training actors again (Fig. 4b)
    reproduce env-curves                   # the curves of the --env runs (env_runs/*/*.png)
    reproduce-all [--quick]                # all, then figures, tables, render and compare

``--quick`` shrinks episodes, seeds and scenes for a minutes-long check of the pipeline.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import overrides
from .protocol import BENCHMARKS, EXPERIMENTS, FINAL_SCENES, METHODS, SCENES, SEEDS

DEFAULT_SEEDS = f"{min(SEEDS)}-{max(SEEDS)}"


def parse_seeds(text: str) -> list[int]:
    """``0-9`` or ``0,3,5`` -> a sorted list of distinct non-negative seeds."""
    seeds: set[int] = set()
    try:
        for part in text.split(","):
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                seeds.update(range(lo, hi + 1))
            else:
                seeds.add(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--seeds must look like '0-9' or '0,3,5', got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"--seeds must be non-negative, got {text!r}")
    return sorted(seeds)


def parse_set(items: list[str]) -> dict:
    """``--set maddpg.batch_size=64 --set env.arena=open`` -> nested overrides (JSON values)."""
    try:
        return overrides.parse_set(items)
    except ValueError as err:
        raise SystemExit(str(err)) from None


def _choices(text: str, allowed: tuple[str, ...], flag: str) -> list[str]:
    values = [v for v in text.split(",") if v]
    bad = [v for v in values if v not in allowed]
    if bad or not values:
        raise SystemExit(f"{flag} must be a comma-separated subset of {allowed}, got {text!r}")
    return values


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def _non_negative(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def _launcher_args(p) -> None:
    p.add_argument(
        "--launcher",
        choices=("local", "ray"),
        default="local",
        help="local: a process pool of --jobs; ray: one Ray task per run",
    )
    p.add_argument("--address", default=None,
                   help="Ray cluster to join (auto or HOST:PORT); default: a new one")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reproduce", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p, runs=True):
        p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
        if runs:
            p.add_argument("--quick", action="store_true", help="minutes-long shrunken protocol")
            p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                           help="override a config field, e.g. mptnce.alpha=0.5")  # fmt: skip
            p.add_argument("--device", default=None, help="torch device: cpu or cuda")
            p.add_argument("--no-tensorboard", action="store_true",
                           help="write no TensorBoard event files (<results>/tb/)")  # fmt: skip

    p = sub.add_parser("train", help="train one run")
    p.add_argument(
        "--experiment",
        choices=SCENES,
        default=None,
        help="Section 4.2 prediction, Section 4.3 tracking, or a benchmark scene",
    )
    p.add_argument("--env", default=None, metavar="MODULE:FACTORY",
                   help="instead of --experiment: any PettingZoo ParallelEnv, e.g. "
                        "mpe2.simple_spread_v3:parallel_env; --set env.KEY=VALUE are its "
                        "keyword arguments (<results>/env_runs/)")  # fmt: skip
    p.add_argument("--method", choices=METHODS, required=True, help="maddpg or mptnce")
    p.add_argument("--seed", type=_non_negative, default=0, help="run seed (default 0)")
    common(p)
    for name in ("all", "status", "eval"):
        p = sub.add_parser(name, help={"all": "run the whole protocol (resumable)",
                                       "status": "what is done, what remains",
                                       "eval": "re-evaluate finished runs"}[name])  # fmt: skip
        p.add_argument(
            "--experiments",
            default=None,
            help="comma-separated subset of " + ",".join(EXPERIMENTS),
        )
        if name != "eval":
            p.add_argument("--env", default=None, metavar="MODULE:FACTORY",
                           help="instead of --experiments: the runs of train --env on this "
                                "PettingZoo ParallelEnv, --methods x --seeds "
                                "(<results>/env_runs/)")  # fmt: skip
        p.add_argument(
            "--methods",
            default=",".join(METHODS),
            help="comma-separated subset of " + ",".join(METHODS),
        )
        p.add_argument("--seeds", type=parse_seeds, default=None, help=f"default {DEFAULT_SEEDS}")
        common(p)
        if name == "all":
            p.add_argument("--jobs", type=_positive, default=1,
                           help="runs in parallel (processes; local launcher)")  # fmt: skip
            _launcher_args(p)
        if name == "eval":
            p.add_argument(
                "--scenes",
                type=_positive,
                default=FINAL_SCENES,
                help=f"evaluation scenes per run (default {FINAL_SCENES})",
            )
    regenerates = {
        "figures": "regenerate the figures (and tables) from existing run data",
        "tables": "regenerate the tables from existing run data",
        "compare": "write results/README.md, every claim beside our verdict, from existing "
        "run data",
        "render": "render Figures 4, 7 and 8 from the saved policies",
    }
    for name, what in regenerates.items():
        p = sub.add_parser(name, help=what)
        common(p, runs=False)
    p = sub.add_parser("calibrate", help="the scene calibration (results/calibration/)")
    p.add_argument("step", choices=("screen", "train", "status", "table", "protocol",
                                     "protocol-status", "report"),
                   help="screen: scripted envelopes; train: MADDPG on the survivors "
                        "(resumable); status; table: the calibration table, figure and "
                        "selection; protocol: 2 methods x 10 seeds on the selected readings "
                        "(resumable); report: its tables, figures and README")  # fmt: skip
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    p.add_argument("--jobs", type=_positive, default=1, help="runs in parallel (processes)")
    _launcher_args(p)
    for name, what, choices in (
        ("benchmark", "MADDPG vs MPT-NCE on MPE's simple_tag and simple_world_comm "
         "(results/benchmark/)", BENCHMARKS),
        ("robustness", "MPT-NCE's readings D9-D11 and Table 3 on the calibrated scenes "
         "(results/robustness/)", None),
    ):  # fmt: skip
        p = sub.add_parser(name, help=what)
        p.add_argument("step", choices=("train", "status", "report"),
                       help="train (resumable), status, or report: tables and figure")  # fmt: skip
        p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
        p.add_argument("--jobs", type=_positive, default=1, help="runs in parallel (processes)")
        p.add_argument("--seeds", type=parse_seeds, default=None, help="default: the study's")
        p.add_argument("--quick", action="store_true", help="minutes-long shrunken runs")
        p.add_argument("--only", default=None,
                       help="comma-separated subset of the "
                       + ("scenes: " + ",".join(choices) if choices else "readings"))  # fmt: skip
        _launcher_args(p)
    p = sub.add_parser("stability", help="Table 5's stability rule: readings D30-D32 fitted "
                       "on MADDPG (results/stability/)")  # fmt: skip
    p.add_argument("step", choices=("report", "table"),
                   help="report: the fit, selection, verdict grid and noise tables; table: "
                        "Table 5 under the rule given by --set, printed")  # fmt: skip
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    p.add_argument("--scene", choices=("default", "calibrated"), default="default",
                   help="table: whose runs (results/runs or results/calibrated/runs)")  # fmt: skip
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="table: a field of the rule, e.g. reference=range, entry=stays, "
                        "stay_windows=5, smoothing=3 (default: D22)")  # fmt: skip
    p = sub.add_parser("parl-crosscheck", help="PARL 2.2.1's own MADDPG on our simple_tag, "
                       "run in .parl-venv (results/parl_crosscheck/)")  # fmt: skip
    p.add_argument("step", choices=("train", "status", "report", "control", "control-status"),
                   help="train (skips finished seeds), status, or report: the table, figure "
                        "and wall times against our MADDPG; control: our MADDPG in PARL's "
                        "update order (resumable), control-status")  # fmt: skip
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    p.add_argument("--jobs", type=_positive, default=1, help="runs in parallel (processes)")
    p.add_argument("--seeds", type=parse_seeds, default=None, help="default 0-9")
    p.add_argument("--episodes", type=_positive, default=None, help="default 25,000")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a driver setting, e.g. maddpg.learn_start=1000")  # fmt: skip
    p.add_argument("--venv", type=Path, default=None, help="the PARL venv (default .parl-venv)")
    p = sub.add_parser("verify-run", help="retrain a committed run's first episodes here "
                       "and say whether they are byte-identical (exit 0) or differ "
                       "(exit 1)")  # fmt: skip
    p.add_argument("run", type=Path, help="a finished run folder, e.g. "
                   "results/runs/prediction/maddpg/seed0")  # fmt: skip
    p.add_argument("--episodes", type=_positive, default=None,
                   help="how many (default: past the first learn round)")  # fmt: skip
    p.add_argument("--scratch", type=Path, default=None,
                   help="keep the rerun here (default: a temporary folder)")  # fmt: skip
    p.add_argument("--against", type=Path, default=None, metavar="RERUN",
                   help="compare a finished rerun folder of the same config instead of "
                        "retraining")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p = sub.add_parser("compare-rerun", help="a rerun results folder against the "
                       "committed runs of the same configs (markdown; exit 0 consistent, "
                       "1 differs)")  # fmt: skip
    p.add_argument("other", type=Path, help="the rerun's results folder")
    p.add_argument("--results", type=Path, default=Path("results"),
                   help="the committed results folder")  # fmt: skip
    p.add_argument("--out", type=Path, default=None, help="also write the markdown here")
    p = sub.add_parser("check", help="read every run folder under --results once and list "
                       "every problem in one pass (exit 0 none, 1 problems)")  # fmt: skip
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    p = sub.add_parser("config", help="every config field, its default and its reading (D-ID)")
    p.add_argument("--describe", action="store_true", help="print the fields (the default)")
    p.add_argument("--experiment", choices=SCENES, default=None,
                   help="whose scene fields (default prediction)")  # fmt: skip
    p.add_argument("--env", default=None, metavar="MODULE:FACTORY",
                   help="instead of --experiment: the fields of a train --env run and the "
                        "factory's keyword arguments (env.*)")  # fmt: skip
    p = sub.add_parser("regenerate-mid", help="retrain seed 0's runs to half-way for "
                       "their mid-training policy (Fig. 4b), checking the returns")  # fmt: skip
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    p.add_argument("--seed", type=_non_negative, default=0, help="which seed's runs (default 0)")
    p.add_argument("--jobs", type=_positive, default=2, help="runs in parallel (processes)")
    p = sub.add_parser("env-curves", help="draw the curves of the --env runs "
                       "(<results>/env_runs/<env>/fig_curves.png)")  # fmt: skip
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    p = sub.add_parser("demo", help="render one random episode of each paper scene")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--seed", type=int, default=0, help="episode seed")
    return parser


FLAGGED = {"experiment": "--experiment", "method": "--method", "seed": "--seed",
           "quick": "--quick"}  # fmt: skip
"""Config fields with a flag of their own: ``--set`` may not override them."""


def _check_set(overrides: dict, command: str) -> None:
    taken = sorted(set(overrides) & set(FLAGGED))
    if taken:
        flags = ", ".join(FLAGGED[k] + ("s" if command != "train" and k != "quick" else "")
                          for k in taken)  # fmt: skip
        raise ValueError(f"--set may not override {taken}: use {flags} instead")


def main(argv: list[str] | None = None) -> int:
    from .run.tensorboard_log import setting

    args = build_parser().parse_args(argv)
    try:
        with setting(False if getattr(args, "no_tensorboard", False) else None):
            return _dispatch(args)
    except KeyboardInterrupt:
        print(
            f"reproduce {args.command}: interrupted. Finished runs are kept; run the same "
            "command again to resume each unfinished run from its last checkpoint.",
            file=sys.stderr,
        )
        return 130
    except (ValueError, RuntimeError, OSError) as err:
        from .run.config import explain

        print(f"reproduce {args.command}: error: {explain(err)}", file=sys.stderr)
        return 2


def _check_results(path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise ValueError(f"--results {path} is a file, not a folder")
    probe = path if path.exists() else next((p for p in path.parents if p.exists()), Path("."))
    if not os.access(probe, os.W_OK):
        raise ValueError(f"--results {path}: {probe} is not writable")


def _dispatch(args) -> int:
    from . import commands

    if args.command == "demo":
        for path in commands.demo(args.out, args.seed):
            print(path)
        return 0
    if args.command == "env-curves":
        from .analysis.env_curves import draw_all

        for path in draw_all(args.results):
            print(path)
        return 0
    if args.command == "check":
        from .run.check import check

        code, lines = check(args.results)
        print("\n".join(lines))
        return code
    if args.command == "config":
        from .run.describe import describe_env_run, describe_run

        if args.env is not None and args.experiment is not None:
            raise ValueError(f"config takes one of --experiment (one of {', '.join(SCENES)}) "
                             "or --env MODULE:FACTORY, not both")  # fmt: skip
        print(describe_run(args.experiment or "prediction") if args.env is None
              else describe_env_run(args.env))  # fmt: skip
        return 0
    if args.command == "regenerate-mid":
        from .run.mid_policy import regenerate_all

        folders = sorted(
            p.parent for p in args.results.glob(f"runs/*/*/seed{args.seed}/manifest.json")
        )
        if not folders:
            raise ValueError(f"no finished seed-{args.seed} runs under {args.results}/runs")
        return regenerate_all(folders, args.jobs)
    if args.command == "calibrate":
        return commands.calibrate(args.step, args.results, args.jobs, args.launcher,
                                  args.address)  # fmt: skip
    if args.command == "parl-crosscheck":
        from .parl_crosscheck import launcher

        if args.step in ("train", "control"):
            _check_results(args.results)
        return launcher.dispatch(args)
    if args.command in ("benchmark", "robustness"):
        from .run import robustness

        allowed = BENCHMARKS if args.command == "benchmark" else robustness.NAMES
        only = None if args.only is None else _choices(args.only, allowed, "--only")
        if args.step == "train":
            _check_results(args.results)
        return commands.study(args.command, args.step, args.results, args.jobs, args.quick,
                              args.seeds, only, args.launcher, args.address)  # fmt: skip
    if args.command == "verify-run":
        return commands.verify_run(args.run, args.episodes, args.scratch, args.json,
                                   args.against)  # fmt: skip
    if args.command == "compare-rerun":
        return commands.compare_rerun(args.other, args.results, args.out)
    if args.command == "stability":
        return commands.stability(args.step, args.results, args.scene, parse_set(args.set))
    if args.command in ("figures", "tables", "compare", "render"):
        return getattr(commands, args.command)(args.results)
    overrides = parse_set(args.set)
    _check_set(overrides, args.command)
    if args.command in ("train", "all"):
        _check_results(args.results)
    if args.device:
        overrides.setdefault("maddpg", {})["device"] = args.device
    if args.command == "train" and (args.env is None) == (args.experiment is None):
        raise ValueError("train needs one of --experiment SCENE or --env MODULE:FACTORY")
    if args.command == "train" and args.env:
        from .run import env_run

        cfg = env_run.resolve(args.env, args.method, args.seed, args.quick, overrides)
        print(env_run.train_one(cfg, args.results))
        return 0
    if args.command == "train":
        cfg = commands.resolve(args.experiment, args.method, args.seed, args.quick, overrides)
        print(commands.train_one(cfg, args.results))
        return 0
    env = getattr(args, "env", None)
    if env is not None and args.experiments is not None:
        raise ValueError(f"{args.command} takes one of --experiments (a comma-separated "
                         f"subset of {','.join(EXPERIMENTS)}) or --env MODULE:FACTORY, not "
                         "both")  # fmt: skip
    given = args.experiments
    experiments = _choices(",".join(EXPERIMENTS) if given is None else given, EXPERIMENTS,
                           "--experiments")  # fmt: skip
    methods = _choices(args.methods, METHODS, "--methods")
    seeds = args.seeds or (parse_seeds("0-1") if args.quick else parse_seeds(DEFAULT_SEEDS))
    if env is not None:
        from .run import env_run

        plan = env_run.plan(env, methods, seeds, args.quick, overrides, args.command == "all")
        if args.command == "status":
            print(f"env runs in {env_run.env_folder(args.results, plan[0])}/")
    else:
        plan = commands.protocol(experiments, methods, seeds, args.quick, overrides)
    if args.command == "all":
        if args.address and args.launcher != "ray":
            raise ValueError("--address needs --launcher ray")
        return commands.run_all(plan, args.results, args.jobs,
                                label="protocol" if env is None else "env runs",
                                launcher=args.launcher, address=args.address)  # fmt: skip
    if args.command == "status":
        return commands.status(plan, args.results)
    return commands.eval_runs(plan, args.results, args.scenes)


def main_all(argv: list[str] | None = None) -> int:
    """``reproduce-all``: the protocol, then figures, tables, render and compare."""
    parser = argparse.ArgumentParser(prog="reproduce-all", description=main_all.__doc__)
    parser.add_argument("--quick", action="store_true", help="minutes-long shrunken protocol")
    parser.add_argument("--jobs", type=_positive, default=1, help="runs in parallel (processes)")
    parser.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    parser.add_argument("--seeds", type=parse_seeds, default=None, help=f"default {DEFAULT_SEEDS}")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field of every run, e.g. env.arena=open",
    )
    parser.add_argument("--device", default=None, help="torch device: cpu or cuda")
    parser.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard event files")
    parser.add_argument("--against", type=Path, default=None, metavar="COMMITTED",
                        help="end with compare-rerun of --results against this committed "
                             "results folder (written to <results>/compare_rerun.md; "
                             "skipped, saying why, where no run has a committed twin)")  # fmt: skip
    _launcher_args(parser)
    args = parser.parse_args(argv)
    if args.against is not None and not args.against.is_dir():
        print(f"reproduce-all: error: --against {args.against} is not a folder (the committed "
              "results to compare the rerun with, e.g. results)", file=sys.stderr)  # fmt: skip
        return 2
    base = ["--results", str(args.results)] + (["--quick"] if args.quick else [])
    seeds = [] if args.seeds is None else ["--seeds", ",".join(map(str, args.seeds))]
    extra = [x for item in args.set for x in ("--set", item)]
    extra += ["--device", args.device] if args.device else []
    extra += ["--no-tensorboard"] if args.no_tensorboard else []
    extra += ["--launcher", args.launcher] + (["--address", args.address] if args.address else [])
    after = ("figures", "tables", "render", "compare")  # the README links what render drew
    commands = [["all", "--jobs", str(args.jobs), *base, *seeds, *extra]]
    commands += [[name, "--results", str(args.results)] for name in after]
    for cmd in commands:
        rc = main(cmd)
        if rc:
            return rc
    return _last_screen(args.results, args.against)


def _last_screen(results: Path, against: Path | None) -> int:
    """What a reviewer sees last: the paper-claim summary of their own runs, then the
    rerun's verdict against the committed runs (both also in files of ``results``). The
    verdict is a finding, not a failure: the exit code stays 0 either way."""
    from . import commands

    print("\n" + commands.summary_screen(results), end="")
    if against is None:
        return 0
    try:
        screen = commands.rerun_step(results, against)
    except (ValueError, OSError) as err:
        print(f"reproduce-all: error: the rerun comparison failed: {err}", file=sys.stderr)
        return 2
    print("\n" + screen, end="")
    return 0
