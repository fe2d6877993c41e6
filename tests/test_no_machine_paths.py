"""No tracked file holds the absolute path of a machine that made it: a home folder or a
checkout (a path that starts at the root folders ``work``, ``home``, ``root`` or ``Users``). A
manifest records its command relative to the repository root
(``reproduce/store/manifest_paths.py``); a docstring says "from the repository root"."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# written in pieces so that this file does not match itself
MACHINE_PATH = re.compile("(?<![\\w.])/(" + "|".join(["wo" + "rk/", "home/\\w", "ro" + "ot/",
                                                     "Us" + "ers/\\w"]) + ")")  # fmt: skip
BINARY = (".png", ".pdf", ".gif", ".npz", ".pt")


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                             check=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: no list of tracked files")
    return [ROOT / p for p in out.decode().split("\0") if p and not p.endswith(BINARY)]


def test_no_tracked_file_holds_a_machine_path():
    hits = []
    for path in _tracked():
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        for i, line in enumerate(text.splitlines(), 1):
            if MACHINE_PATH.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()[:120]}")
    assert not hits, f"{len(hits)} lines with a machine's path:\n" + "\n".join(hits[:20])


def test_the_pattern_sees_what_it_must():
    assert MACHINE_PATH.search("cd /" + "work/main && make")
    assert MACHINE_PATH.search('"--results /' + 'home/alice/x/results"')
    assert not MACHINE_PATH.search("/opt/paper-numbers and /app/results and /tmp/x")
    assert not MACHINE_PATH.search("results/runs/prediction/maddpg/seed0")
