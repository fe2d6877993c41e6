"""Every document that the code, the tests or the docs cite is in the repository."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKIP = {".venv", ".parl-venv", ".git", "out", "__pycache__", ".pytest_cache", ".ruff_cache"}


def _sources():
    for p in ROOT.rglob("*"):
        if p.is_file() and p.suffix in (".py", ".md", ".toml") and not SKIP & set(p.parts):
            yield p


def test_every_cited_markdown_file_exists():
    have = {p.name for p in ROOT.rglob("*.md") if not SKIP & set(p.parts)}
    missing = []
    for p in _sources():
        for name in re.findall(r"[\w./-]*?([\w-]+\.md)\b", p.read_text(encoding="utf-8")):
            if name not in have:
                missing.append(f"{p.relative_to(ROOT)} cites {name}")
    assert not missing, "\n".join(sorted(set(missing)))
