"""One trainer per run folder: the folder's lock, and the check that the folder is still
there before a run writes into it."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path


class RunBusy(RuntimeError):
    """Another process holds the run folder's lock: it is training that run now."""


@contextlib.contextmanager
def run_lock(folder: Path):
    """An exclusive lock on a run folder (``.lock``, holding the owner's host and pid) for
    as long as one process trains it: two drivers on one results folder never train the
    same run at once. ``flock`` is released by the kernel when its process dies, so a
    killed run is free to be resumed. (On NFS, flock works only where the server supports
    it; use one driver per results folder there.)"""
    import fcntl
    import socket

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 200, 0).decode(errors="replace").strip() or "unknown"
            raise RunBusy(f"{folder} is being trained by another process ({owner})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{socket.gethostname()} pid {os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


class RunFolderGone(RuntimeError):
    """The run's folder (its ``config.json``) went away while the run trained."""


def require_folder(folder: Path) -> None:
    """Before a run writes: its folder still holds its ``config.json``. A folder deleted
    while its run trains is not silently recreated without its config (the atomic writer
    makes missing parents); the run stops, and nothing more of it is written."""
    if not (Path(folder) / "config.json").exists():
        raise RunFolderGone(
            f"{folder}: the run folder (its config.json) was deleted or moved while the run "
            "trained; nothing more of this run is written. Run the command again to train "
            "it from its first episode"
        )
