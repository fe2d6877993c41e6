"""Learners of the MPT-NCE reproduction: PARL-faithful MADDPG and MPT-NCE in torch,
batched across agents.

PARL's split: ``model`` (networks), one algorithm per file (update math on tensors:
``maddpg`` and ``mptnce``), ``agent`` (acting, replay memory, learn cadence, checkpoints).
The package knows only observation and action sizes; it imports nothing from
``paper_env``.
"""

import importlib

_WHERE = {
    "MultiAgent": "agent", "resolve_device": "agent",
    "Batch": "batch", "Noise": "batch", "draw_uniform": "batch", "gumbel_softmax": "batch",
    "MADDPGConfig": "config", "MPTNCEConfig": "config", "OptimConfig": "config",
    "AgentLayout": "layout",
    "MADDPG": "maddpg", "LearnContext": "maddpg", "LearnStats": "maddpg",
    "MAModel": "model", "StackedMLP": "model", "soft_update": "model",
    "MPTNCE": "mptnce",
    "StackedAdam": "optim", "clip_grads_": "optim",
    "JointReplay": "replay",
}  # fmt: skip
"""Each public name's module: loaded on first use (PEP 562), so that ``agents.config``
(what the analysis reads) is importable without torch."""


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(f"agents.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


__all__ = [
    "MADDPG",
    "MPTNCE",
    "AgentLayout",
    "Batch",
    "JointReplay",
    "LearnContext",
    "LearnStats",
    "MADDPGConfig",
    "MAModel",
    "MPTNCEConfig",
    "MultiAgent",
    "Noise",
    "OptimConfig",
    "StackedAdam",
    "StackedMLP",
    "clip_grads_",
    "draw_uniform",
    "gumbel_softmax",
    "resolve_device",
    "soft_update",
]
