"""Learners of the MPT-NCE reproduction: PARL-faithful MADDPG and MPT-NCE in torch,
batched across agents.

PARL's split: ``model`` (networks), one algorithm per file (update math on tensors:
``maddpg`` and ``mptnce``), ``agent`` (acting, replay memory, learn cadence, checkpoints).
The package knows only observation and action sizes; it imports nothing from
``paper_env``.
"""

from agents.agent import MultiAgent, resolve_device
from agents.batch import Batch, Noise, draw_uniform, gumbel_softmax
from agents.config import MADDPGConfig, MPTNCEConfig, OptimConfig
from agents.layout import AgentLayout
from agents.maddpg import MADDPG, LearnContext, LearnStats
from agents.model import MAModel, StackedMLP, soft_update
from agents.mptnce import MPTNCE
from agents.optim import StackedAdam, clip_grads_
from agents.replay import JointReplay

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
