"""``reproduce --help``, ``reproduce-all --help`` and every verb's ``--help`` match the
snapshot in ``tests/fixtures/cli_help.txt``: committed manifests record these commands, so
a verb, flag, default or help text may change only on purpose. After such a change:
``python -m tests.test_cli_help`` rewrites the snapshot, and the diff shows it."""

from __future__ import annotations

import argparse
import contextlib
import io
import os
from pathlib import Path

SNAPSHOT = Path(__file__).resolve().parent / "fixtures" / "cli_help.txt"


def _help(fn, argv: list[str]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        fn(argv)
    return out.getvalue()


def render() -> str:
    from reproduce.cli import build_parser, main, main_all

    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal's width
    parser = build_parser()
    verbs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parts = [("reproduce --help", _help(main, ["--help"])),
             ("reproduce-all --help", _help(main_all, ["--help"]))]  # fmt: skip
    parts += [(f"reproduce {v} --help", _help(main, [v, "--help"])) for v in verbs.choices]
    return "".join(f"===== {title}\n{text}" for title, text in parts)


def test_every_help_text_matches_the_snapshot(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    assert render() == SNAPSHOT.read_text(), (
        "a help text changed: if on purpose, run `python -m tests.test_cli_help` and commit "
        "tests/fixtures/cli_help.txt"
    )


if __name__ == "__main__":
    SNAPSHOT.write_text(render())
    print(SNAPSHOT)
