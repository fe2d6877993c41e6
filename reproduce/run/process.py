"""A process that trains runs, set up the same way by ``reproduce train``, the local pool's
workers, Ray's tasks and ``--env`` runs: one torch thread, the heap kept, and a run asked
for on a missing GPU refused before anything is written."""

from __future__ import annotations


def init_worker() -> None:
    import torch

    from .memory import keep_heap

    torch.set_num_threads(1)  # one intra-op thread per process (docs/performance.md, item 6)
    keep_heap()  # no page faults re-taken every learn round (reproduce/run/memory.py)


def check_device(cfg) -> None:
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
