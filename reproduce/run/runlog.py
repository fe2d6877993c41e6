"""The on-disk format of one training run, and atomic writes.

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

Every file is written to a temporary name and renamed, so a crash leaves either the old
or the new file, never half of one.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

TEAMS = ("detection", "interference")


CHASERS = ("detector", "adversary", "leadadversary")
"""Agents of the team rewarded for contact: the paper's detectors, MPE's adversaries."""


def teams_of(names: list[str]) -> list[str]:
    """``detection`` for the chasing team (detectors; in MPE's scenes the adversaries),
    ``interference`` for the chased one (interference agents; MPE's good agents)."""
    return ["detection" if n.startswith(CHASERS) else "interference" for n in names]


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes files private; results are for reading
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def atomic_save_npz(path: Path, **arrays: np.ndarray) -> None:
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def read_json(path: Path) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"corrupted run file {path}: {err}") from err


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
    try:
        with np.load(path) as z:
            returns, names, teams = (
                z["returns"],
                [str(n) for n in z["agent_names"]],
                [str(t) for t in z["teams"]],
            )
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise ValueError(f"corrupted run file {path}: {err}") from err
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


def is_finished(folder: Path) -> bool:
    m = Path(folder) / "manifest.json"
    return m.exists() and read_json(m).get("status") == "finished"


def finished_run(folder: Path, config_hash: str) -> RunLog | None:
    """The run in ``folder`` if it finished under the config that hashes to
    ``config_hash``; ``None`` if it is unfinished or holds another config's run."""
    folder = Path(folder)
    if is_finished(folder) and read_json(folder / "config.json").get("config_hash") == (
        config_hash
    ):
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
        h = read_json(folder / "config.json").get("config_hash")
        if h:
            out.setdefault(h, folder)
    return out


def finished_runs(root: Path) -> list[RunLog]:
    """Every finished run under ``root`` (``runs/<experiment>/<method>/seed<k>``), sorted."""
    out = []
    for m in sorted(Path(root).glob("*/*/seed*/manifest.json")):
        if is_finished(m.parent):
            out.append(load_run(m.parent))
    return out


def load_learn(folder: Path) -> dict[str, np.ndarray]:
    """``learn.npz`` as column -> ``[rounds]`` float64. Runs trained before the per-team
    columns (``q_mean_detection`` ...) existed have only the all-agent ones."""
    path = Path(folder) / "learn.npz"
    try:
        with np.load(path) as z:
            columns, rows = [str(c) for c in z["columns"]], z["rows"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise ValueError(f"corrupted run file {path}: {err}") from err
    if rows.ndim != 2 or rows.shape[1] != len(columns):
        raise ValueError(f"corrupted run file {path}: rows {rows.shape} for {len(columns)} columns")
    return {c: rows[:, i] for i, c in enumerate(columns)}


class RunBusy(RuntimeError):
    """Another process holds the run folder's lock: it is training that run now."""


@contextlib.contextmanager
def run_lock(folder: Path):
    """An exclusive lock on a run folder (``.lock``, holding the owner's host and pid) for
    as long as one process trains it: two drivers on one results folder never train the
    same run at once. ``flock`` is released by the kernel when its process dies, so a
    killed run is free to be resumed. (On NFS, flock works only where the server supports
    it; use one driver per results folder there.)"""
    import fcntl
    import socket

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 200, 0).decode(errors="replace").strip() or "unknown"
            raise RunBusy(f"{folder} is being trained by another process ({owner})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{socket.gethostname()} pid {os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


class RunFolderGone(RuntimeError):
    """The run's folder (its ``config.json``) went away while the run trained."""


def require_folder(folder: Path) -> None:
    """Before a run writes: its folder still holds its ``config.json``. A folder deleted
    while its run trains is not silently recreated without its config (the atomic writer
    makes missing parents); the run stops, and nothing more of it is written."""
    if not (Path(folder) / "config.json").exists():
        raise RunFolderGone(
            f"{folder}: the run folder (its config.json) was deleted or moved while the run "
            "trained; nothing more of this run is written. Run the command again to train "
            "it from its first episode"
        )


def load_checkpoint(path: Path, device="cpu") -> dict:
    """A ``resume.pt`` as data only: ``torch.load(weights_only=True)`` admits tensors and
    plain values (dicts, lists, numbers, strings), never an object whose unpickling runs
    code, so a results folder shared by a cluster or downloaded cannot run code on the
    machine that resumes from it. A file that needs more (one written before checkpoints
    held only data, or by someone else) is refused with its path and the reason."""
    import pickle

    import torch

    try:
        ck = torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as err:
        lines = [t.strip() for t in str(err).splitlines() if t.strip()]
        why = [t for t in lines if "GLOBAL" in t] or lines[-1:]  # what it would import
        reason = why[0].split("error: ", 1)[-1].split(". Please use")[0][:300] if why else ""
        reason = reason.rstrip(".") or type(err).__name__
        raise ValueError(
            f"{path}: not a data-only checkpoint of this version, so it is not loaded "
            f"(loading it could run code); reason: {reason}. Delete it to restart the run "
            "from its first episode, or resume it with the version that wrote it if you "
            "trust its source"
        ) from err
    except (RuntimeError, EOFError, AttributeError, OSError) as err:
        raise ValueError(
            f"{path}: damaged or truncated checkpoint ({type(err).__name__}: "
            f"{str(err).strip()[:200]}); delete it to restart the run from its first episode"
        ) from err
    if not isinstance(ck, dict) or "agent" not in ck:
        raise ValueError(f"{path}: not a resume checkpoint (no learner state); delete it to "
                         "restart the run")  # fmt: skip
    return ck


@dataclass
class RunState:
    """Everything of an unfinished run besides the learner and the env's RNG: what
    ``resume.pt`` holds (with those two) and what ``train`` writes at the end."""

    returns: list = field(default_factory=list)
    """Per-episode, per-agent returns so far (rows of ``[agents]``)."""
    learn: list = field(default_factory=list)
    """One row of ``train.LEARN_COLUMNS`` per learn round."""
    evals: list = field(default_factory=list)
    """The periodic evaluations so far."""
    episode: int = 0
    wall_s: float = 0.0
    """Wall time of the sittings so far, each up to its last checkpoint."""
    provenance: dict = field(default_factory=dict)
    """The code, versions and hardware of the process that started the run."""
    resumes: int = 0
    """Sittings after the first."""

    def checkpoint(self, folder: Path, agent, env) -> None:
        """``resume.pt``: this state, the learner (with its replay) and the env's RNG."""
        import io

        import torch

        require_folder(folder)

        buf = io.BytesIO()
        torch.save(
            {
                "provenance": json.loads(json.dumps(self.provenance)),  # plain str, not
                # torch's TorchVersion (a str subclass weights_only=True would refuse)
                "agent": agent.state_dict(),
                "env_rng": env.rng.bit_generator.state,
                # a tensor, not an ndarray: resume.pt loads with weights_only=True
                "returns": torch.from_numpy(np.asarray(self.returns, dtype=np.float64)),
                "learn": self.learn,
                "evals": self.evals,
                "episode": self.episode,
                "wall_s": self.wall_s,
                "resumes": self.resumes,
            },
            buf,
        )
        atomic_write_bytes(Path(folder) / "resume.pt", buf.getvalue())

    @classmethod
    def resume(cls, folder: Path, agent, env, n_columns: int) -> RunState:
        """Load ``resume.pt`` into ``agent`` and ``env`` and return the state, one sitting
        later. Learn rows of a checkpoint from before the per-team columns are padded to
        ``n_columns`` with NaN (those rounds have no per-team values)."""
        import torch

        ck = load_checkpoint(Path(folder) / "resume.pt", agent.device)
        agent.load_state_dict(ck["agent"])
        env.rng.bit_generator.state = ck["env_rng"]
        learn = [r + [float("nan")] * (n_columns - len(r)) for r in ck["learn"]]
        provenance = ck["provenance"]
        # each sitting's CPU kernels: a run resumed on another kind mixes two numerics
        provenance.setdefault("resumed_cpu_capabilities", []).append(
            torch.backends.cpu.get_cpu_capability()
        )
        return cls(
            returns=list(ck["returns"].numpy()),
            learn=learn,
            evals=ck["evals"],
            episode=ck["episode"],
            wall_s=ck["wall_s"],
            provenance=provenance,
            resumes=ck.get("resumes", 0) + 1,
        )
