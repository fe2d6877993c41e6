"""REPRODUCIBILITY.md's "Faults and bad input" table keeps its word: every test it cites
exists, and the counts above it are the table's own."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _section() -> str:
    text = (ROOT / "REPRODUCIBILITY.md").read_text()
    start = text.index("## Faults and bad input")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def _rows() -> list[list[str]]:
    lines = [t for t in _section().splitlines() if t.startswith("| ") and "---" not in t]
    return [[c.strip() for c in t.strip("|").split(" | ")] for t in lines[1:]]


def test_every_cited_test_exists():
    cited = re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", _section())
    assert len(cited) >= len(_rows())
    for path, name in cited:
        assert re.search(rf"^def {name}\(", (ROOT / path).read_text(), re.M), f"{path}::{name}"


def test_the_counts_are_the_tables():
    rows = _rows()
    refused = [r for r in rows if re.search(r"refused|stops before", r[1])]
    counts = re.search(r"\*\*Counts: (\d+) cases tried; (\d+) of them bad input or a hostile "
                       r"or damaged file, all (\d+)\s+refused by name; finished runs lost: 0",
                       _section())  # fmt: skip
    assert counts, "the counts line is gone"
    assert int(counts.group(1)) == len(rows)
    assert int(counts.group(2)) == int(counts.group(3)) == len(refused)
    assert all(r[2] and not re.search(r"\bfinished run", r[2]) for r in rows)
