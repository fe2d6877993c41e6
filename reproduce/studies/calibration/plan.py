"""The scene calibration, as pre-registered in ``results/calibration/PREREGISTRATION.md``.

Only the paper's MADDPG rows of Table 4 (stable detection and interference rewards) are
fitted; MPT-NCE's numbers are never read here. Candidates are scene readings (env
overrides plus the interference-curve membership of D21/D28); each is screened by the
scripted envelope (``envelope.py`` here) and, if it survives, trained with MADDPG on
``SEEDS``. The loss, tolerance and selection rule below are the pre-registered ones.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ... import protocol

EXPERIMENTS = protocol.EXPERIMENTS
SEEDS = (100, 101)
"""Calibration seeds, disjoint from the protocol's 0-9 so no verdict run selects itself."""
TOLERANCE = 0.15
"""Matched: both |D - D*| and |I - I*| within 15% of S = |D*| + |I*| (per experiment)."""
MAX_TRAINED_PER_EXPERIMENT = 6
"""At most 6 candidates x 2 seeds x 2 experiments = 24 runs; survivors past the 6th in
list order are not trained (reported as such)."""

_HALF = {"half_extent": 0.5, "arena_scaling": "layout"}


@dataclass(frozen=True)
class Candidate:
    name: str
    experiment: str
    env: dict[str, Any] = field(default_factory=dict)
    interference: str = "all"
    """Which targets the Interference curve sums: ``all`` or ``red`` (D21 variant, D28)."""
    why: str = ""

    @property
    def departures(self) -> int:
        """Scene fields changed from the default reading (the selection's tie-break; the
        red Interference curve goes with ``eq11_targets`` and is not counted again)."""
        return len(self.env)


def _c(name, experiment, env, why, interference="all") -> Candidate:
    return Candidate(name, experiment, dict(env), interference, why)


CANDIDATES: tuple[Candidate, ...] = (
    # ----- prediction, in priority order (MAX_TRAINED_PER_EXPERIMENT applies in this order)
    _c("default", "prediction", {}, "the committed reading (D7 2x2 arena, D16 bonus 10)"),
    _c("half-b5", "prediction", {**_HALF, "collision_bonus": 5.0},
       "1x1 arena, MPE-sized agents; world_comm's bonus 5"),
    _c("half-b10", "prediction", {**_HALF}, "1x1 arena, MPE-sized agents; simple_tag's bonus 10"),
    _c("half-b5-open", "prediction", {**_HALF, "collision_bonus": 5.0, "arena": "open"},
       "as half-b5 in MPE's open arena, boundary penalty with scaled onset"),
    _c("full-b5", "prediction", {"collision_bonus": 5.0}, "2x2 arena, bonus 5"),
    _c("uniform-b10", "prediction", {"half_extent": 0.5, "arena_scaling": "uniform"},
       "a uniformly scaled world: an exact similarity of the default"),
    _c("half-b0", "prediction", {**_HALF, "collision_bonus": 0.0},
       "1x1 arena, pure Eq. 11/12 (no collision term)"),
    # ----- tracking
    _c("default", "tracking", {}, "the committed reading"),
    _c("half-b5-red", "tracking", {**_HALF, "collision_bonus": 5.0, "eq11_targets": "red"},
       "1x1, bonus 5; Eq. 11/12 sums and the Interference curve leave the purple agents out",
       "red"),
    _c("half-b5", "tracking", {**_HALF, "collision_bonus": 5.0}, "1x1 arena, bonus 5"),
    _c("half-b10-red", "tracking", {**_HALF, "eq11_targets": "red"},
       "1x1, bonus 10; sums without the purple agents", "red"),
    _c("half-b5-open", "tracking", {**_HALF, "collision_bonus": 5.0, "arena": "open"},
       "1x1 open arena, targets pay the boundary penalty (onset scaled)"),
    _c("half-b5-open-red", "tracking",
       {**_HALF, "collision_bonus": 5.0, "arena": "open", "eq11_targets": "red"},
       "half-b5-open with sums and Interference curve without the purple agents", "red"),
    _c("half-b10-open", "tracking", {**_HALF, "arena": "open"}, "1x1 open arena, bonus 10"),
    _c("full-open-b10", "tracking", {"arena": "open"},
       "MPE's open plane at MPE's scale (D7's alternative), bonus 10"),
    _c("full-open-b5", "tracking", {"arena": "open", "collision_bonus": 5.0},
       "MPE's open plane, bonus 5"),
    _c("half-b5-red-penalty", "tracking",
       {**_HALF, "collision_bonus": 5.0, "eq11_targets": "red",
        "target_boundary_penalty": "always"},
       "half-b5-red with the targets' boundary penalty", "red"),
    _c("half-b10", "tracking", {**_HALF}, "1x1 arena, bonus 10"),
    _c("uniform-b10", "tracking", {"half_extent": 0.5, "arena_scaling": "uniform"},
       "a uniformly scaled world"),
    _c("half-b0", "tracking", {**_HALF, "collision_bonus": 0.0}, "1x1, pure Eq. 11/12"),
)  # fmt: skip


