"""Is the verdict a property of one reading? MPT-NCE under the readings the paper allows
(REPRODUCIBILITY.md, "The readings grid": what each changes and why the paper allows it),
each against the same MADDPG runs, on the calibrated scenes (``results/calibration/
selection.json``). ``default`` is the calibrated protocol's own runs
(``results/calibrated/runs``), its first five seeds; another reading's runs live in
``<results>/robustness/<reading>/runs/<experiment>/<method>/seed<k>/``; ``--quick`` runs
(a pipeline check) in ``<results>/robustness/quick/``, apart from every real run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...protocol import EXPERIMENTS, METHODS
from ...store.runfolder import RunLog, finished_run, run_folder

SEEDS = (0, 1, 2, 3, 4)


@dataclass(frozen=True)
class Reading:
    name: str
    ids: str
    """The readings of REPRODUCIBILITY.md it selects."""
    mptnce: dict[str, Any] = field(default_factory=dict)
    """Overrides of ``MPTNCEConfig``."""
    maddpg: dict[str, Any] = field(default_factory=dict)
    """Overrides of ``MADDPGConfig`` both methods share (then MADDPG has runs of its own)."""


READINGS = (
    Reading("default", "D9 discounted, D10 local, D11 lookahead; Table 3"),
    Reading("own-masked", "D10 masked", {"own_q": "masked"}),
    Reading(
        "literal-terminal",
        "D9 literal + D15 terminal at step 25",
        {"target_form": "literal"},
        {"truncation_as_done": True},
    ),  # fmt: skip
    Reading("no-lookahead", "D11 none", {"policy_lookahead": "none"}),
    Reading(
        "table3-strong",
        "Table 3 variant: α, δ, β, φ = 0.6, 0.4, 0.6, 0.4",
        {"alpha": 0.6, "delta": 0.4, "beta": 0.6, "phi": 0.4},
    ),  # fmt: skip
)
NAMES = tuple(r.name for r in READINGS)
BY_NAME = {r.name: r for r in READINGS}


def root(results: Path) -> Path:
    return Path(results) / "robustness"


def _config(
    results: Path, reading: Reading, experiment: str, method: str, seed: int, is_quick: bool
):
    """A run's config and root; MADDPG without shared overrides is the calibrated
    protocol's run (the same config, so the same folder and hash). ``is_quick``: the
    ``--quick`` shrink of it (a pipeline check)."""
    from ...run.config import ExperimentConfig, quick
    from ..calibration.plan import calibrated_root, read_selection

    chosen = read_selection(results)
    if experiment not in chosen or chosen[experiment].get("provisional", True):
        raise ValueError(
            f"no final calibrated reading for {experiment} in selection.json "
            "(reproduce calibrate table, after every calibration run has finished)"
        )
    cfg = ExperimentConfig(experiment=experiment, method=method, seed=seed,
                           env=dict(chosen[experiment]["env"]))  # fmt: skip
    over = {"maddpg": dict(reading.maddpg)} if reading.maddpg else {}
    if method == "mptnce" and reading.mptnce:
        over["mptnce"] = dict(reading.mptnce)
    shared = reading.name == "default" or (method == "maddpg" and not reading.maddpg)
    if is_quick:  # smoke runs never enter the real run folders (nor conflict with them)
        cfg = quick(cfg)
        where = root(results) / "quick" / ("calibrated" if shared else reading.name)
    else:
        where = calibrated_root(results) if shared else root(results) / reading.name
    return (cfg if shared else cfg.with_overrides(over)), where


def plan(
    results: Path,
    readings: Sequence[str] = NAMES,
    seeds: Sequence[int] = SEEDS,
    is_quick: bool = False,
) -> list[tuple]:
    """``(config, root)`` of every run the readings need and do not share, seed-major
    (each reading gets a seed of both experiments before any gets two). The ``default``
    reading and the shared MADDPG runs are the calibrated protocol's."""
    out: dict[tuple[str, str], tuple] = {}  # the first of each (config, folder), in order
    for s in seeds:
        for name in readings:
            for e in EXPERIMENTS:
                for m in METHODS:
                    cfg, where = _config(results, BY_NAME[name], e, m, s, is_quick)
                    out.setdefault((cfg.hash(), str(where)), (cfg, where))
    return list(out.values())


def reading_runs(
    results: Path, reading: Reading, seeds: Sequence[int] = SEEDS, is_quick: bool = False
) -> list[RunLog]:
    """The finished runs a reading's verdicts rest on: its MPT-NCE runs and its MADDPG
    baseline, ``seeds`` only (so every column rests on the same seeds)."""
    out = []
    for e in EXPERIMENTS:
        for m in METHODS:
            for s in seeds:
                cfg, where = _config(results, reading, e, m, s, is_quick)
                run = finished_run(run_folder(where, cfg), cfg.hash())
                if run is not None:
                    out.append(run)
    return out
