"""One typed config per run: the experiment (prediction or tracking), the method, the seed,
and every knob of the environment and the learner, with Table 3 and the readings of
REPRODUCIBILITY.md as defaults. The resolved config is saved with every run and hashed, so
the same config never trains twice and a changed config never overwrites a finished run
silently.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from agents.config import MADDPGConfig, MPTNCEConfig
from paper_env import make_config

from ..protocol import EPISODES, EXPERIMENTS, FINAL_SCENES, METHODS, SCENES, WINDOW

__all__ = ["EXPERIMENTS", "METHODS", "ExperimentConfig", "quick"]


def _int(name: str, value: Any, lo: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything that determines one training run."""

    experiment: str = "prediction"
    """Section 4.2 ``prediction`` or Section 4.3 ``tracking`` (or a benchmark scene:
    ``simple_tag``, ``simple_world_comm``)."""
    method: str = "mptnce"
    """``maddpg`` (PARL's) or ``mptnce`` (Eq. 7 and Eq. 9 on top of it)."""
    seed: int = 0
    """Seeds the env, the replay sampler, the network init and the Gumbel noise."""
    episodes: int = EPISODES
    """Training episodes (D5: Table 3's 'maximum training times' 25,000)."""
    n_worlds: int = 1
    """Worlds stepped together; 1 is PARL's loop (learn rounds fall on PARL's exact steps)."""
    env: dict[str, Any] = field(default_factory=dict)
    """Overrides of the scene's config (``paper_env.config``; D6, D7, D16-D20)."""
    maddpg: MADDPGConfig = field(default_factory=MADDPGConfig)
    """The learner (D1-D4, D8, D13-D15)."""
    mptnce: MPTNCEConfig = field(default_factory=MPTNCEConfig)
    """Eq. 7 / Eq. 9 coefficients and readings (D9-D11); ignored by ``maddpg``."""
    window: int = WINDOW
    """D21: curves are means over windows of this many episodes (PARL's STAT_RATE)."""
    eval_every: int = 5000
    """Episodes between periodic evaluations of the greedy policy."""
    eval_episodes: int = 100
    """Episodes of each periodic evaluation."""
    final_scenes: int = FINAL_SCENES
    """D24: scenes of the final prediction-rate / tracking evaluation."""
    checkpoint_every: int = 5000
    """Episodes between checkpoints (a crash loses at most this much of one run)."""
    quick: bool = False
    """Marks a ``--quick`` smoke configuration: its numbers check the pipeline only."""

    def __post_init__(self) -> None:
        if self.experiment not in SCENES:
            raise ValueError(f"experiment must be one of {SCENES}, got {self.experiment!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        _int("seed", self.seed, 0)
        _int("episodes", self.episodes, 1)
        _int("n_worlds", self.n_worlds, 1)
        if self.episodes % self.n_worlds:
            raise ValueError(
                f"episodes ({self.episodes}) must be a multiple of n_worlds ({self.n_worlds})"
            )
        for name in ("window", "eval_every", "eval_episodes", "final_scenes", "checkpoint_every"):
            _int(name, getattr(self, name), 1)
        if not isinstance(self.quick, bool):
            raise ValueError(f"quick must be a bool, got {self.quick!r}")
        if not isinstance(self.env, dict):
            raise ValueError(
                f"env must be a dict of scene overrides, got {type(self.env).__name__}"
            )
        make_config(self.experiment, self.env)  # validates the overrides now, not mid-run
        if not isinstance(self.maddpg, MADDPGConfig):
            raise ValueError("maddpg must be a MADDPGConfig")
        if not isinstance(self.mptnce, MPTNCEConfig):
            raise ValueError("mptnce must be an MPTNCEConfig")

    # ------------------------------------------------------------------------------
    def scene_config(self):
        return make_config(self.experiment, self.env)

    def to_dict(self) -> dict[str, Any]:
        """The resolved config: the scene's full config, not just the overrides."""
        d = dataclasses.asdict(self)
        d["env"] = self.scene_config().to_dict()
        return d

    def hash(self) -> str:
        """Over the resolved config, leaving out scene fields added since runs were first
        committed while they hold their defaults: a run of the default reading keeps the
        hash it was trained under, and any other value of such a field changes it."""
        d = self.to_dict()
        added = getattr(self.scene_config(), "added_defaults", {})
        d["env"] = {k: v for k, v in d["env"].items() if k not in added or added[k] != v}
        blob = json.dumps(d, sort_keys=True, default=list).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentConfig:
        if not isinstance(data, dict):
            raise ValueError(f"ExperimentConfig expects a mapping, got {type(data).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown config field(s) {unknown}; allowed: {sorted(names)}")
        kw = dict(data)
        if isinstance(kw.get("maddpg"), dict):
            kw["maddpg"] = MADDPGConfig.from_dict(kw["maddpg"])
        if isinstance(kw.get("mptnce"), dict):
            kw["mptnce"] = MPTNCEConfig.from_dict(kw["mptnce"])
        return cls(**kw)

    def with_overrides(self, overrides: dict[str, Any]) -> ExperimentConfig:
        """A copy with nested overrides merged in (``{"maddpg": {"batch_size": 64}}``)."""
        base = dataclasses.asdict(self)
        return ExperimentConfig.from_dict(_merge(base, overrides))


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k != "env":
            out[k] = _merge(out[k], v)
        elif k == "env" and isinstance(v, dict):
            out[k] = {**out.get(k, {}), **v}
        else:
            out[k] = v
    return out


def quick(config: ExperimentConfig) -> ExperimentConfig:
    """``--quick``: the same pipeline shrunk to a minutes-long check (not a result)."""
    return config.with_overrides(
        {
            "quick": True,
            "episodes": 48,
            "window": 8,
            "eval_every": 24,
            "eval_episodes": 4,
            "final_scenes": 20,
            "checkpoint_every": 16,
            "maddpg": {
                "batch_size": 32,
                "buffer_size": 2000,
                "learn_start": 256,
                "learn_every": 25,
            },
        }
    )
