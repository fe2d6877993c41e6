"""The layering the layout promises (README, "Layout"): ``paper_env`` and ``agents`` never
import each other (nor ``reproduce``), and inside ``reproduce`` the ``run`` subpackage,
which writes run data, never imports ``analysis``, which reads it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved)."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base]) if base else ".".join(parts)
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


@pytest.mark.parametrize(
    ("folder", "forbidden"),
    [
        ("paper_env", ("agents", "reproduce")),
        ("agents", ("paper_env", "reproduce")),
        ("reproduce/run", ("reproduce.analysis",)),
    ],
)
def test_no_forbidden_imports(folder, forbidden):
    bad = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in forbidden):
                bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_the_check_sees_relative_imports():
    names = _imports(ROOT / "reproduce" / "analysis" / "calibration_table.py")
    assert "reproduce.run.calibration" in names and "reproduce.analysis.metrics" in names


def test_provenance_reads_the_whole_checkout():
    """The manifests' commit and dirty flag come from the folder that holds all three
    packages, not from ``reproduce/`` alone (where ``git status -- .`` would miss edits to
    ``agents/`` and ``paper_env/``)."""
    from reproduce.run import train

    assert train.CHECKOUT == ROOT
    assert {"agents", "paper_env", "reproduce"} <= {p.name for p in train.CHECKOUT.iterdir()}
