"""Live TensorBoard scalars of a training run, what the tables read, while it trains
(REPRODUCIBILITY.md, "Live curves (TensorBoard)").

Each run writes to ``<results>/tb/<its folder under results>`` (git-ignored). At the end of
every D21 window (``cfg.window`` episodes; step = episodes so far): ``curves/<name>``, the
window means of the team returns as ``reproduce.analysis.metrics`` computes the tables'
curves (from the returns rounded to float32 as ``returns.npz`` stores them; the names are
``open_board``'s ``curves``), ``learn/<column>`` (window means of ``learn.npz``'s columns;
all-NaN ones, MADDPG's own critic, left out), ``time/wall_s`` (earlier sittings included)
and ``time/episodes_per_s``; after each evaluation ``eval/<metric>`` (periodic) or
``eval_final/<metric>``, every number of ``eval.json``'s entry.

It reads what the loop already keeps (``RunState``) and writes nothing the run reads, so
a run's numerics are the same with it on or off (tested byte for byte). On by default;
``--no-tensorboard`` (or ``REPRODUCE_TENSORBOARD=0`` in the environment, which ``--jobs``
workers inherit) turns it off; the manifest records which (``tensorboard``). A resumed
run's writer purges what the interrupted sitting logged after its last checkpoint.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

ENV_VAR = "REPRODUCE_TENSORBOARD"
FOLDER = "tb"
"""The log folder's name inside a results folder."""


def enabled() -> bool:
    """Whether runs of this process log (``REPRODUCE_TENSORBOARD``, default on)."""
    return os.environ.get(ENV_VAR, "1").strip().lower() not in ("0", "false", "no", "off")


@contextlib.contextmanager
def setting(on: bool | None):
    """``REPRODUCE_TENSORBOARD`` set for a block (the CLI's flag; None leaves it)."""
    old = os.environ.get(ENV_VAR)
    if on is not None:
        os.environ[ENV_VAR] = "1" if on else "0"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = old


def logdir(results: Path, folder: Path) -> Path:
    """``<results>/tb/<folder relative to results>`` (a folder elsewhere: its own name)."""
    results, folder = Path(results).resolve(), Path(folder).resolve()
    try:
        rel = folder.relative_to(results)
    except ValueError:
        rel = Path(folder.name)
    return results / FOLDER / rel


def d21_members(names: Sequence[str], teams: Sequence[str], red_only: bool) -> dict:
    """Agent masks of the D21 curves: ``overall`` = detection + interference, the latter
    only the red ``interferer`` agents when ``red_only`` (D28 ``eq11_targets="red"``)."""
    det = np.array([t == "detection" for t in teams])
    inter = np.array([t == "interference" for t in teams])
    if red_only:
        inter &= np.array([n.startswith("interferer") for n in names])
    return {"overall": det | inter, "detection": det, "interference": inter}


class _Off:
    """What ``open_board`` returns when logging is off: every call does nothing."""

    def update(self, state, wall) -> None:
        pass

    def evaluation(self, episode: int, result: dict, final: bool = False) -> None:
        pass

    def close(self) -> None:
        pass


def open_board(results, folder, curves: dict, window: int, columns: Sequence[str], state):
    """The run's board (``RunBoard``), or a no-op one when logging is off.

    ``curves``: name -> agent mask ``[agents]`` (``d21_members``, plus any of one's own);
    ``columns``: ``learn.npz``'s columns, ``episode`` first; ``state``: the ``RunState``
    the loop appends to."""
    if not enabled():
        return _Off()
    return RunBoard(logdir(results, folder), curves, window, columns, state)


class RunBoard:
    """Writes one run's scalars as its windows fill (see the module docstring)."""

    def __init__(self, path: Path, curves: dict, window: int, columns, state) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as err:  # a declared dependency; say how to go on without it
            raise RuntimeError(
                f"TensorBoard logging needs the tensorboard package ({err}); install it "
                f"(pip install -c constraints.txt -e .) or pass --no-tensorboard"
            ) from None
        path.mkdir(parents=True, exist_ok=True)
        # a resumed sitting: TensorBoard drops what the last one logged after the checkpoint
        purge = state.episode + 1 if state.episode else None
        self.writer = SummaryWriter(str(path), purge_step=purge, flush_secs=30)
        self.path, self.window, self.columns = path, window, list(columns)
        self.curves = {k: np.asarray(v, dtype=bool) for k, v in curves.items()}
        self.done = state.episode // window  # windows already logged
        starts = [row[0] for row in state.learn]
        self.learn_at = int(np.searchsorted(starts, self.done * window)) if starts else 0
        self.last = (state.episode, time.time())

    def update(self, state, wall) -> None:
        """Log every window completed since the last call; ``wall()``: the run's wall time."""
        w, logged = self.window, False
        while (self.done + 1) * w <= state.episode:
            lo, hi = self.done * w, (self.done + 1) * w
            block = np.asarray(state.returns[lo:hi], dtype=np.float32).astype(np.float64)
            for name, mask in self.curves.items():
                self.writer.add_scalar(f"curves/{name}", block[:, mask].sum(1).mean(), hi)
            self._learn(state.learn, hi)
            self.done += 1
            logged = True
        if logged:
            now = time.time()
            rate = (state.episode - self.last[0]) / max(now - self.last[1], 1e-9)
            self.writer.add_scalar("time/wall_s", wall(), state.episode)
            self.writer.add_scalar("time/episodes_per_s", rate, state.episode)
            self.last = (state.episode, now)
            self.writer.flush()

    def _learn(self, rows: list, end: int) -> None:
        start = self.learn_at
        while self.learn_at < len(rows) and rows[self.learn_at][0] < end:
            self.learn_at += 1
        if self.learn_at == start:
            return
        block = np.asarray(rows[start : self.learn_at], dtype=np.float64)
        for j, name in enumerate(self.columns[1:], start=1):
            col = block[:, j]
            if not np.isnan(col).all():
                self.writer.add_scalar(f"learn/{name}", float(np.nanmean(col)), end)

    def evaluation(self, episode: int, result: dict, final: bool = False) -> None:
        """Every number of one ``eval.json`` entry (``seed``, ``episode``, ``scenes`` left out)."""
        prefix = "eval_final" if final else "eval"
        for tag, value in _numbers(result):
            self.writer.add_scalar(f"{prefix}/{tag}", value, episode)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def _numbers(d: dict, prefix: str = ""):
    for key, value in sorted(d.items()):
        if key in ("seed", "episode", "scenes"):
            continue
        if isinstance(value, dict):
            yield from _numbers(value, f"{prefix}{key}/")
        elif isinstance(value, int | float) and not isinstance(value, bool):
            yield f"{prefix}{key}", float(value)
