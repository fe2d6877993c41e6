"""One run as a launcher's worker trains it, the same for the local launcher
(``reproduce/run/launch.py``) and the Ray launcher (``reproduce/run/launch_ray.py``)."""

from __future__ import annotations

from pathlib import Path

from ..store.lock import RunBusy
from . import stopping
from .config import ExperimentConfig
from .process import check_device, init_worker


def train_one(cfg: ExperimentConfig, results: Path, progress: bool = True) -> Path:
    with stopping.running():
        # a worker that got the stop takes no further run, not even one queued before it
        stopping.check()
        check_device(cfg)
        init_worker()
        if isinstance(cfg, ExperimentConfig):
            from .train import train
        else:  # an --env run (reproduce all --env; reproduce/run/env_run.py)
            from .env_run import train

        return train(cfg, results, progress=progress)


def call(cfg, root, progress: bool):
    """``train_one(cfg, root, progress)``, its failure returned rather than raised: one
    failed run must not take the others down (``stopping.Stopped``, not an Exception,
    is raised: a stop ends them all)."""
    try:
        train_one(cfg, root, progress)
        return None
    except RunBusy as err:
        return err
    except Exception as err:  # noqa: BLE001 (reported per run, then the exit code says so)
        return RuntimeError(f"{type(err).__name__}: {err}")


def call_group(cfgs: list, root, progress: bool) -> list:
    """``call`` for the seeds of one config trained in lockstep (``train.train_group``):
    one outcome per config, in order (None, or the run's ``RunBusy`` / error). Runs that
    cannot share a process (``--env`` runs, or one config) go through ``call``."""
    if len(cfgs) == 1 or not isinstance(cfgs[0], ExperimentConfig):
        return [call(cfg, root, progress) for cfg in cfgs]
    try:
        with stopping.running():
            stopping.check()  # as train_one: no run starts after a stop
            check_device(cfgs[0])
            init_worker()
            from .train import train_group

            return [err for _, err in train_group(cfgs, Path(root), progress=progress)]
    except Exception as err:  # noqa: BLE001 (as call: every run of the group reports it)
        return [RuntimeError(f"{type(err).__name__}: {err}")] * len(cfgs)


def pool_worker_init() -> None:
    """A process-pool worker's set-up: ``init_worker``, and SIGINT / SIGTERM and a dead
    driver turned into a checkpoint and a stop (``stopping.install_worker``). The worker
    no longer ignores Ctrl-C to leave it to the driver, which then terminated it and lost
    the run's episodes since its last checkpoint."""
    init_worker()
    stopping.install_worker()
