"""``reproduce all --launcher ray``: every run a Ray task (one CPU and one torch thread, or
one GPU with ``--device cuda``), writing to the same run store as the local launcher.

A cluster needs only a results folder that every node sees at the same path (NFS, a
mounted bucket): the code reaches the workers through Ray's runtime environment
(``py_modules``: the three packages, not the results), and each run's lock, checkpoints
and files live in its run folder. A worker killed mid-run is retried by Ray (up to
``MAX_RETRIES`` times) and the run resumes from its last checkpoint; a driver started
again skips finished runs and resumes the others; a run another driver is training is
skipped (``store.lock.run_lock``).
"""

from __future__ import annotations

from pathlib import Path

MAX_RETRIES = 3
"""Ray's retries of a task whose worker died (system failures; a run's own errors are
reported, not retried)."""


def _train_task(cfgs: list, root: str) -> list:
    from .worker import call_group

    return call_group(cfgs, Path(root), False)


def _init(address: str | None) -> None:
    import ray

    import agents
    import paper_env
    import reproduce

    from ..store.identity import code_identity

    commit, dirty = code_identity()
    runtime_env = {
        "py_modules": [paper_env, agents, reproduce],
        # the workers have no checkout: they record the driver's code in their manifests
        "env_vars": {
            "OMP_NUM_THREADS": "1",
            "REPRODUCE_COMMIT": commit,
            "REPRODUCE_DIRTY": "true" if dirty else "false",
        },
    }
    if ray.is_initialized():  # a caller (or a test) started or joined a cluster already
        return
    ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)


def run_ray(groups: list, progress, address: str | None = None) -> None:
    """Submit every group of ``(config, results_root)`` pairs (``launch.lockstep_groups``:
    one run, or the seeds of one config in lockstep) as a task; report each run as its
    task finishes through ``progress`` (``launch.Progress``)."""
    import ray

    _init(address)
    resources = ray.cluster_resources()
    task = ray.remote(_train_task)
    pending = {}
    device = groups[0][0][0].maddpg.device
    gpu = device.startswith("cuda")
    if gpu and device != "cuda":
        raise ValueError(
            f"--device {device}: under Ray use --device cuda; each task gets one GPU and sees "
            "it as cuda"
        )
    slots = int(resources.get("GPU" if gpu else "CPU", 1))
    for group in groups:
        opts = {"num_cpus": 1, "num_gpus": 1 if gpu else 0, "max_retries": MAX_RETRIES}
        cfgs, root = [c for c, _ in group], group[0][1]
        ref = task.options(**opts).remote(cfgs, str(Path(root).resolve()))
        pending[ref] = group
    progress.slots = max(1, slots)
    progress.start(progress.slots)
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                group = pending.pop(ref)
                try:
                    errors = ray.get(ref)
                except Exception as err:  # noqa: BLE001 (died more than MAX_RETRIES times)
                    errors = [RuntimeError(f"{type(err).__name__}: {err}")] * len(group)
                for (cfg, root), error in zip(group, errors, strict=True):
                    progress.finished(cfg, root, error)
    except KeyboardInterrupt:  # stopping.Stopped: no queued task starts
        # a running task is interrupted, not checkpointed at the episode it reached (Ray's
        # cancel raises inside it): it resumes from its last periodic checkpoint
        for ref in pending:
            ray.cancel(ref)
        raise
