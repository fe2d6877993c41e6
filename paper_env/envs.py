"""Constructors in PettingZoo's style: ``prediction_v0.parallel_env(...)`` and friends."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from .parallel import SceneParallelEnv

SCENARIOS = ("prediction", "tracking", "simple_tag", "simple_world_comm")


def parallel_env(
    scenario: str = "prediction", render_mode: str | None = None, **overrides: Any
) -> SceneParallelEnv:
    """A PettingZoo ``ParallelEnv`` of ``scenario``; keyword arguments override config fields
    (``parallel_env("tracking", mutation={"growth": 3.0}, arena="open")``)."""
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
    return SceneParallelEnv(scenario, render_mode=render_mode, config=overrides or None)


def _module(name: str) -> SimpleNamespace:
    def make(render_mode: str | None = None, **overrides: Any) -> SceneParallelEnv:
        return parallel_env(name, render_mode=render_mode, **overrides)

    return SimpleNamespace(parallel_env=make)


prediction_v0 = _module("prediction")
tracking_v0 = _module("tracking")
simple_tag_v0 = _module("simple_tag")
simple_world_comm_v0 = _module("simple_world_comm")
