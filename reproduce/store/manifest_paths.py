"""Commands recorded without the paths of the machine that ran them: a manifest's ``command``
tells a reader how a run was made, and an absolute path in it says only where that checkout
was. ``relative_command`` writes paths relative to the repository root; ``python -m
reproduce.store.manifest_paths [RESULTS]`` rewrites that one field of the manifests already
committed, in place, and changes nothing else in them."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from .identity import CHECKOUT

ENTRY = ("reproduce/__main__.py", "reproduce/cli.py")
"""Scripts that ``python -m reproduce`` runs: recorded as that command."""


def relative_path(arg: str, root: Path) -> str:
    """``arg`` if it is not an absolute path; else relative to ``root`` when inside it,
    else its part from the last ``results`` component on (``results/...``), else its name."""
    if not os.path.isabs(arg):
        return arg
    p = Path(arg)
    try:
        return str(p.relative_to(root)) or "."
    except ValueError:
        pass
    parts = p.parts
    if "results" in parts:
        i = len(parts) - 1 - parts[::-1].index("results")
        return str(Path(*parts[i:]))
    return p.name


def relative_command(argv: Sequence[str], root: Path) -> str:
    """The command line ``argv`` with every absolute path made relative (``relative_path``)
    and ``.../reproduce/__main__.py`` written as ``python -m reproduce``."""
    out = []
    for i, arg in enumerate(argv):
        if i == 0 and arg.replace(os.sep, "/").endswith(ENTRY):
            out += ["python", "-m", "reproduce"]
        elif "=" in arg and arg.startswith("--"):
            key, value = arg.split("=", 1)
            out.append(f"{key}={relative_path(value, root)}")
        else:
            out.append(relative_path(arg, root))
    return " ".join(out)


def rewrite(results: Path, root: Path) -> list[Path]:
    """Rewrite the ``command`` of every ``manifest.json`` under ``results`` whose command
    holds an absolute path; the other fields and their order are kept. Returns the files
    changed."""
    changed = []
    for path in sorted(Path(results).rglob("manifest.json")):
        text = path.read_text()
        data = json.loads(text)
        cmd = data.get("command")
        args = [a.split("=", 1)[-1] for a in cmd.split(" ")] if isinstance(cmd, str) else []
        if not any(os.path.isabs(a) for a in args):
            continue
        data["command"] = relative_command(cmd.split(" "), root)
        indent = 2 if text.startswith("{\n  ") else None
        new = json.dumps(data, indent=indent, sort_keys=list(data) == sorted(data))
        path.write_text(new + ("\n" if text.endswith("\n") else ""))
        changed.append(path)
    return changed


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    results = Path(args[0]) if args else Path("results")
    for path in rewrite(results, CHECKOUT):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
