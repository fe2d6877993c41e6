"""One line per sitting of a plan, appended to ``<results>/sittings.jsonl`` when the sitting
ends (finished, stopped by a signal, or failed): when it started and ended, how long it
took, what it trained and where. A protocol trained over several sittings has its wall
time in this file (the sum of ``wall_s``), measured by the pipeline, not by whoever ran
it. A process killed outright (SIGKILL, power loss) writes no line for its sitting.
Torch-free."""

from __future__ import annotations

import json
import os
import time
from datetime import UTC, datetime
from pathlib import Path

from ..store.identity import code_identity, processor
from . import cost

FILE = "sittings.jsonl"


def _utc(t: float) -> str:
    return datetime.fromtimestamp(t, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def record(results: Path, started: float, outcome: str, **fields) -> dict:
    """Append the sitting that began at ``started`` (``time.time()``) and ends now."""
    now = time.time()
    commit, dirty = code_identity()
    entry = {
        "started_utc": _utc(started), "ended_utc": _utc(now),
        "wall_s": round(now - started, 1), "outcome": outcome, **fields,
        "kernels": os.environ.get("REPRODUCE_KERNELS", "exact"),
        "processor": processor(), "cpus": cost.cpus(), "commit": commit, "dirty": dirty,
    }  # fmt: skip
    path = Path(results) / FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as f:  # one write of one line: O_APPEND
        f.write(json.dumps(entry, sort_keys=True) + "\n")
        f.flush()
        os.fsync(f.fileno())
    return entry


def read(results: Path) -> list[dict]:
    """Every sitting recorded under ``results`` (a torn last line is left out)."""
    path = Path(results) / FILE
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out
