"""The checkout's git history, for the tests that check documents against the commits that
wrote them (``test_study_order``, ``test_docs_facts``): skipped where there is none."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, check=True, capture_output=True,
                          text=True).stdout.strip()  # fmt: skip


def require_history() -> None:
    """Skip unless this is a full git clone (an exported tree or a shallow clone lacks the
    commits the documents name)."""
    try:
        shallow = git("rev-parse", "--is-shallow-repository")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("no git history here (an exported tree)")
    if shallow != "false":
        pytest.skip("a shallow clone: the commits the documents name are not all here")
