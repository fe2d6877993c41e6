"""One run as a launcher's worker trains it, the same for the local launcher
(``reproduce/run/launch.py``) and the Ray launcher (``reproduce/run/launch_ray.py``)."""

from __future__ import annotations

from pathlib import Path

from ..store.lock import RunBusy
from .config import ExperimentConfig
from .process import check_device, init_worker


def train_one(cfg: ExperimentConfig, results: Path, progress: bool = True) -> Path:
    check_device(cfg)
    init_worker()
    if isinstance(cfg, ExperimentConfig):
        from .train import train
    else:  # an --env run (reproduce all --env; reproduce/run/env_run.py)
        from .env_run import train

    return train(cfg, results, progress=progress)


def call(cfg, root, progress: bool):
    """``train_one(cfg, root, progress)``, its failure returned rather than raised: one
    failed run must not take the others down."""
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
        check_device(cfgs[0])
        init_worker()
        from .train import train_group

        return [err for _, err in train_group(cfgs, Path(root), progress=progress)]
    except Exception as err:  # noqa: BLE001 (as call: every run of the group reports it)
        return [RuntimeError(f"{type(err).__name__}: {err}")] * len(cfgs)


def pool_worker_init() -> None:
    """A process-pool worker's set-up: ``init_worker``, and Ctrl-C left to the driver.
    ``concurrent.futures`` hands a worker's KeyboardInterrupt back as the task's result
    and gives the worker the next queued run, so a worker that took Ctrl-C itself went on
    training the queue; the driver stops the workers instead (``launch.stop_pool``)."""
    import signal

    init_worker()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
