"""MADDPG or MPT-NCE on any PettingZoo ``ParallelEnv``: ``reproduce train --env MODULE:FACTORY``.

    reproduce train --env mpe2.simple_spread_v3:parallel_env --method maddpg --seed 0
    reproduce train --env mpe2.simple_spread_v3:parallel_env --method mptnce --quick \\
        --set env.continuous_actions=true --set env.N=4

``--set env.KEY=VALUE`` are the factory's keyword arguments; every other ``--set`` is a
field of ``EnvRunConfig`` (the learner's PARL settings by default, the protocol's episode
budget, windows, evaluations and checkpoints). The env is wrapped by ``any_env.py``
(which spaces it takes and how).

A run lives in ``<results>/env_runs/<MODULE>.<FACTORY>[@<env kwargs>]/<method>/seed<k>/``
(``env_label``) with the files of a paper run (``store/runfolder.py``; the manifest adds
``env_package``), and is checkpointed, resumed, skipped and refused as ``train.py``'s runs.
Its ``teams`` follow ``store.runfolder.teams_of``, so ``reproduce.analysis`` reads these runs
as the paper's; the env's own teams are its agent-name prefixes (``prefix_of``), one curve
(``curve_members``) and one evaluation mean (``evaluate``) each. REPRODUCIBILITY.md
("Any PettingZoo env") has the rest.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
from dataclasses import field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import StrictBool
from pydantic.dataclasses import dataclass

from agents.config import CONFIG, Count, MADDPGConfig, MPTNCEConfig, PositiveCount

from ..protocol import EPISODES, FINAL_SCENES, METHODS, WINDOW
from ..store.lock import run_lock
from ..store.runfolder import ENV_RUNS, TEAMS, prefix_of, teams_of
from . import tensorboard_log
from .any_env import SPEC, ParallelVectorEnv, load_factory
from .config import Overridable, quick
from .evaluate import EVAL_SEED_OFFSET
from .loop import env_actions
from .train import prepare, provenance, run_loop, seat


@dataclass(frozen=True, config=CONFIG)
class EnvRunConfig(Overridable):
    """Everything that determines one run on a PettingZoo env."""

    experiment: str
    """The env's factory, ``MODULE:FACTORY`` (``--env``)."""
    method: Literal[METHODS] = "mptnce"
    """``maddpg`` (PARL's) or ``mptnce`` (Eq. 7 and Eq. 9 on top of it)."""
    seed: Count = 0
    """Seeds the env's episodes, the replay sampler, the network init and the Gumbel noise."""
    episodes: PositiveCount = EPISODES
    """Training episodes (the protocol's 25,000)."""
    env: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the factory (``--set env.KEY=VALUE``)."""
    max_cycles: PositiveCount | None = None
    """Steps per episode; None: the env's own ``max_cycles`` attribute (MPE's 25)."""
    maddpg: MADDPGConfig = field(default_factory=MADDPGConfig)
    """The learner (PARL's MADDPG settings)."""
    mptnce: MPTNCEConfig = field(default_factory=MPTNCEConfig)
    """Eq. 7 / Eq. 9 coefficients and readings; ignored by ``maddpg``."""
    window: PositiveCount = WINDOW
    """Curves are means over windows of this many episodes (PARL's STAT_RATE)."""
    eval_every: PositiveCount = 5000
    """Episodes between periodic evaluations of the greedy policy."""
    eval_episodes: PositiveCount = 100
    """Episodes of each periodic evaluation."""
    final_scenes: PositiveCount = FINAL_SCENES
    """Episodes of the final evaluation."""
    checkpoint_every: PositiveCount = 5000
    """Episodes between checkpoints (a crash loses at most this much of one run)."""
    quick: StrictBool = False
    """Marks a ``--quick`` smoke configuration: its numbers check the pipeline only."""

    def __post_init__(self) -> None:
        if not SPEC.match(self.experiment):
            raise ValueError(f"--env must look like MODULE:FACTORY, got {self.experiment!r}")

    @property
    def n_worlds(self) -> int:
        return 1

    def hash(self) -> str:
        return self.digest(self.to_dict())

    def run_folder(self, results: Path) -> Path:
        """For ``store.runfolder.run_folder``, which imports nothing of ``reproduce.run``."""
        return run_folder(results, self)


def resolve(spec: str, method: str, seed: int, is_quick: bool, overrides: dict) -> EnvRunConfig:
    """The run's config, shrunk as ``reproduce.run.config.quick`` shrinks the paper's runs."""
    cfg = EnvRunConfig(experiment=spec, method=method, seed=seed)
    if is_quick:
        cfg = quick(cfg)
    return cfg.with_overrides(overrides) if overrides else cfg


def plan(
    spec: str, methods, seeds, is_quick: bool, overrides: dict, build: bool = False
) -> list[EnvRunConfig]:
    """``reproduce all --env`` / ``status --env``: every (method, seed) run of one env, seed
    by seed (as ``reproduce.studies.protocol.plan.protocol`` orders the paper's). The factory is
    imported first (``ValueError`` naming what is wrong); with ``build``, the env is built
    once under the plan's keyword arguments and its spaces checked, so that a bad ``--set
    env.KEY=VALUE`` is refused before any run, not once per run."""
    load_factory(spec)
    runs = [resolve(spec, m, s, is_quick, overrides) for s in seeds for m in methods]
    if build:
        make_env(runs[0]).close()
    return runs


LABEL_MAX = 80
"""The longest readable ``@k=v,...`` suffix of an env folder; longer ones are hashed."""
_KEY = re.compile(r"[A-Za-z_]\w*", re.ASCII)
_BARE = re.compile(r"[A-Za-z_][\w.+-]*", re.ASCII)
_SAFE = re.compile(r"[\w.+=,-]*", re.ASCII)
_JSON_WORDS = ("true", "false", "null", "NaN", "Infinity")


def env_label(kwargs: dict[str, Any]) -> str:
    """The env folder's suffix that says which keyword arguments the factory gets: ``""``
    for none (the folder is ``<MODULE>.<FACTORY>``), else ``@k1=v1,k2=v2`` with the keys
    sorted and the values as JSON, a string bare where it cannot be read as anything else
    (``@N=4,continuous_actions=true,render_mode=rgb_array``). Where that would be longer
    than ``LABEL_MAX`` or hold a character that is not safe in a file name or a shell
    word (lists, dicts, quoted strings), ``@env-<12 hex digits of the arguments' sha256>``
    (each run's ``config.json`` says what they are). Different arguments give different
    suffixes."""
    if not kwargs:
        return ""
    parts = []
    for key in sorted(kwargs):
        value = kwargs[key]
        bare = isinstance(value, str) and _BARE.fullmatch(value) and value not in _JSON_WORDS
        text = value if bare else json.dumps(value, sort_keys=True, separators=(",", ":"))
        parts.append(f"{key}={text}")
    label = ",".join(parts)
    keys_ok = all(_KEY.fullmatch(k) for k in kwargs)
    if keys_ok and len(label) <= LABEL_MAX and _SAFE.fullmatch(label):
        return f"@{label}"
    blob = json.dumps(kwargs, sort_keys=True, default=list).encode()
    return f"@env-{hashlib.sha256(blob).hexdigest()[:12]}"


def env_folder(results: Path, cfg: EnvRunConfig) -> Path:
    """``<results>/env_runs/<MODULE>.<FACTORY><env_label>``: the runs of one env under
    one set of keyword arguments (one figure of ``reproduce env-curves``)."""
    return Path(results) / ENV_RUNS / (cfg.experiment.replace(":", ".") + env_label(cfg.env))


def run_folder(results: Path, cfg: EnvRunConfig) -> Path:
    return env_folder(results, cfg) / cfg.method / f"seed{cfg.seed}"


def make_env(cfg: EnvRunConfig, seed: Any = None) -> ParallelVectorEnv:
    """The training env (``seed`` None: the run's env stream) or an evaluation one."""
    seed = np.random.SeedSequence([cfg.seed, 1]) if seed is None else seed
    return ParallelVectorEnv(cfg.experiment, cfg.env, seed, cfg.max_cycles)


def curve_members(names: list[str]) -> dict[str, np.ndarray]:
    """Agent masks of the curves: ``overall``, the ``teams_of`` teams that have members,
    and one per agent-name prefix (a prefix named like one of those gets ``_agents``)."""
    teams = teams_of(names)
    out = {k: v for k, v in tensorboard_log.d21_members(names, teams, False).items() if v.any()}
    for p in dict.fromkeys(prefix_of(n) for n in names):
        out[p if p not in out else f"{p}_agents"] = np.array([prefix_of(n) == p for n in names])
    return out


def train(
    cfg: EnvRunConfig, results: Path, progress: bool = True, stop_after: int | None = None
) -> Path:
    """Train (or resume, or skip) one run; returns its folder. The env is built, and its
    spaces checked, before anything is written."""
    folder = run_folder(results, cfg)
    if prepare(folder, cfg, create=False) == "finished":
        return folder
    env = make_env(cfg)
    with run_lock(folder):
        status = prepare(folder, cfg)
        if status == "finished":
            return folder
        started = time.time()
        curves = curve_members(env.agent_names)

        def new_prov(device: str) -> dict:
            return {**provenance(device), **_package(cfg)}

        one = seat(cfg, folder, status, env.obs_dims, env.action_dims, env.rng, new_prov)
        run_loop([one], env, results, curves, evaluate, progress, stop_after, started)
    return folder


def _package(cfg: EnvRunConfig) -> dict:
    """The distribution that provides the env's module, and its version (manifest)."""
    from importlib import metadata

    top = cfg.experiment.split(":")[0].split(".")[0]
    dists = metadata.packages_distributions().get(top, [])
    name = dists[0] if dists else top
    try:
        version = metadata.version(name)
    except metadata.PackageNotFoundError:
        version = None
    return {"env_package": {"module": top, "distribution": name, "version": version}}


def evaluate(agent, cfg: EnvRunConfig, episodes: int) -> dict:
    """Mean returns of the greedy policy (PARL's ``predict``: softmax of the logits; a
    Discrete agent takes its argmax) over ``episodes`` fresh episodes."""
    seed = cfg.seed + EVAL_SEED_OFFSET
    env = make_env(cfg, seed=seed)
    returns = np.zeros((episodes, env.n_agents))
    for k in range(episodes):
        obs = env.reset()
        for _ in range(env.max_cycles):
            obs, rew, _, _, _ = env.step(env_actions(env, agent.act(obs, explore=False)))
            returns[k] += rew[0]
    env.close()
    names, teams = env.agent_names, np.array(teams_of(env.agent_names))
    prefixes = np.array([prefix_of(n) for n in names])
    return {
        "scenes": episodes,
        "seed": seed,
        "mean_return": {
            "overall": float(returns.sum(1).mean()),
            **{t: float(returns[:, teams == t].sum(1).mean()) for t in TEAMS if (teams == t).any()},
        },
        "mean_return_by_prefix": {
            str(p): float(returns[:, prefixes == p].sum(1).mean()) for p in dict.fromkeys(prefixes)
        },
    }
