"""One run as a launcher's worker trains it, the same for the local launcher
(``reproduce/run/launch.py``) and the Ray launcher (``reproduce/run/launch_ray.py``)."""

from __future__ import annotations

from pathlib import Path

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


def call(fn, cfg, root, flag):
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


class Interrupted(RuntimeError):
    """A pool worker's run stopped by Ctrl-C (or one it did not start after that)."""


_STOPPED = False
"""Set in a pool worker once Ctrl-C reached it: it starts no further run."""


def pool_call(fn, cfg, root, flag):
    """``call`` in a process-pool worker. A terminal's Ctrl-C reaches every process of the
    foreground group; ``concurrent.futures`` hands a worker's KeyboardInterrupt back as the
    task's result and gives the worker the next queued run, so without this an interrupted
    protocol went on training its queue. Here the interrupted run ends (it resumes from
    its last checkpoint) and the worker starts no other."""
    global _STOPPED
    if _STOPPED:
        return Interrupted("not started: the protocol was interrupted")
    try:
        return call(fn, cfg, root, flag)
    except KeyboardInterrupt:
        _STOPPED = True
        return Interrupted("interrupted; it resumes from its last checkpoint")
