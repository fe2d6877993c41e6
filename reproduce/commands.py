"""What each ``reproduce`` subcommand does (the CLI only parses arguments)."""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from .config import ExperimentConfig, quick
from .runlog import is_finished, read_json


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


def _init_worker() -> None:
    import torch

    from .memory import keep_heap

    torch.set_num_threads(1)  # one intra-op thread per process (docs/performance.md, item 6)
    keep_heap()  # no page faults re-taken every learn round (reproduce/memory.py)


def check_device(cfg: ExperimentConfig) -> None:
    """Before anything is written: a run asked for on a missing GPU fails here, not after
    its folder holds a config that a retry on the CPU would conflict with."""
    dev = cfg.maddpg.device
    if dev.startswith("cuda"):
        import torch

        index = int(dev.split(":")[1]) if ":" in dev else 0
        if not torch.cuda.is_available() or index >= torch.cuda.device_count():
            raise RuntimeError(
                f"--device {dev}: no such CUDA device here (torch.cuda.is_available() is "
                f"{torch.cuda.is_available()}, {torch.cuda.device_count()} device(s)); "
                "use --device cpu"
            )


def train_one(cfg: ExperimentConfig, results: Path, progress: bool = True) -> Path:
    check_device(cfg)
    _init_worker()
    from .train import train

    return train(cfg, results, progress=progress)


def run_all(
    plan: list,
    results: Path,
    jobs: int,
    label: str = "protocol",
    launcher: str = "local",
    address: str | None = None,
) -> int:
    """Train every run of ``plan`` not yet finished: ``jobs`` local processes at a time, or
    one Ray task per run (``launcher="ray"``, ``reproduce/launch_ray.py``). A plan item is
    a config (trained under ``results``) or a ``(config, results_root)`` pair. A run that
    another driver is training (its folder's lock is held) is skipped, not failed."""
    from .train import prepare, run_folder

    items = [p if isinstance(p, tuple) else (p, Path(results)) for p in plan]
    if launcher == "local":  # under Ray the workers check the GPU Ray gives them
        for cfg, _ in items[:1]:
            check_device(cfg)
    todo = []
    for cfg, root in items:
        # read-only check first: refuses conflicting configs before anything trains
        if prepare(run_folder(root, cfg), cfg, create=False) != "finished":
            todo.append((cfg, root))
    print(f"{label}: {len(plan)} runs, {len(plan) - len(todo)} finished, {len(todo)} to train")
    if not todo:
        return 0
    progress = Progress(label, len(todo), slots=jobs)
    if launcher == "ray":
        from .launch_ray import run_ray

        run_ray(todo, progress, address)
    elif jobs == 1:
        progress.started()
        for cfg, root in todo:
            progress.finished(cfg, root, _call(train_one, cfg, root, True))
    else:
        with ProcessPoolExecutor(jobs, mp_context=get_context("spawn"),
                                 initializer=_init_worker) as pool:  # fmt: skip
            futures = {pool.submit(_call, train_one, c, r, False): (c, r) for c, r in todo}
            progress.started(min(jobs, len(todo)))
            for fut in as_completed(futures):
                progress.finished(*futures[fut], fut.result())
    return progress.close()


def _call(fn, cfg, root, flag):
    """``fn(cfg, root, flag)``, its failure returned rather than raised: one failed run
    must not take the others down."""
    from .runlog import RunBusy

    try:
        fn(cfg, root, flag)
        return None
    except RunBusy as err:
        return err
    except Exception as err:  # noqa: BLE001 (reported per run, then the exit code says so)
        return RuntimeError(f"{type(err).__name__}: {err}")


class Progress:
    """The protocol's progress (runs finished, running, queued; ETA): a bar in a terminal,
    plain lines otherwise (Docker logs, ``make run > log``)."""

    def __init__(self, label: str, total: int, slots: int) -> None:
        from tqdm import tqdm

        self.label, self.total = label, total
        self.done = self.running = self.failures = self.busy = 0
        self.t0 = time.time()
        self.bar = tqdm(total=total, desc=label, unit="run", disable=None)

    def started(self, n: int = 1) -> None:
        self.running += n

    def finished(self, cfg, root, error: Exception | None) -> None:
        from .runlog import RunBusy
        from .train import run_folder

        folder = run_folder(root, cfg)
        self.done += 1
        self.running = max(0, self.running - 1)
        if isinstance(error, RunBusy):
            self.busy += 1
            print(f"run {folder} skipped: {error}", flush=True)
        elif error is not None:
            self.failures += 1
            print(f"run {folder} failed: {error}", flush=True)
        queued = self.total - self.done - self.running
        if queued > 0:
            self.running += 1  # the next queued run takes the freed slot
            queued -= 1
        self.bar.update()
        if self.bar.disable:
            eta = (time.time() - self.t0) / self.done * (self.total - self.done)
            print(f"{self.label}: {self.done}/{self.total} finished, {self.running} running, "
                  f"{queued} queued; ETA {eta / 60:.0f} min ({folder})", flush=True)  # fmt: skip

    def close(self) -> int:
        """1 if a run failed; ``BUSY_EXIT`` if runs were left to another driver (so that
        ``reproduce-all`` does not go on to verdicts without them); else 0."""
        self.bar.close()
        if self.busy:
            print(f"{self.label}: {self.busy} run(s) were being trained by another driver; "
                  "run the command again once it is done")  # fmt: skip
        return 1 if self.failures else BUSY_EXIT if self.busy else 0