def candidate(experiment: str, name: str) -> Candidate:
    for c in CANDIDATES:
        if (c.experiment, c.name) == (experiment, name):
            return c
    names = [c.name for c in CANDIDATES if c.experiment == experiment]
    raise ValueError(f"no calibration candidate {name!r} for {experiment}; known: {names}")


def paper_point(experiment: str) -> tuple[float, float]:
    """The paper's MADDPG stable (detection, interference) rewards, Table 4."""
    from ...paper_numbers import paper_table

    t4 = paper_table("table4")
    return t4[(experiment, "detection")].maddpg, t4[(experiment, "interference")].maddpg


def scale(experiment: str) -> float:
    d, i = paper_point(experiment)
    return abs(d) + abs(i)


def loss(experiment: str, detection: float, interference: float) -> float:
    """max(|D - D*|, |I - I*|) / (|D*| + |I*|): 0 is the paper's point."""
    d, i = paper_point(experiment)
    return max(abs(detection - d), abs(interference - i)) / scale(experiment)


def run_root(results: Path, c: Candidate) -> Path:
    """The results folder of a candidate's runs (``<root>/runs/<experiment>/maddpg/seed<k>``).
    The default reading reuses the committed protocol's MADDPG runs."""
    if c.name == "default":
        return Path(results)
    return Path(results) / "calibration" / "candidates" / c.name


def select(losses: dict[str, float], candidates: list[Candidate]) -> str | None:
    """The pre-registered rule: lowest mean loss over seeds among trained candidates;
    ties (within 1e-9) go to the candidate with fewer departures from the default, then
    to the earlier one in list order."""
    ranked = [
        (losses[c.name], c.departures, k, c.name)
        for k, c in enumerate(candidates)
        if c.name in losses and np.isfinite(losses[c.name])
    ]
    if not ranked:
        return None
    best = min(ranked)
    ties = [r for r in ranked if r[0] - best[0] <= 1e-9]
    return min(ties, key=lambda r: (r[1], r[2]))[3]


# ----- step 3: screening without training ---------------------------------------------
SCREEN_EPISODES = 200
"""Episodes per envelope point (all stepped side by side)."""


