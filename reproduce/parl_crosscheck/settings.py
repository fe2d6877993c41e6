"""The PARL driver's settings: one plain dict per run, its hash, and its run folder.

Imports neither torch nor paddle, so the launcher (main venv) and the driver (``.parl-venv``)
share it. The learner's keys carry the names of our ``maddpg`` config (``agents/config.py``)
so one ``--set maddpg.learn_start=...`` means the same thing to both trainers.

``checkpoint_every`` (the driver's cadence of ``resume.npz``) is in the resolved settings,
their ``config.json`` and their hash only where it is not its default (5,000, as our torch
runs): the runs started before it existed keep their config and hash.
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

from ..overrides import parse_set  # noqa: F401  (the launcher and driver use settings.parse_set)
from ..store.runfolder import folder_state, other_config

METHOD = "parl_maddpg"
EXPERIMENT = "simple_tag"
FOLDER_METHOD = "parl"
ENV: dict[str, Any] = {"physics": {"integrator": "farama"}}
"""The benchmark's env overrides (``reproduce/studies/benchmark/plan.py`` ``ENV``): mpe2-exact."""

DEFAULTS: dict[str, Any] = {
    "method": METHOD,
    "experiment": EXPERIMENT,
    "seed": 0,
    "episodes": 25000,
    "window": 1000,
    "checkpoint_every": 5000,  # episodes; dropped from the resolved settings at this value
    "env": {},
    "maddpg": {
        # examples/MADDPG/train.py (PARL 2.2.1) and parl.algorithms.MADDPG's arguments
        "gamma": 0.95,
        "tau": 0.01,
        "optim": {"actor_lr": 0.01, "critic_lr": 0.01},
        # examples/MADDPG/simple_agent.py: memory 1e5 per agent, batch 1024,
        # learn every 100 calls once the memory holds > 25 x batch (min_memory_size)
        "batch_size": 1024,
        "buffer_size": 100000,
        "learn_every": 100,
        "learn_start": 25600,
        "hidden": 64,
        # D15, our default: truncation at step 25 is stored with done = 0
        "truncation_as_done": False,
        # fixed (not overridable): what the driver does, recorded for the reader
        "update_order": "sequential",
        "target_action": "sample",
        "independent_indices": True,
    },
}
FIXED = {"method", "experiment", "seed"}
FIXED_MADDPG = {"update_order", "target_action", "independent_indices"}


def _merge(base: dict, over: dict, where: str = "") -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        name = where + k
        if where == "" and k == "env":
            if not isinstance(v, dict):
                raise ValueError(f"env overrides must be a mapping, got {v!r}")
            out["env"] = {**out["env"], **v}  # shallow, as our ExperimentConfig merges env
        elif k not in out:
            raise ValueError(f"unknown setting {name!r}; allowed: {sorted(out)}")
        elif isinstance(out[k], dict):
            if not isinstance(v, dict):
                raise ValueError(f"{name} is a group of settings, got {v!r}")
            out[k] = _merge(out[k], v, name + ".")
        elif type(v) is not type(out[k]) and not (isinstance(out[k], float) and type(v) is int):
            raise ValueError(f"{name} must be {type(out[k]).__name__}, got {v!r}")
        else:
            out[k] = float(v) if isinstance(out[k], float) else v
    return out


def resolve(seed: int, overrides: dict | None = None) -> dict:
    """The run's resolved settings (the env as the scene's full config) with its hash."""
    from paper_env import make_config

    overrides = dict(overrides or {})
    taken = sorted(set(overrides) & FIXED) + sorted(set(overrides.get("maddpg", {})) & FIXED_MADDPG)
    if taken:
        raise ValueError(f"settings {taken} are fixed by the driver")
    cfg = _merge(DEFAULTS, overrides)
    cfg["seed"] = int(seed)
    for key in ("episodes", "window", "checkpoint_every"):
        if not isinstance(cfg[key], int) or cfg[key] < 1:
            raise ValueError(f"{key} must be a positive integer, got {cfg[key]!r}")
    m = cfg["maddpg"]
    for key in ("batch_size", "buffer_size", "learn_every", "hidden"):
        if not isinstance(m[key], int) or m[key] < 1:
            raise ValueError(f"maddpg.{key} must be a positive integer, got {m[key]!r}")
    cfg["env"] = make_config(EXPERIMENT, {**ENV, **cfg["env"]}).to_dict()
    if not cfg["env"]["continuous_actions"]:
        raise ValueError("the driver executes the Gumbel-softmax vector: continuous_actions true")
    if cfg["checkpoint_every"] == DEFAULTS["checkpoint_every"]:
        del cfg["checkpoint_every"]  # the config (and hash) of the runs from before it
    cfg["config_hash"] = config_hash(cfg)
    return cfg


def checkpoint_every(cfg: dict) -> int:
    """The run's checkpoint cadence in episodes (absent from a config at its default)."""
    return int(cfg.get("checkpoint_every", DEFAULTS["checkpoint_every"]))


def env_seed(seed: int):
    """The env's seed, as ``reproduce/run/train.py`` seeds its env's RNG: both trainers see
    the same scenes."""
    import numpy as np

    return np.random.SeedSequence([int(seed), 1])


def config_hash(cfg: dict) -> str:
    """The first 16 hex digits of the settings' SHA-256, without ``config_hash`` and
    without ``checkpoint_every`` at its default."""
    default = DEFAULTS["checkpoint_every"]
    d = {
        k: v
        for k, v in cfg.items()
        if k != "config_hash" and not (k == "checkpoint_every" and v == default)
    }
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def root(results: Path) -> Path:
    return Path(results) / "parl_crosscheck"


def run_folder(results: Path, seed: int) -> Path:
    return root(results) / "runs" / EXPERIMENT / FOLDER_METHOD / f"seed{seed}"


def read_state(folder: Path, cfg: dict) -> str:
    """``finished``, ``unfinished`` (a config, no finished manifest: the driver resumes it
    from its ``resume.npz``, or restarts it from scratch where it has none), ``missing``;
    raises ``ValueError`` if the folder holds another config's run."""
    state = folder_state(folder, cfg["config_hash"])
    if state == "other":
        raise ValueError(other_config(folder, cfg["config_hash"]))
    return state if state in ("missing", "finished") else "unfinished"
