"""One training run, read like the paper's Table 2: act, store, learn, repeat for N episodes.

A run lives in ``<results>/runs/<experiment>/<method>/seed<k>/`` (``reproduce/store/runfolder.py``).
It checkpoints every ``checkpoint_every`` episodes (``resume.pt``: learner, replay, RNG
states, returns so far) and resumes from there after a crash or an interrupt, bit for
bit. A finished run is skipped when asked again with the same config, and refused (never
overwritten) when asked with a different one.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pettingzoo
import torch
from tqdm import tqdm

from agents import MultiAgent
from paper_env import VectorEnv

from ..store.atomic import atomic_save_npz, atomic_write_json
from ..store.identity import CHECKOUT, KERNEL_ENV, code_identity, cpu_isa, cpu_model
from ..store.lock import require_folder, run_lock
from ..store.manifest_paths import relative_command
from ..store.runfolder import (
    TEAMS,
    folder_state,
    other_config,
    run_folder,
    save_returns,
    teams_of,
)
from . import stopping, tensorboard_log
from .checkpoint import RunState, save_torch
from .config import ExperimentConfig
from .evaluate import evaluate
from .loop import run_episode


class RunConflict(RuntimeError):
    """A run folder holds a different config than the one asked for."""


def make_agent(
    cfg: ExperimentConfig, obs_dims: list[int], act_dims: list[int] | None = None
) -> MultiAgent:
    """The run's learner; ``act_dims`` per agent (MPE's 5 for every agent when None)."""
    mptnce = cfg.mptnce if cfg.method == "mptnce" else None
    return MultiAgent(obs_dims, act_dims or 5, cfg.maddpg, mptnce, seed=cfg.seed)


def prepare(folder: Path, cfg: ExperimentConfig, create: bool = True) -> str:
    """Check (and with ``create``, set up) the run folder; returns ``new``, ``resume`` or
    ``finished``. Raises ``RunConflict`` if the folder holds another config."""
    digest = cfg.hash()
    state = folder_state(folder, digest)
    if state == "other":
        raise RunConflict(other_config(folder, digest))
    if state != "missing":
        return state
    if create:
        atomic_write_json(folder / "config.json", {**cfg.to_dict(), "config_hash": digest})
    return "new"


def train(
    cfg: ExperimentConfig, results: Path, progress: bool = True, stop_after: int | None = None
) -> Path:
    """Train (or resume, or skip) one run; returns its folder.

    ``stop_after`` ends the process-equivalent of an interrupt after that many episodes of
    this call (tests use it to prove that resuming gives the same result). A SIGINT or
    SIGTERM handled by ``stopping`` ends it the same way at the end of the episode
    iteration it arrived in, then raises ``stopping.Stopped``.
    """
    folder = run_folder(results, cfg)
    if prepare(folder, cfg, create=False) == "finished":  # also refuses another config
        return folder
    with run_lock(folder):  # RunBusy if another process is training this run
        status = prepare(folder, cfg)
        if status == "finished":  # finished by another process while this one waited
            return folder
        started = time.time()
        env = VectorEnv(cfg.experiment, n_worlds=cfg.n_worlds, config=cfg.scene_config())
        env.rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 1]))
        red = getattr(cfg.scene_config(), "eq11_targets", "all") == "red"  # D28
        curves = tensorboard_log.d21_members(env.agent_names, teams_of(env.agent_names), red)
        run_loop(cfg, env, results, status, curves, _evaluate, progress, stop_after, started)
    return folder


def run_loop(
    cfg, env, results, status, curves, evaluate_fn, progress, stop_after, started, new_prov=None
) -> None:
    """Table 2's loop, one episode of every world at a time (the paper scenes' runs and
    ``--env`` runs alike), from the first episode or (``status`` ``resume``) the last
    checkpoint: returns, learn rows, the mid-training policy, periodic evaluations,
    checkpoints, TensorBoard (``curves``: ``open_board``'s); then the final evaluation and
    the run's files (``finish_run``), unless ``stop_after`` interrupted it (checkpointed).
    ``new_prov(device)``: what a new run's manifest records of the code starting it
    (``provenance`` where None)."""
    folder = run_folder(results, cfg)
    agent = make_agent(cfg, env.obs_dims, env.action_dims)
    teams = teams_of(env.agent_names)
    team_rows = [
        torch.tensor([i for i, t in enumerate(teams) if t == team], dtype=torch.long)
        for team in TEAMS
    ]
    if status == "resume":
        state = RunState.resume(folder, agent, env, len(LEARN_COLUMNS))
    else:
        state = RunState(provenance=(new_prov or provenance)(str(agent.device)))
    board = tensorboard_log.open_board(results, folder, curves, cfg.window, LEARN_COLUMNS, state)
    bar = _bar(cfg, state.episode, progress)
    lines = _Lines(cfg, state.episode, quiet=bar is not None and not bar.disable)
    wall_before, done_this_call = state.wall_s, 0

    def wall() -> float:
        return wall_before + time.time() - started

    while state.episode < cfg.episodes:
        episode = state.episode

        def log(stats, episode=episode) -> None:
            state.learn.append(_learn_row(episode, stats, team_rows))

        state.returns.extend(run_episode(agent, env, log))
        state.episode += cfg.n_worlds
        done_this_call += cfg.n_worlds
        if bar is not None:
            bar.update(cfg.n_worlds)
        lines.update(state.episode)
        board.update(state, wall)
        before, after, unfinished = episode, state.episode, state.episode < cfg.episodes
        if before < half_way(cfg) <= after:  # once: the final episode is a multiple of it too
            _save_policy(agent, folder / "policy_mid.pt")
        if _crossed(before, after, cfg.eval_every) and unfinished:
            state.evals.append({"episode": after, **evaluate_fn(agent, cfg, cfg.eval_episodes)})
            board.evaluation(after, state.evals[-1])
        interrupted = stop_after is not None and done_this_call >= stop_after and unfinished
        interrupted |= stopping.requested() and unfinished  # SIGINT / SIGTERM: stop here
        if (_crossed(before, after, cfg.checkpoint_every) and unfinished) or interrupted:
            state.wall_s = wall()
            state.checkpoint(folder, agent, env)
        if interrupted:
            if bar is not None:
                bar.close()
            board.close()
            stopping.check()  # raises Stopped after the signal's checkpoint
            return
    if bar is not None:
        bar.close()
    final = evaluate_fn(agent, cfg, cfg.final_scenes)
    state.wall_s = wall()
    board.evaluation(cfg.episodes, final, final=True)
    board.close()
    finish_run(folder, cfg, agent, env, state, final)


# ----------------------------------------------------------------------------------
def half_way(cfg: ExperimentConfig) -> int:
    """The episode whose policy is Figure 4(b)'s mid-training one."""
    return max(1, cfg.episodes // 2)


def _crossed(before: int, after: int, every: int) -> bool:
    return every > 0 and after // every > before // every


class _Lines:
    """Plain progress lines (run, episode, ETA) every tenth of the run, where no terminal
    shows a bar: ``--jobs`` workers, Docker logs, ``make run > log``."""

    def __init__(self, cfg: ExperimentConfig, start: int, quiet: bool) -> None:
        self.label = f"{cfg.experiment}/{cfg.method}/seed{cfg.seed}"
        self.total, self.start, self.quiet = cfg.episodes, start, quiet
        self.step = max(1, cfg.episodes // 10)
        self.next = (start // self.step + 1) * self.step
        self.t0 = time.time()

    def update(self, episode: int) -> None:
        if self.quiet or episode < self.next or episode >= self.total:
            return
        self.next = (episode // self.step + 1) * self.step
        rate = (episode - self.start) / max(time.time() - self.t0, 1e-9)
        eta = (self.total - episode) / max(rate, 1e-9)
        print(f"{self.label}: episode {episode:,}/{self.total:,} ({100 * episode // self.total}%), "
              f"{rate:.0f} episodes/s, ETA {eta / 60:.1f} min", flush=True)  # fmt: skip


def _bar(cfg: ExperimentConfig, start: int, progress: bool):
    if not progress:
        return None
    label = f"{cfg.experiment}/{cfg.method}/seed{cfg.seed}"
    # disable=None: no bar when the output is not a terminal (CI logs, --jobs workers)
    return tqdm(total=cfg.episodes, initial=start, desc=label, unit="ep", leave=False, disable=None)


def _learn_row(episode: int, stats, team_rows: list) -> list[float]:
    """The all-agent means (the original six columns), then each statistic per team, so an
    over-estimate can be attributed to the detectors or the interference agents."""
    own = stats.own_critic_loss
    row = [episode]
    for rows in [slice(None)] + team_rows:
        for x in (stats.critic_loss, stats.actor_loss, stats.q, stats.target):
            row.append(float(x[rows].mean()))
        row.append(float("nan") if own is None else float(own[rows].mean()))
    return row


def _evaluate(agent: MultiAgent, cfg: ExperimentConfig, scenes: int) -> dict:
    # acting noise must not be consumed by evaluation, or resuming would diverge
    return evaluate(
        lambda obs: agent.act(obs, explore=False), cfg.scene_config(), scenes, seed=cfg.seed
    )


def _save_policy(agent: MultiAgent, path: Path) -> None:
    """The actors only (small): enough to render and evaluate a policy."""
    require_folder(Path(path).parent)
    weights = {k: v.cpu() for k, v in agent.algorithm.model.state_dict().items() if "actor" in k}
    save_torch(path, weights)


def load_policy(
    cfg: ExperimentConfig,
    obs_dims: list[int],
    path: Path | None,
    act_dims: list[int] | None = None,
) -> MultiAgent:
    """A learner with the actors of ``path``; ``None`` gives the run's initial weights
    (they follow from the seed, so no file is needed)."""
    agent = make_agent(cfg, obs_dims, act_dims)
    if path is None:
        return agent
    weights = torch.load(path, map_location=agent.device, weights_only=True)
    missing = agent.algorithm.model.load_state_dict(weights, strict=False)
    if missing.unexpected_keys:
        raise ValueError(f"{path} is not a policy of this config: {missing.unexpected_keys}")
    return agent


_STATS = ["critic_loss", "actor_loss", "q_mean", "target_mean", "own_critic_loss"]
LEARN_COLUMNS = ["episode"] + _STATS + [f"{s}_{team}" for team in TEAMS for s in _STATS]
"""``learn.npz`` columns. Runs trained before the per-team columns have only the first six;
``store.runfolder.load_learn`` reads both."""


def finish_run(folder, cfg, agent, env, state: RunState, final: dict) -> None:
    require_folder(folder)
    save_returns(folder, np.asarray(state.returns, dtype=np.float32), env.agent_names,
                 teams_of(env.agent_names))  # fmt: skip
    rows = np.asarray(state.learn, dtype=np.float64).reshape(-1, len(LEARN_COLUMNS))
    atomic_save_npz(folder / "learn.npz", columns=np.array(LEARN_COLUMNS), rows=rows)
    atomic_write_json(folder / "eval.json", {"final": final, "periodic": state.evals})
    _save_policy(agent, folder / "policy_final.pt")
    full = agent.state_dict()
    full.pop("replay")  # the final learner without its memory: a few MB, not committed
    save_torch(folder / "checkpoint_final.pt", full)
    atomic_write_json(
        folder / "manifest.json",
        manifest(cfg, state.wall_s, agent, state.provenance, state.resumes),
    )
    resume = folder / "resume.pt"
    if resume.exists():
        os.unlink(resume)


def manifest(
    cfg: ExperimentConfig, wall_s: float, agent: MultiAgent, prov: dict, resumes: int = 0
) -> dict:
    """``prov`` is the provenance at the run's start; a run resumed under other code says so.
    ``wall_time_s`` sums the sittings up to each one's last checkpoint (work redone after an
    interruption is not counted); ``resumes`` counts the sittings after the first."""
    finished_with = provenance(str(agent.device))
    started = {k: v for k, v in prov.items() if k not in ("utc", "resumed_cpu_capabilities")}
    resumed = prov.get("resumed_cpu_capabilities", [])
    caps = [prov.get("hardware", {}).get("cpu_capability"), *resumed]
    known = {c for c in caps if c}
    return {
        "status": "finished",
        "experiment": cfg.experiment,
        "method": cfg.method,
        "seed": cfg.seed,
        "config_hash": cfg.hash(),
        "episodes": cfg.episodes,
        "learn_rounds": agent.learn_rounds,
        "env_steps": agent.env_steps,
        "wall_time_s": round(wall_s, 1),
        "command": relative_command(sys.argv, CHECKOUT),  # no machine's paths
        "tensorboard": tensorboard_log.enabled(),  # logging on or off (same numerics)
        **started,
        "finished_commit": finished_with["commit"],
        "finished_dirty": finished_with["dirty"],
        "started_utc": prov.get("utc"),
        "finished_utc": finished_with["utc"],
        "resumes": resumes,
        "cpu_capabilities": caps,  # the first sitting's, then each resumed one's
        "cpu_capability_changed": len(known) > 1,  # flagged in runs.csv too
    }


def provenance(device: str = "cpu") -> dict:
    """The code (``code_identity``), versions and hardware of this process."""
    commit, dirty = code_identity()
    return {
        "utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "commit": commit,
        "dirty": dirty,
        "versions": {
            "python": platform.python_version(),
            "torch": torch.__version__,
            "numpy": np.__version__,
            "pettingzoo": pettingzoo.__version__,
        },
        "hardware": {
            "machine": platform.machine(),
            "processor": platform.processor() or cpu_model(),
            "cpus": os.cpu_count(),
            "torch_threads": torch.get_num_threads(),
            "device": device,
            # the kernels torch picked for this CPU (AVX512, AVX2, ...): runs are
            # byte-identical only between processes that agree on it and on MKL's
            "cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "cpu_isa": cpu_isa(),
            "kernel_env": {k: os.environ[k] for k in KERNEL_ENV if k in os.environ},
        },
    }