def screen(results: Path) -> list[Path]:
    """Every candidate's scripted envelope and verdict: ``results/calibration/screen.csv``
    (one row per candidate) and ``envelope_points.csv`` (every point)."""
    import pandas as pd

    from .envelope import envelope, hull_distance

    rows, points = [], []
    trained = dict.fromkeys(EXPERIMENTS, 0)
    for c in CANDIDATES:
        pts = envelope(c.experiment, c.env, c.interference, SCREEN_EPISODES)
        arr = np.array([[p.detection, p.interference] for p in pts])
        dist = hull_distance(arr, np.array(paper_point(c.experiment))) / scale(c.experiment)
        survives = dist <= TOLERANCE
        train = survives and c.name != "default"
        if train:
            train = trained[c.experiment] < MAX_TRAINED_PER_EXPERIMENT
            trained[c.experiment] += train
        rows.append(
            {
                "experiment": c.experiment,
                "candidate": c.name,
                "env": " ".join(f"{k}={v}" for k, v in c.env.items()) or "(defaults)",
                "interference": c.interference,
                "hull_distance": round(dist, 4),
                "survives": survives,
                "trained": train,
                "detection_min": arr[:, 0].min(),
                "detection_max": arr[:, 0].max(),
                "interference_min": arr[:, 1].min(),
                "interference_max": arr[:, 1].max(),
            }  # fmt: skip
        )
        points += [{"experiment": c.experiment, "candidate": c.name, **vars(p)} for p in pts]
    out = Path(results) / "calibration"
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "screen.csv", out / "envelope_points.csv"]
    pd.DataFrame(rows).to_csv(paths[0], index=False, float_format="%.4f")
    pd.DataFrame(points).to_csv(paths[1], index=False, float_format="%.4f")
    return paths


def screened(results: Path) -> list[Candidate]:
    """The candidates ``screen.csv`` marks for training, in list order."""
    import pandas as pd

    path = Path(results) / "calibration" / "screen.csv"
    if not path.exists():
        raise ValueError(f"{path} is missing: run `reproduce calibrate screen` first")
    df = pd.read_csv(path)
    keep = {(r.experiment, r.candidate) for r in df.itertuples() if bool(r.trained)}
    return [c for c in CANDIDATES if (c.experiment, c.name) in keep]


# ----- step 4: screening with training ------------------------------------------------
def training_plan(results: Path) -> list[tuple]:
    """``(config, results_root)`` for each surviving candidate and seed, seed-major so
    every candidate has one seed before any has two."""
    from ...run.config import ExperimentConfig

    plan = []
    for seed in SEEDS:
        for c in screened(results):
            cfg = ExperimentConfig(experiment=c.experiment, method="maddpg", seed=seed,
                                   env=dict(c.env))  # fmt: skip
            plan.append((cfg, run_root(results, c)))
    return plan


# ----- step 5: the calibrated protocol -------------------------------------------------
PROTOCOL_SEEDS = protocol.SEEDS
METHODS = protocol.METHODS


def calibrated_root(results: Path) -> Path:
    """Where the calibrated protocol's runs live: ``<results>/calibrated/runs/...``."""
    return Path(results) / "calibrated"


def protocol_plan(results: Path) -> list[tuple]:
    """Both methods x ``PROTOCOL_SEEDS`` on each experiment's selected reading
    (``selection.json``), seed-major like ``reproduce all``."""
    from ...run.config import ExperimentConfig

    chosen = read_selection(results)
    missing = [e for e in EXPERIMENTS if e not in chosen]
    if missing:
        raise ValueError(f"selection.json has no selected reading for {missing}")
    early = [e for e in EXPERIMENTS if chosen[e].get("provisional", True)]
    if early:
        raise ValueError(
            f"the selection for {early} is provisional: some calibration runs are unfinished "
            "(reproduce calibrate status; then reproduce calibrate table)"
        )
    root = calibrated_root(results)
    return [
        (ExperimentConfig(experiment=e, method=m, seed=s, env=dict(chosen[e]["env"])), root)
        for s in PROTOCOL_SEEDS
        for e in EXPERIMENTS
        for m in METHODS
    ]


def read_selection(results: Path) -> dict:
    path = Path(results) / "calibration" / "selection.json"
    if not path.exists():
        raise ValueError(f"{path} is missing: run `reproduce calibrate table` first")
    return json.loads(path.read_text())
