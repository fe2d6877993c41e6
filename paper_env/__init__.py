"""PettingZoo environments of the MPT-NCE paper on a batched, MPE-faithful particle world."""

from .config import (
    MutationConfig,
    PhysicsConfig,
    PredictionConfig,
    SimpleTagConfig,
    TrackingConfig,
    WorldCommConfig,
    make_config,
)
from .core import WorldState
from .envs import (
    SCENARIOS,
    parallel_env,
    prediction_v0,
    simple_tag_v0,
    simple_world_comm_v0,
    tracking_v0,
)
from .parallel import SceneParallelEnv
from .vector import VectorEnv

__all__ = [
    "SCENARIOS",
    "SceneParallelEnv",
    "parallel_env",
    "prediction_v0",
    "simple_tag_v0",
    "simple_world_comm_v0",
    "tracking_v0",
    "MutationConfig",
    "PhysicsConfig",
    "PredictionConfig",
    "SimpleTagConfig",
    "TrackingConfig",
    "VectorEnv",
    "WorldCommConfig",
    "WorldState",
    "make_config",
]
