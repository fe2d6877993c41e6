"""Train PARL 2.2.1's own ``parl.algorithms.MADDPG`` on our ``simple_tag`` (one run).

Runs in ``.parl-venv`` (``make parl-venv``), one thread, from the repository root:

    .parl-venv/bin/python -m reproduce.parl_crosscheck.driver --seed 0 --results results

PARL's example loop (``examples/MADDPG/train.py``), one env stepped at a time: every agent
acts with ``MAAgent.sample`` (the noisy Gumbel-softmax vector, executed as the continuous
action, as in our runs), the env steps, every agent stores its transition, then every
agent's ``learn(agents)`` runs, in index order. Where our loop and PARL 2.2.1's
``train.py`` differ, this follows ours (``reproduce/run/loop.py``, ``agents/agent.py``):

- ``learn`` is called after every env step, the episode's last (step 25) included, so the
  call counter equals the env steps and a 25,000-episode run does (625,000 - 25,600) / 100
  = 5,994 learn rounds, as ours;
- D15 (``truncation_as_done: false``): the step-25 transition is stored with done = 0 and
  its target bootstraps (PARL 2.2.1's PettingZoo wrapper sets done at step 25);
- the env's RNG is seeded as our runs seed it (``SeedSequence([seed, 1])``), so both
  trainers see the same scenes; ``random``, ``numpy`` (PARL's minibatch index) and
  ``paddle.seed`` (initial weights, every Gumbel draw) are seeded with the seed.

Every ``checkpoint_every`` episodes (5,000) the run's whole state goes to
``<run folder>/resume.npz`` (``checkpoint.py``). A finished run folder is skipped; an
unfinished one (a crash, an ended session) resumes from its last checkpoint, bit for bit,
or restarts from scratch where it has none; the manifest counts the ``resumes`` and sums
the sittings' wall time. A folder of another config's run is refused.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "CPU_NUM"):
    os.environ.setdefault(_var, "1")  # one thread, as our runs (torch_threads 1)
os.environ.setdefault("PARL_BACKEND", "paddle")  # parl 2.2.1 otherwise looks for paddle.fluid

import argparse  # noqa: E402
import random  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import paddle  # noqa: E402
import parl  # noqa: E402
from gymnasium import spaces  # noqa: E402

from paper_env import SceneParallelEnv  # noqa: E402

from ..store.lock import run_lock  # noqa: E402
from . import checkpoint, runfolder, settings  # noqa: E402
from .agent import MAAgent  # noqa: E402
from .model import MAModel  # noqa: E402


def build_agents(cfg: dict, obs_dims: list[int], act_dims: list[int]) -> list[MAAgent]:
    """One model, ``MADDPG`` and ``MAAgent`` per agent, as ``train.py`` builds them."""
    m = cfg["maddpg"]
    # Discrete spaces: MADDPG takes the Gumbel-softmax branch (maddpg.py checks for `high`)
    act_space = [spaces.Discrete(d) for d in act_dims]
    critic_in_dim = sum(obs_dims) + sum(act_dims)
    agents = []
    for i in range(len(obs_dims)):
        model = MAModel(obs_dims[i], act_dims[i], critic_in_dim, m["hidden"])
        alg = parl.algorithms.MADDPG(
            model,
            agent_index=i,
            act_space=act_space,
            gamma=m["gamma"],
            tau=m["tau"],
            critic_lr=m["optim"]["critic_lr"],
            actor_lr=m["optim"]["actor_lr"],
        )
        assert alg.continuous_actions is False
        agents.append(
            MAAgent(
                alg,
                agent_index=i,
                obs_dim_n=list(obs_dims),
                act_dim_n=list(act_dims),
                batch_size=m["batch_size"],
                memory_size=m["buffer_size"],
                min_memory_size=m["learn_start"],
                learn_every=m["learn_every"],
            )
        )
    return agents


def train(
    cfg: dict,
    label: str,
    folder: Path,
    resume: dict | None,
    provenance: dict,
    stop_after: int | None,
) -> dict | None:
    """The run's returns ``[episodes, agents]``, agent names, learn rounds, env steps, wall
    time and resumes; ``None`` where ``stop_after`` ended it. It writes ``folder``'s
    ``resume.npz`` every ``checkpoint_every`` episodes (``provenance``: the first
    sitting's, stored there); ``resume``: the state of ``checkpoint.load`` to go on from.
    ``stop_after`` ends the sitting after that many episodes of it as a crash would,
    writing nothing after the last checkpoint (tests use it)."""
    started = time.time()
    paddle.set_device("cpu")
    random.seed(cfg["seed"])
    np.random.seed(cfg["seed"])  # noqa: NPY002 -- PARL's ReplayMemory.make_index draws from it
    paddle.seed(cfg["seed"])
    env = SceneParallelEnv(settings.EXPERIMENT, config=cfg["env"])
    names = list(env.possible_agents)
    obs_dims = [env.observation_space(n).shape[0] for n in names]
    act_dims = [env.action_space(n).shape[0] for n in names]
    agents = build_agents(cfg, obs_dims, act_dims)
    as_done = cfg["maddpg"]["truncation_as_done"]
    episodes, every = cfg["episodes"], settings.checkpoint_every(cfg)
    returns = np.zeros((episodes, len(names)))
    env_steps = learn_rounds = first = resumes = 0
    wall_before = 0.0
    loads = []  # the machine's 1-minute load average every 1,000 episodes: wall times
    draws = checkpoint.UniformDraws()
    if resume is not None:
        draws = checkpoint.restore(resume, agents, env, folder / runfolder.RESUME)
        first = resume["episode"]
        returns[:first] = resume["returns"]
        learn_rounds, env_steps = resume["learn_rounds"], resume["env_steps"]
        loads, wall_before = list(resume["loads"]), resume["wall_s"]
        resumes, provenance = resume["resumes"] + 1, resume["provenance"]
        print(f"{label}: resumed at episode {first:,} (sitting {resumes + 1})",
              file=sys.stderr, flush=True)  # fmt: skip
    t0 = time.time()
    with draws:
        for episode in range(first, episodes):
            seed = settings.env_seed(cfg["seed"]) if episode == 0 else None
            obs_n, _ = env.reset(seed=seed)
            total = np.zeros(len(names))
            while env.agents:
                action_n = [a.sample(obs_n[n]) for a, n in zip(agents, names, strict=True)]
                actions = dict(zip(names, action_n, strict=True))
                next_obs_n, rew_n, term_n, trunc_n, _ = env.step(actions)
                for i, (agent, n) in enumerate(zip(agents, names, strict=True)):
                    done = term_n[n] or (as_done and trunc_n[n])
                    agent.add_experience(obs_n[n], action_n[i], rew_n[n], next_obs_n[n], done)
                total += [rew_n[n] for n in names]
                obs_n = next_obs_n
                env_steps += 1
                updated = [agent.learn(agents) is not None for agent in agents]  # index order
                learn_rounds += updated[0]
            returns[episode] = total
            done_eps = episode + 1
            if done_eps % 1000 == 0 and hasattr(os, "getloadavg"):
                loads.append(os.getloadavg()[0])
            if done_eps % every == 0 and done_eps < episodes:
                checkpoint.save(folder, cfg, agents, env, draws, {
                    "episode": done_eps, "returns": returns[:done_eps],
                    "learn_rounds": int(learn_rounds), "env_steps": env_steps, "loads": loads,
                    "wall_s": wall_before + time.time() - started, "resumes": resumes,
                    "provenance": provenance,
                })  # fmt: skip
            if stop_after is not None and done_eps - first >= stop_after and done_eps < episodes:
                return None
            if done_eps % 1000 == 0 and done_eps < episodes:
                rate = (done_eps - first) / max(time.time() - t0, 1e-9)
                pct = 100 * done_eps // episodes
                print(f"{label}: episode {done_eps:,}/{episodes:,} ({pct}%), "
                      f"{rate:.1f} episodes/s, ETA {(episodes - done_eps) / rate / 60:.1f} min",
                      file=sys.stderr, flush=True)  # fmt: skip
    load = round(float(np.mean(loads)), 2) if loads else None
    return {"returns": returns, "names": names, "learn_rounds": int(learn_rounds),
            "env_steps": env_steps, "load_avg_1min": load,
            "wall_s": wall_before + time.time() - started, "resumes": resumes}  # fmt: skip


def run(
    seed: int, results: Path, overrides: dict | None = None, stop_after: int | None = None
) -> tuple[Path, str]:
    """Train, resume (from ``resume.npz``) or skip one run; returns its folder and
    ``trained``, ``skipped`` or (``stop_after``) ``stopped``."""
    cfg = settings.resolve(seed, overrides)
    folder = settings.run_folder(results, seed)
    if settings.read_state(folder, cfg) == "finished":
        return folder, "skipped"
    with run_lock(folder):
        state = settings.read_state(folder, cfg)
        if state == "finished":
            return folder, "skipped"
        resume = checkpoint.load(folder, cfg) if state == "unfinished" else None
        prov = resume["provenance"] if resume else runfolder.start(folder, cfg)
        label = f"{settings.EXPERIMENT}/{settings.FOLDER_METHOD}/seed{seed}"
        out = train(cfg, label, folder, resume, prov, stop_after)
        if out is None:
            return folder, "stopped"
        runfolder.finish(folder, cfg, prov, out)
    return folder, "trained"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="reproduce.parl_crosscheck.driver", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--results", type=Path, default=Path("results"))
    p.add_argument("--episodes", type=int, default=None, help="default 25,000")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a setting, e.g. maddpg.learn_start=1000")  # fmt: skip
    p.add_argument("--stop-after", type=int, default=None, metavar="N",
                   help="end after N episodes of this sitting, as a crash (tests)")  # fmt: skip
    args = p.parse_args(argv)
    try:
        overrides = settings.parse_set(args.set)
        if args.episodes is not None:
            overrides["episodes"] = args.episodes
        folder, what = run(args.seed, args.results, overrides, args.stop_after)
    except (ValueError, RuntimeError, OSError) as err:
        print(f"parl driver: error: {err}", file=sys.stderr)
        return 2
    print(f"{what} {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
