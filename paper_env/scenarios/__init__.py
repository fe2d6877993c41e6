"""Scenes on the batched core: the paper's two, and MPE's simple_tag and simple_world_comm."""

from __future__ import annotations

from ..config import SceneConfig, SimpleTagConfig, WorldCommConfig
from .base import Scenario
from .mpe_standard import SimpleTag, WorldComm
from .paper import PaperScene


def build_scenario(config) -> Scenario:
    """The scene a config describes."""
    if isinstance(config, SceneConfig):
        return PaperScene(config)
    if isinstance(config, SimpleTagConfig):
        return SimpleTag(config)
    if isinstance(config, WorldCommConfig):
        return WorldComm(config)
    raise ValueError(f"no scenario for config of type {type(config).__name__}")


__all__ = ["Scenario", "PaperScene", "SimpleTag", "WorldComm", "build_scenario"]
