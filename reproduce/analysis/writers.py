"""The shared markdown and CSV writer of the tables: numbers as text, intervals, markdown
tables and plain CSV bytes (the committed tables' exact format; the calibration's CSVs keep
their own, committed before this writer)."""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from typing import Any

import pandas as pd


def csv_bytes(df: pd.DataFrame) -> bytes:
    """Plain CSV (``pandas.read_csv`` reads it with default arguments): 4-decimal floats,
    ``NA`` for missing values, no index."""
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format="%.4f", na_rep="NA", lineterminator="\n")
    return buf.getvalue().encode()


def fmt_number(x: Any, digits: int) -> str:
    if isinstance(x, str):
        return x
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "NA"
    return f"{x:.{digits}f}"


def interval_text(v: float, lo: float, hi: float, digits: int) -> str:
    if not math.isfinite(v):
        return "NA"
    return f"{fmt_number(v, digits)} [{fmt_number(lo, digits)}, {fmt_number(hi, digits)}]"


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"
