"""``--set KEY=VALUE`` overrides as nested dicts (JSON values, else the string), shared by
``reproduce``'s command line and PARL's driver (torch-free: it runs in the PARL venv)."""

from __future__ import annotations

import json


def parse_set(items: list[str]) -> dict:
    """``["maddpg.batch_size=64", "env.arena=open"]`` -> ``{"maddpg": {"batch_size": 64},
    "env": {"arena": "open"}}``; ``ValueError`` for an item without ``=``."""
    out: dict = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set expects key=value, got {item!r}")
        key, raw = item.split("=", 1)
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out
