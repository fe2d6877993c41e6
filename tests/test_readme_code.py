"""README.md's Python runs as written: every ```python block, each in a fresh interpreter
from an empty folder (so it relies on nothing but the installed packages; ``mpe2`` is in
the ``test`` extra, as the README says), must exit 0. And the README keeps its shape: a
two-minute read (at most 150 lines, no paragraph or list item over 8 lines, no table cell
of prose)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def python_blocks(text: str) -> list[str]:
    """The body of every fenced block whose info string is ``python``."""
    return re.findall(r"^```python\n(.*?)^```$", text, flags=re.M | re.S)


BLOCKS = python_blocks(README)


def test_the_readme_has_python_to_run():
    assert BLOCKS, "README.md holds no ```python block"
    if any(re.search(r"^\s*(?:import|from) mpe2\b", b, re.M) for b in BLOCKS):
        assert "`test` extra" in README, "a block needs mpe2: say which extra installs it"


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_every_python_block_of_the_readme_runs_as_written(index, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["MPLBACKEND"] = "Agg"
    res = subprocess.run([sys.executable, "-c", BLOCKS[index]], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert res.returncode == 0, f"README block {index + 1}:\n{BLOCKS[index]}\n{res.stderr[-3000:]}"


def _paragraphs(text: str) -> list[list[str]]:
    """Runs of prose lines outside code fences and tables; a list item starts its own."""
    out, cur, fenced = [], [], False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        starts = line.startswith(("- ", "* ", "#", "|", "![")) or not line.strip()
        if fenced or line.startswith("```") or starts:
            if cur:
                out.append(cur)
            cur = [line] if not fenced and line.startswith(("- ", "* ")) else []
            continue
        cur.append(line)
    return out + ([cur] if cur else [])


def test_the_readme_is_a_two_minute_read():
    lines = README.splitlines()
    assert len(lines) <= 150, f"README.md has {len(lines)} lines"
    long = [p[0] for p in _paragraphs(README) if len(p) > 8]
    assert not long, f"paragraphs over 8 lines start with: {long}"
    cells = [c.strip() for ln in lines if ln.startswith("|") for c in ln.strip("|").split("|")]
    prose = [c for c in cells if len(c) > 110]
    assert not prose, f"table cells of prose: {prose}"
