"""MADDPG against MPT-NCE on MPE's standard scenes, mpe2-exact, where no reading of the
paper is in question (REPRODUCIBILITY.md, "Standard benchmark"). Runs live in
``<results>/benchmark/runs/<scene>/<method>/seed<k>/`` (``--quick`` runs, a pipeline
check, in ``<results>/benchmark/quick/runs/``). The chasers (MPE's adversaries) are the
``detection`` team, the chased the ``interference`` one (``store.runfolder.teams_of``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ... import protocol
from ...protocol import METHODS

SCENES = protocol.BENCHMARKS
SEEDS = protocol.SEEDS
ENV: dict[str, Any] = {"physics": {"integrator": "farama"}}
"""mpe2-exact: mpe2's integrator, and its action sign, which follows the integrator."""


def root(results: Path) -> Path:
    return Path(results) / "benchmark"


def plan(
    results: Path,
    scenes: Sequence[str] = SCENES,
    seeds: Sequence[int] = SEEDS,
    is_quick: bool = False,
) -> list[tuple]:
    """``(config, root)`` for both methods x ``seeds`` x ``scenes``, seed-major (every
    scene and method gets a seed before any gets two); ``is_quick``: ``--quick`` runs."""
    from ...run.config import ExperimentConfig, quick

    bad = [s for s in scenes if s not in SCENES]
    if bad:
        raise ValueError(f"benchmark scenes must be among {SCENES}, got {bad}")
    out = root(results) / "quick" if is_quick else root(results)  # smoke runs kept apart
    shrink = quick if is_quick else (lambda cfg: cfg)
    return [
        (shrink(ExperimentConfig(experiment=scene, method=m, seed=s, env=dict(ENV))), out)
        for s in seeds
        for scene in scenes
        for m in METHODS
    ]
