"""The protocol's runs: one config per (experiment, method, seed), seed-major."""

from __future__ import annotations

from ...run.config import ExperimentConfig, quick


def resolve(experiment: str, method: str, seed: int, is_quick: bool, overrides: dict):
    cfg = ExperimentConfig(experiment=experiment, method=method, seed=seed)
    if is_quick:
        cfg = quick(cfg)
    return cfg.with_overrides(overrides) if overrides else cfg


def protocol(experiments, methods, seeds, is_quick: bool, overrides: dict) -> list:
    """Every run of the protocol, seed by seed: each seed's MADDPG/MPT-NCE pair of every
    experiment finishes before the next seed starts, so an unfinished protocol still
    covers both experiments with the same seeds."""
    return [
        resolve(e, m, s, is_quick, overrides) for s in seeds for e in experiments for m in methods
    ]
