"""``reproduce parl-crosscheck train|status|report|control|control-status``: the PARL
driver's runs from the main venv.

Each run is one subprocess of ``.parl-venv/bin/python -m reproduce.parl_crosscheck.driver``
with one thread (``OMP_NUM_THREADS=1`` and the like), at most ``jobs`` at a time, started
in seed order; finished seeds are skipped (the driver resumes an unfinished one).
``control`` trains the control in the main venv instead (``control.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from ... import cli_args, protocol
from ...parl_crosscheck import settings
from ...store.identity import CHECKOUT
from ...store.runfolder import read_manifest

VENV = CHECKOUT / ".parl-venv"
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "CPU_NUM": "1",  # Paddle's CPU place count
    "PARL_BACKEND": "paddle",
}


def python_of(venv: Path) -> Path:
    """The venv's interpreter; ``RuntimeError`` naming ``make parl-venv`` if it is missing."""
    py = Path(venv) / "bin" / "python"
    if not py.exists():
        raise RuntimeError(
            f"the PARL environment {venv} is missing ({py} not found): create it with "
            "`make parl-venv` (PaddlePaddle 2.6.2 + PARL 2.2.1, numpy<2, no torch)"
        )
    return py


def command(py: Path, seed: int, results: Path, sets: list[str]) -> list[str]:
    cmd = [str(py), "-m", "reproduce.parl_crosscheck.driver", "--seed", str(seed),
           "--results", str(results)]  # fmt: skip
    return cmd + [x for s in sets for x in ("--set", s)]


def train(results: Path, seeds, jobs: int, sets: list[str], venv: Path = VENV) -> int:
    """Run the unfinished seeds, ``jobs`` at a time; returns 0 if every run finished."""
    py = python_of(venv)
    results = Path(results).absolute()  # the driver runs from the checkout
    overrides = settings.parse_set(sets)
    todo = []
    for seed in seeds:
        cfg = settings.resolve(seed, overrides)  # refuses bad settings before any start
        folder = settings.run_folder(results, seed)
        if settings.read_state(folder, cfg) == "finished":
            print(f"seed {seed}: finished, skipped", flush=True)
        else:
            todo.append(seed)
    env = {**os.environ, **THREAD_ENV}
    running: dict[int, subprocess.Popen] = {}
    failed = []
    while todo or running:
        while todo and len(running) < jobs:
            seed = todo.pop(0)
            print(f"seed {seed}: started", flush=True)
            running[seed] = subprocess.Popen(
                command(py, seed, results, sets), cwd=CHECKOUT, env=env
            )
        for seed, proc in list(running.items()):
            if proc.poll() is not None:
                del running[seed]
                print(f"seed {seed}: exit {proc.returncode}", flush=True)
                if proc.returncode:
                    failed.append(seed)
        time.sleep(0.5)
    if failed:
        print(f"failed seeds: {failed}", file=sys.stderr)
        return 1
    return 0


def status(results: Path, seeds, sets: list[str]) -> int:
    overrides = settings.parse_set(sets)
    done = 0
    for seed in seeds:
        cfg = settings.resolve(seed, overrides)
        folder = settings.run_folder(results, seed)
        try:
            state = settings.read_state(folder, cfg)
        except ValueError:
            state = "another config"
        extra = ""
        if state == "finished":
            done += 1
            m = read_manifest(folder)
            extra = f" ({m['wall_time_s']} s, {m['learn_rounds']} learn rounds)"
        print(f"{settings.EXPERIMENT}/{settings.FOLDER_METHOD}/seed{seed}: {state}{extra}")
    print(f"{done}/{len(seeds)} finished under {settings.root(results)}")
    return 0


def dispatch(args) -> int:
    """``reproduce parl-crosscheck`` (``commands.handle_parl_crosscheck``): ``--episodes N`` is
    ``--set episodes=N``."""
    sets = list(args.set) + ([f"episodes={args.episodes}"] if args.episodes else [])
    seeds = protocol.SEEDS if args.seeds is None else args.seeds
    if args.step in ("control", "control-status"):
        return control(args, seeds, sets)
    if args.step == "status":
        return status(args.results, seeds, sets)
    if args.step == "report":  # main venv only: the analysis reads both sides' run folders
        from . import table as parl_crosscheck_table

        return cli_args.printed(parl_crosscheck_table.write(args.results))
    return train(args.results, seeds, args.jobs, sets, args.venv or VENV)


def control(args, seeds, sets: list[str]) -> int:
    """``control`` / ``control-status``: the control's torch runs (main venv only); they
    are the benchmark's config but for the update order, so nothing else may be set."""
    if sets or args.venv:
        raise ValueError(
            "parl-crosscheck control takes no --set, --episodes or --venv: its runs are the "
            "benchmark's MADDPG simple_tag config with maddpg.update_order=sequential"
        )
    from ...run import launch
    from . import control as crosscheck_control

    plan = crosscheck_control.plan(args.results, seeds)
    if args.step == "control-status":
        return launch.status(plan, args.results)
    return launch.run_all(plan, args.results, args.jobs, "parl-crosscheck control")
