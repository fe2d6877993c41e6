"""The on-disk format of one training run, and reading it back.

``results/runs/<experiment>/<method>/seed<k>/`` holds:

- ``config.json``   the resolved config (and its hash, ``config_hash``)
- ``manifest.json`` commit, dirty flag, command, versions, hardware, wall time, seed, status
- ``returns.npz``   ``returns`` float32 ``[episodes, agents]`` (per-episode, per-agent sums of
  rewards), ``agent_names``, ``teams`` (``detection`` / ``interference`` per agent)
- ``learn.npz``     one row per learn round: episode, critic_loss, actor_loss, q_mean, ...,
  then the same per team (``q_mean_detection`` ...; runs before that have six columns)
- ``eval.json``     periodic and final evaluation (prediction rate, tracking metrics)
- ``policy_{mid,final}.pt`` the actors' weights at mid-training and at the end (small; for
  rendering and evaluation; the initial weights follow from the seed)
- ``checkpoint_final.pt`` the final learner (weights, targets, optimizers) without replay
- ``resume.pt``     everything needed to resume (while running; removed when finished)

Every file is written atomically (``atomic.py``): the ``.pt`` files by
``reproduce/run/checkpoint.py`` (torch), ``returns.npz`` here, the rest by
``reproduce/run/train.py``; everything here is torch-free.
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_save_npz, read_json

TEAMS = ("detection", "interference")


CHASERS = ("detector", "adversary", "leadadversary")
"""Agents of the team rewarded for contact: the paper's detectors, MPE's adversaries."""


ENV_RUNS = "env_runs"
"""Where ``train --env`` runs live in a results folder (one folder per env and its keyword
arguments, ``reproduce.run.env_run.env_folder``)."""


def prefix_of(name: str) -> str:
    """An agent's team in an ``--env`` run: its name without a trailing ``_<k>``."""
    return re.sub(r"_\d+$", "", name)


def teams_of(names: list[str]) -> list[str]:
    """``detection`` for the chasing team (detectors; in MPE's scenes the adversaries),
    ``interference`` for the chased one (interference agents; MPE's good agents)."""
    return ["detection" if n.startswith(CHASERS) else "interference" for n in names]


@dataclass
class RunLog:
    """What the metrics need of one run."""

    experiment: str
    method: str
    seed: int
    agent_names: list[str]
    teams: list[str]
    returns: np.ndarray
    """``[episodes, agents]`` float32."""
    evaluation: dict[str, Any] = field(default_factory=dict)
    folder: Path | None = None

    def team_mask(self, team: str) -> np.ndarray:
        if team not in TEAMS:
            raise ValueError(f"team must be one of {TEAMS}, got {team!r}")
        return np.array([t == team for t in self.teams])


def save_returns(
    folder: Path, returns: np.ndarray, agent_names: list[str], teams: list[str]
) -> None:
    if returns.ndim != 2 or returns.shape[1] != len(agent_names) or len(teams) != len(agent_names):
        raise ValueError(
            f"returns must be [episodes, {len(agent_names)}], got {returns.shape}; "
            f"teams {len(teams)} for {len(agent_names)} agents"
        )
    bad = sorted(set(teams) - set(TEAMS))
    if bad:
        raise ValueError(f"teams must be among {TEAMS}, got {bad}")
    atomic_save_npz(
        Path(folder) / "returns.npz",
        returns=np.asarray(returns, dtype=np.float32),
        agent_names=np.array(agent_names),
        teams=np.array(teams),
    )


def load_run(folder: Path) -> RunLog:
    """A finished or partial run; raises ``ValueError`` naming the file if one is corrupted
    or disagrees with the run's config or manifest (episode count, NaN returns)."""
    folder = Path(folder)
    cfg_path = folder / "config.json"
    cfg = read_json(cfg_path)
    missing = [
        k for k in ("experiment", "method", "seed") if not isinstance(cfg, dict) or k not in cfg
    ]
    if missing:
        raise ValueError(f"corrupted run file {cfg_path}: missing field(s) {missing}")
    path = folder / "returns.npz"
    returns, names, teams = _arrays(path, "returns", "agent_names", "teams")
    names, teams = [str(n) for n in names], [str(t) for t in teams]
    if returns.ndim != 2 or returns.shape[1] != len(names) or not np.isfinite(returns).all():
        raise ValueError(
            f"corrupted run file {path}: returns must be finite [episodes, {len(names)}], "
            f"got shape {returns.shape} with {int((~np.isfinite(returns)).sum())} non-finite"
        )
    manifest = folder / "manifest.json"
    if manifest.exists():
        m = read_json(manifest)
        expected = m.get("episodes", cfg.get("episodes"))
        if m.get("status") == "finished" and expected is not None and returns.shape[0] != expected:
            raise ValueError(
                f"corrupted run file {path}: {returns.shape[0]} episodes, but {manifest} marks "
                f"the run finished after {expected}"
            )
    evaluation = read_json(folder / "eval.json") if (folder / "eval.json").exists() else {}
    return RunLog(
        experiment=cfg["experiment"],
        method=cfg["method"],
        seed=int(cfg["seed"]),
        agent_names=names,
        teams=teams,
        returns=returns,
        evaluation=evaluation,
        folder=folder,
    )


