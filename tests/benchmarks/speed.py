"""``make bench``: training speed in episodes/s, beside a per-agent reference, one thread.

Run: ``python -m tests.benchmarks.speed [--quick]``.

Ours is the real training loop (``reproduce/run/loop.py``'s act, step, store, learn) on the
prediction scene, timed once with learning off (the first 1,028 episodes of a run) and
once with a warm replay (every later episode). The reference is the straightforward
stack, timed piece by piece in the same process: mpe2's ``simple_world_comm`` step with
4+4 agents, one actor module call per agent, and PARL's per-agent learn round from
``tests/reference/maddpg_per_agent.py``. A 25,000-episode
run is extrapolated from both; the issue's real 25,000-episode timing is ``reproduce
train`` itself (its manifest records the wall time).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from agents import MADDPGConfig, MPTNCEConfig, MultiAgent
from paper_env import VectorEnv
from reproduce.protocol import EPISODES
from reproduce.run.loop import run_episode

EPISODE = 25
PAPER_EPISODES = EPISODES
WARM_EPISODES = 1028  # PARL's first update falls in episode 1,028 (learn_start 25,600)


def _loop(agent: MultiAgent, env: VectorEnv, episodes: int) -> float:
    """Seconds per episode of the training loop."""
    t = time.perf_counter()
    for _ in range(episodes):
        run_episode(agent, env)
    return (time.perf_counter() - t) / episodes


def ours(mptnce: MPTNCEConfig | None, episodes: int) -> tuple[float, float]:
    """(s/episode before learning starts, s/episode while learning)."""
    env = VectorEnv("prediction", seed=0)
    agent = MultiAgent(env.obs_dims, 5, MADDPGConfig(), mptnce, seed=0)
    cold = _loop(agent, env, max(2, episodes // 4))
    rng = np.random.default_rng(0)
    n = agent.config.learn_start + 1
    obs = [rng.standard_normal((n, d), dtype=np.float32) for d in env.obs_dims]
    act = rng.dirichlet(np.ones(5), size=(n, env.n_agents)).astype(np.float32)
    agent.store(obs, act, rng.standard_normal((n, env.n_agents)), obs, np.zeros((n, 8), bool))
    agent.learn_checks = agent.env_steps // agent.config.learn_every
    return cold, _loop(agent, env, episodes)


def reference(mptnce: MPTNCEConfig | None, rounds: int) -> tuple[float, float]:
    """(s/episode before learning, s/episode while learning) of the per-agent stack."""
    from tests.benchmarks import agents as ab
    from tests.benchmarks.env import mpe2_loop
    from tests.reference.maddpg_per_agent import PerAgentMADDPG, PerAgentReplay

    run_env, _ = mpe2_loop()
    run_env(EPISODE)
    t = time.perf_counter()
    run_env(EPISODE * 8)
    env_step = (time.perf_counter() - t) / (EPISODE * 8)
    ref = PerAgentMADDPG(ab.OBS_DIMS, 5, MADDPGConfig(), mptnce)
    obs = [torch.randn(1, d) for d in ab.OBS_DIMS]

    def act() -> None:
        with torch.no_grad():
            for i, agent in enumerate(ref.agents):
                logits = agent.actor(obs[i])
                ab.gumbel_sample(logits, torch.rand_like(logits).clamp_(1e-4, 1 - 1e-4))

    act_step = ab.timed(act, 200)
    replay = PerAgentReplay(ab.OBS_DIMS, 5, MADDPGConfig().buffer_size)
    seeded = MultiAgent(ab.OBS_DIMS, 5, MADDPGConfig(), mptnce, seed=0)
    ab.fill(seeded, replay, np.random.default_rng(1))
    gen = torch.Generator().manual_seed(2)
    rng = np.random.default_rng(3)
    # independent minibatch indices per agent: PARL's default, as in the learner it is set beside
    learn = ab.timed(lambda: ab.reference_round(ref, replay, rng, gen, 1024, True), rounds)
    cold = EPISODE * (env_step + act_step)
    return cold, cold + EPISODE / 100 * learn


def _minutes(cold: float, warm: float) -> float:
    return (WARM_EPISODES * cold + (PAPER_EPISODES - WARM_EPISODES) * warm) / 60


def run_bench(quick: bool = False) -> None:
    torch.set_num_threads(1)
    episodes, rounds = (8, 2) if quick else (60, 6)
    print(f"torch {torch.__version__}, 1 thread; prediction scene, 8 agents, batch 1024")
    print(f"{'method':<10} {'stack':<34} {'ep/s learning':>14} {'ep/s warm-up':>13} "
          f"{'25k-episode run':>16}")  # fmt: skip
    for label, m in (("MADDPG", None), ("MPT-NCE", MPTNCEConfig())):
        mine = ours(m, episodes)
        rows = [("ours (batched)", mine)]
        ref = reference(m, rounds)
        rows.append(("per-agent reference (mpe2 + PARL)", ref))
        for stack, (cold, warm) in rows:
            print(f"{label:<10} {stack:<34} {1 / warm:14.1f} {1 / cold:13.1f} "
                  f"{_minutes(cold, warm):12.1f} min")  # fmt: skip
        print(f"{'':<10} speed-up while learning {ref[1] / mine[1]:.2f}x, "
              f"whole run {_minutes(*ref) / _minutes(*mine):.2f}x")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a seconds-long version")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    t = time.time()
    run_bench(quick=args.quick)
    print(f"(bench took {time.time() - t:.0f} s)")


if __name__ == "__main__":
    main()
