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
from dataclasses import field
from typing import Any, Literal, Self

from pydantic import StrictBool, ValidationError
from pydantic.dataclasses import dataclass

from agents.config import CONFIG, Count, FromDict, MADDPGConfig, MPTNCEConfig, PositiveCount
from paper_env import make_config

from ..protocol import EPISODES, EXPERIMENTS, FINAL_SCENES, METHODS, SCENES, WINDOW

__all__ = ["EXPERIMENTS", "METHODS", "ExperimentConfig", "quick"]


class Overridable(FromDict):
    """What the run configs (``ExperimentConfig``, ``env_run.EnvRunConfig``) do alike: load from
    a dict (``agents.config.FromDict``), copy with overrides, hash."""

    def with_overrides(self, overrides: dict[str, Any]) -> Self:
        """A copy with nested overrides merged in (``{"maddpg": {"batch_size": 64}}``)."""
        return self.from_dict(merge_overrides(dataclasses.asdict(self), overrides))

    @staticmethod
    def digest(data: dict[str, Any]) -> str:
        """The config hash of a config's plain data: 16 hex digits of its sorted JSON."""
        blob = json.dumps(data, sort_keys=True, default=list).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


@dataclass(frozen=True, config=CONFIG)
class ExperimentConfig(Overridable):
    """Everything that determines one training run."""

    experiment: Literal[SCENES] = "prediction"
    """Section 4.2 ``prediction`` or Section 4.3 ``tracking`` (or a benchmark scene:
    ``simple_tag``, ``simple_world_comm``)."""
    method: Literal[METHODS] = "mptnce"
    """``maddpg`` (PARL's) or ``mptnce`` (Eq. 7 and Eq. 9 on top of it)."""
    seed: Count = 0
    """Seeds the env, the replay sampler, the network init and the Gumbel noise."""
    episodes: PositiveCount = EPISODES
    """Training episodes (D5: Table 3's 'maximum training times' 25,000)."""
    n_worlds: PositiveCount = 1
    """Worlds stepped together; 1 is PARL's loop (learn rounds fall on PARL's exact steps)."""
    env: dict[str, Any] = field(default_factory=dict)
    """Overrides of the scene's config (``paper_env.config``; D6, D7, D16-D20)."""
    maddpg: MADDPGConfig = field(default_factory=MADDPGConfig)
    """The learner (D1-D4, D8, D13-D15)."""
    mptnce: MPTNCEConfig = field(default_factory=MPTNCEConfig)
    """Eq. 7 / Eq. 9 coefficients and readings (D9-D11); ignored by ``maddpg``."""
    window: PositiveCount = WINDOW
    """D21: curves are means over windows of this many episodes (PARL's STAT_RATE)."""
    eval_every: PositiveCount = 5000
    """Episodes between periodic evaluations of the greedy policy."""
    eval_episodes: PositiveCount = 100
    """Episodes of each periodic evaluation."""
    final_scenes: PositiveCount = FINAL_SCENES
    """D24: scenes of the final prediction-rate / tracking evaluation."""
    checkpoint_every: PositiveCount = 5000
    """Episodes between checkpoints (a crash loses at most this much of one run)."""
    quick: StrictBool = False
    """Marks a ``--quick`` smoke configuration: its numbers check the pipeline only."""

    def __post_init__(self) -> None:
        if self.episodes % self.n_worlds:
            raise ValueError(
                f"episodes ({self.episodes}) must be a multiple of n_worlds ({self.n_worlds})"
            )
        try:  # validates the overrides now, not mid-run
            make_config(self.experiment, self.env)
        except ValidationError as err:
            raise ValueError("; ".join(_clauses(err, "env."))) from None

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
        return self.digest(d)


def explain(err: BaseException) -> str:
    """A rejected config in one line, one clause per problem, each naming the field, what
    it allows and the value given (pydantic's own report spans lines and links)."""
    if not isinstance(err, ValidationError):
        return str(err)
    return f"invalid {err.title}: " + "; ".join(_clauses(err))


def _clauses(err: ValidationError, prefix: str = "") -> list[str]:
    out = []
    for e in err.errors(include_url=False):
        where = prefix + ".".join(str(part) for part in e["loc"])
        if e["type"] == "unexpected_keyword_argument":
            allowed = _fields_beside(err.title, e["loc"])
            out.append(f"unknown field {where!r}; allowed: {allowed}")
        elif e["type"] == "value_error":
            out.append(str(e["ctx"]["error"]))
        else:
            said = f"{e['msg'][0].lower()}{e['msg'][1:]}, got {e['input']!r}"
            out.append(f"{where}: {said}" if where else said)
    return out


def _fields_beside(title: str, loc: tuple) -> list[str] | str:
    """The fields of the config that ``loc``'s last part was given to, found from the
    rejected class's name (pydantic's error title) down the nested configs."""
    from paper_env.config import CONFIGS

    roots = (ExperimentConfig, MADDPGConfig, MPTNCEConfig, *CONFIGS.values())
    cls = {c.__name__: c for c in roots}.get(title)
    for part in loc[:-1]:
        info = getattr(cls, "__pydantic_fields__", {}).get(part)
        cls = info.annotation if info is not None else None
    if not dataclasses.is_dataclass(cls):
        return "see reproduce config --describe"
    return sorted(f.name for f in dataclasses.fields(cls))


def merge_overrides(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k != "env":
            out[k] = merge_overrides(out[k], v)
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