def read_config(folder: Path) -> dict:
    """A run's ``config.json`` (its resolved config and ``config_hash``)."""
    return read_json(Path(folder) / "config.json")


def read_manifest(folder: Path) -> dict:
    """A run's ``manifest.json`` (provenance, wall time, status)."""
    return read_json(Path(folder) / "manifest.json")


def run_folder(results: Path, cfg) -> Path:
    """Where the run of ``cfg`` lives: ``<results>/runs/<experiment>/<method>/seed<k>``, or
    the folder an ``--env`` run's config names (``EnvRunConfig.run_folder``)."""
    if hasattr(cfg, "run_folder"):
        return cfg.run_folder(results)
    return Path(results) / "runs" / cfg.experiment / cfg.method / f"seed{cfg.seed}"


def is_finished(folder: Path) -> bool:
    m = Path(folder) / "manifest.json"
    return m.exists() and read_manifest(folder).get("status") == "finished"


def folder_state(folder: Path, config_hash: str) -> str:
    """What a run folder holds for the config hashing to ``config_hash``: ``missing`` (no
    ``config.json``), ``other`` (another config's run, ``other_config`` says which),
    ``finished``, ``resume`` (an unfinished run with its ``resume.pt``) or ``new`` (set up,
    nothing to resume)."""
    folder = Path(folder)
    if not (folder / "config.json").exists():
        return "missing"
    if read_config(folder).get("config_hash") != config_hash:
        return "other"
    if is_finished(folder):
        return "finished"
    return "resume" if (folder / "resume.pt").exists() else "new"


def other_config(folder: Path, config_hash: str) -> str:
    """Why a folder whose ``folder_state`` is ``other`` is refused to the config hashing to
    ``config_hash``."""
    stored = read_config(folder).get("config_hash")
    return (f"{folder} holds a run with config {stored}, not {config_hash}; move it away or "
            "choose another --results folder (finished runs are never overwritten)")  # fmt: skip


def finished_run(folder: Path, config_hash: str) -> RunLog | None:
    """The run in ``folder`` if it finished under the config that hashes to
    ``config_hash``; ``None`` if it is unfinished or holds another config's run."""
    folder = Path(folder)
    if is_finished(folder) and read_config(folder).get("config_hash") == config_hash:
        return load_run(folder)
    return None


def finished_by_hash(
    root: Path, skip: Path | None = None, skip_reruns: bool = False
) -> dict[str, Path]:
    """Every finished run folder under ``root`` by its config hash (the first in path
    order), leaving out those under ``skip`` and, with ``skip_reruns``, those under a
    ``reruns/`` folder of ``root`` (retrained copies of committed runs, sharing their
    configs). What the rerun comparison pairs and the cost estimate times."""
    root = Path(root)
    skip = Path(skip).resolve() if skip is not None else None
    out: dict[str, Path] = {}
    for m in sorted(root.rglob("manifest.json")):
        folder = m.parent
        if not (folder / "config.json").exists() or not is_finished(folder):
            continue
        if skip is not None and folder.resolve().is_relative_to(skip):
            continue
        if skip_reruns and "reruns" in folder.relative_to(root).parts:
            continue
        h = read_config(folder).get("config_hash")
        if h:
            out.setdefault(h, folder)
    return out


def finished_runs(root: Path) -> list[RunLog]:
    """Every finished run under ``root`` (``runs/<experiment>/<method>/seed<k>``), sorted."""
    manifests = sorted(Path(root).glob("*/*/seed*/manifest.json"))
    return [load_run(m.parent) for m in manifests if is_finished(m.parent)]


def load_learn(folder: Path) -> dict[str, np.ndarray]:
    """``learn.npz`` as column -> ``[rounds]`` float64. Runs trained before the per-team
    columns (``q_mean_detection`` ...) existed have only the all-agent ones."""
    path = Path(folder) / "learn.npz"
    columns, rows = _arrays(path, "columns", "rows")
    columns = [str(c) for c in columns]
    if rows.ndim != 2 or rows.shape[1] != len(columns):
        raise ValueError(f"corrupted run file {path}: rows {rows.shape} for {len(columns)} columns")
    return {c: rows[:, i] for i, c in enumerate(columns)}


def _arrays(path: Path, *keys: str) -> list[np.ndarray]:
    try:
        with np.load(path) as z:
            return [z[k] for k in keys]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise ValueError(f"corrupted run file {path}: {err}") from err