BUSY_EXIT = 3


def calibrate(
    step: str, results: Path, jobs: int, launcher: str = "local", address: str | None = None
) -> int:
    """``reproduce calibrate``: the pre-registered scene calibration (reproduce/calibration.py)."""
    from . import calibration

    if jobs < 1:
        raise SystemExit(f"--jobs must be >= 1, got {jobs}")
    if step == "screen":
        for path in calibration.screen(results):
            print(path)
        return 0
    if step == "table":
        from .calibration_table import write_calibration

        for path in write_calibration(results):
            print(path)
        return 0
    if step == "report":
        from .report import make_all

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
    MPT-NCE's advantage shows anywhere (reproduce/benchmark.py, reproduce/robustness.py).
    ``only``: a subset of the study's scenes (benchmark) or readings (robustness)."""
    from . import benchmark, robustness

    module = {"benchmark": benchmark, "robustness": robustness}[name]
    kwargs: dict = {"is_quick": is_quick}
    if seeds is not None:
        kwargs["seeds"] = seeds
    if only is not None:
        kwargs["scenes" if name == "benchmark" else "readings"] = only
    if step == "report":
        for path in module.write(results, **kwargs):
            print(path)
        return 0
    plan = module.plan(results, **kwargs)
    if step == "status":
        return status(plan, results)
    return run_all(plan, results, jobs, name, launcher, address)


def status(plan: list, results: Path) -> int:
    from .train import run_folder

    done, partial, missing, walls, conflicts = [], [], [], [], []
    for item in plan:
        cfg, root = item if isinstance(item, tuple) else (item, Path(results))
        folder = run_folder(root, cfg)
        label = f"{cfg.experiment}/{cfg.method}/seed{cfg.seed}"
        stored = folder / "config.json"
        if stored.exists() and read_json(stored).get("config_hash") != cfg.hash():
            conflicts.append(label)
        elif is_finished(folder):
            done.append(label)
            walls.append(read_json(folder / "manifest.json").get("wall_time_s", 0.0))
        elif (folder / "resume.pt").exists():
            partial.append(label)
        else:
            missing.append(label)
    print(f"finished {len(done)}, partial {len(partial)}, not started {len(missing)}"
          + (f", other config {len(conflicts)}" if conflicts else ""))  # fmt: skip
    for label in conflicts:
        print(f"  other config (not this plan's run; e.g. --quick differs): {label}")
    for label in partial:
        print(f"  partial: {label}")
    if walls and (partial or missing):
        mean = sum(walls) / len(walls)
        eta = mean * (len(partial) + len(missing))
        print(f"mean wall time per run {mean / 60:.1f} min; remaining about {eta / 3600:.2f} h "
              "on one process (divide by --jobs)")  # fmt: skip
    return 0


def eval_runs(plan: list, results: Path, scenes: int) -> int:
    """Re-evaluate finished runs' final policies on ``scenes`` scenes; writes
    ``eval_scenes<N>.json`` beside (never over) the run's own ``eval.json``."""
    from paper_env import VectorEnv

    from .evaluate import evaluate
    from .runlog import atomic_write_json
    from .train import load_policy, run_folder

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
        dims = VectorEnv(cfg.experiment, config=cfg.scene_config()).obs_dims
        agent = load_policy(cfg, dims, policy)
        out = evaluate(lambda o, a=agent: a.act(o, explore=False), cfg.scene_config(), scenes,
                       cfg.seed)  # fmt: skip
        atomic_write_json(folder / f"eval_scenes{scenes}.json", out)
        print(folder, out.get("prediction", out.get("tracking")))
    return 2 if skipped else 0


# ----- analysis: figures, tables, verdicts (reproduce/report.py) ---------------------
def figures(results: Path) -> int:
    from .report import make_figures

    for path in make_figures(Path(results) / "runs", Path(results)):
        print(path)
    return 0


def tables(results: Path) -> int:
    from .report import make_tables

    for path in make_tables(Path(results) / "runs", Path(results)):
        print(path)
    return 0


def compare(results: Path) -> int:
    from .report import make_readme

    print(make_readme(Path(results) / "runs", Path(results)))
    return 0


def render(results: Path) -> int:
    from .render_figures import render_paper_scenes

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
