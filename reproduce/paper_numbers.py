"""The paper's own numbers, read from ``reproduce/paper_data/*.csv`` (their one source of
truth, each row quoting the table row or sentence it was transcribed from; package data,
so an installed package has them too). The reports copy them beside themselves, into
``<results>/paper/`` (``results/paper/`` of the checkout is that copy)."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

PAPER_DIR = Path(
    os.environ.get("REPRODUCE_PAPER_DIR") or Path(__file__).resolve().parent / "paper_data"
)
"""``reproduce/paper_data/`` of this package, or ``$REPRODUCE_PAPER_DIR`` (another set of
numbers of the same format, e.g. for a test)."""
VALUE_COLUMN = {"table4": "stable_reward", "table5": "stable_training_time"}


@dataclass(frozen=True)
class PaperRow:
    """One (experiment, curve) comparison of Table 4 or 5."""

    experiment: str
    curve: str
    maddpg: float
    mptnce: float
    pct: float
    """The table's printed percentage increase."""
    pct_text: float
    """The percentage Section 4.4's text gives for the same row (25.86 vs 25.85 once)."""
    source: str
    """The quoted table rows (MADDPG; MPT-NCE)."""


@dataclass(frozen=True)
class Claim:
    claim_id: str
    claim: str
    value: float | None
    unit: str
    tested_by: str
    source: str


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def paper_table(name: str, paper_dir: Path = PAPER_DIR) -> dict[tuple[str, str], PaperRow]:
    """Table 4 (``table4``, stable rewards) or Table 5 (``table5``, stable training times
    in episodes), keyed by ``(experiment, curve)`` in the paper's row order."""
    if name not in VALUE_COLUMN:
        raise ValueError(f"name must be one of {sorted(VALUE_COLUMN)}, got {name!r}")
    rows = _read(Path(paper_dir) / f"{name}.csv")
    out: dict[tuple[str, str], PaperRow] = {}
    col = VALUE_COLUMN[name]
    for old, new in zip(rows[0::2], rows[1::2], strict=True):
        key = (old["experiment"], old["curve"])
        if (new["experiment"], new["curve"]) != key or (old["method"], new["method"]) != (
            "maddpg",
            "mptnce",
        ):
            raise ValueError(f"{name}.csv: expected a MADDPG row then an MPT-NCE row for {key}")
        out[key] = PaperRow(
            experiment=key[0],
            curve=key[1],
            maddpg=float(old[col]),
            mptnce=float(new[col]),
            pct=float(new["percentage_increase"]),
            pct_text=float(new["text_percentage"]),
            source=f"{old['source']}; {new['source']}",
        )
    return out


def paper_claims(paper_dir: Path = PAPER_DIR) -> dict[str, Claim]:
    """The headline claims of ``claims.csv``, keyed by ``claim_id``."""
    rows = _read(Path(paper_dir) / "claims.csv")
    return {
        r["claim_id"]: Claim(**{**r, "value": float(r["value"]) if r["value"] else None})
        for r in rows
    }
