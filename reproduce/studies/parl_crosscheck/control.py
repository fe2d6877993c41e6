"""The PARL crosscheck's control: our MADDPG in PARL's update order on the same
``simple_tag`` (``reproduce parl-crosscheck control``).

The crosscheck's two sides differ in one documented way besides the framework: PARL's
example updates the agents one after another, ours in one batched round
(``MADDPGConfig.update_order`` says how). These runs are the benchmark's MADDPG
``simple_tag`` runs (same scene, env config and settings) with ``maddpg.update_order =
"sequential"`` and nothing else changed, so the report can say whether a difference
between PARL and ours is the order (PARL vs these) or not (these vs ours).

Runs live in ``<results>/parl_crosscheck/control/runs/simple_tag/maddpg/seed<k>/``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ... import protocol
from ...parl_crosscheck import settings
from ..benchmark import plan as benchmark

SCENE = "simple_tag"
MADDPG = {"update_order": "sequential"}
"""The one field that differs from the benchmark's runs."""


def root(results: Path) -> Path:
    """Where the control's runs live (``runs/`` below it), beside PARL's."""
    return settings.root(results) / "control"


def plan(results: Path, seeds: Sequence[int] = protocol.SEEDS) -> list[tuple]:
    """``(config, root)`` per seed: the benchmark's MADDPG ``simple_tag`` config of that
    seed with PARL's update order."""
    return [
        (cfg.with_overrides({"maddpg": MADDPG}), root(results))
        for cfg, _ in benchmark.plan(results, scenes=(SCENE,), seeds=seeds)
        if cfg.method == "maddpg"
    ]
