"""Learner speed beside the plain per-agent reference, in one process, one thread.

Run: ``.venv/bin/python -m tests.benchmarks.agents [--rounds R]``

Prediction scene shapes (4 detectors with 36-dim observations, 4 interference agents
with 34, act_dim 5), batch 1024, replay filled with 30,000 random transitions. Prints,
for MADDPG and MPT-NCE (Table 3 defaults):

* ms per learn round (index draw + gather + every agent's update), batched vs the
  per-agent reference (``tests/reference/maddpg_per_agent.py``: one module per network,
  per-agent numpy replay as PARL keeps it, PARL's sequential loop), and the ratio
  (target ≥ 2.5×), with independent minibatch indices (PARL, the default) and with one
  shared index (``independent_indices=False``); ``--sequential`` adds the batched
  PARL-order update;
* the batched round's arithmetic rate, beside this machine's fp32 batched-matmul rate;
* acting µs per step for 8 agents in 1 world, batched vs 8 module calls (target < 50 µs).

Prints, does not assert: a loaded 2-core machine makes absolute times noisy (±20 %),
which is why each figure stands beside the reference measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from agents import MADDPGConfig, MPTNCEConfig, MultiAgent
from tests.reference.maddpg_per_agent import (
    AgentNoise,
    PerAgentMADDPG,
    PerAgentReplay,
    copy_to_reference,
    gumbel_sample,
)

OBS_DIMS = [36] * 4 + [34] * 4
ACT_DIM = 5
FILL = 30_000


def fill(agent: MultiAgent, ref_replay: PerAgentReplay, rng: np.random.Generator) -> None:
    """Random transitions into both replays (the same data)."""
    e, n = FILL, len(OBS_DIMS)
    obs = [rng.standard_normal((e, d), dtype=np.float32) for d in OBS_DIMS]
    nxt = [rng.standard_normal((e, d), dtype=np.float32) for d in OBS_DIMS]
    act = rng.dirichlet(np.ones(ACT_DIM), size=(e, n)).astype(np.float32)
    rew = rng.standard_normal((e, n), dtype=np.float32)
    done = rng.random((e, n)) < 0.04
    agent.store(obs, act, rew, nxt, done)
    for j in range(n):
        ref_replay.obs[j][:e] = obs[j]
        ref_replay.next_obs[j][:e] = nxt[j]
        ref_replay.act[j][:e] = act[:, j]
        ref_replay.rew[j][:e] = rew[:, j]
        ref_replay.done[j][:e] = done[:, j]


def reference_round(
    ref: PerAgentMADDPG, replay: PerAgentReplay, rng, gen, batch: int, independent: bool
) -> None:
    """PARL's round: per agent, its own index (or one shared), a per-agent gather, then
    its update."""
    n = len(OBS_DIMS)
    batches, noises = [], []
    shared = rng.integers(0, FILL, size=batch)
    for k in range(n):
        idx = rng.integers(0, FILL, size=batch) if independent else shared
        batches.append(replay.batch_for(k, idx))
    look = ref.m is not None and ref.m.policy_lookahead == "lookahead"
    for _ in range(n):
        u = [torch.empty(batch, ACT_DIM).uniform_(1e-4, 1 - 1e-4, generator=gen) for _ in range(n)]
        a = torch.empty(batch, ACT_DIM).uniform_(1e-4, 1 - 1e-4, generator=gen)
        la = torch.empty(batch, ACT_DIM).uniform_(1e-4, 1 - 1e-4, generator=gen) if look else None
        noises.append(AgentNoise(u, a, la))
    ref.learn(batches, noises, order="sequential")


def timed(fn, repeats: int) -> float:
    """Median seconds per call after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def matmul_rate() -> float:
    """This machine's fp32 GFLOP/s on the critic's batched product [8,1024,320]·[8,320,64]."""
    a, b = torch.randn(8, 1024, 320), torch.randn(8, 320, 64)
    t = timed(lambda: torch.bmm(a, b), 50)
    return 2 * 8 * 1024 * 320 * 64 / t / 1e9


def learn_flops(mptnce: bool, independent: bool) -> float:
    """Multiply-adds ×2 of one batched round, forward and backward."""
    n, b, h, a = len(OBS_DIMS), 1024, 64, ACT_DIM
    d = sum(OBS_DIMS) + n * a
    actor = np.mean(OBS_DIMS) * h + h * h + h * a
    critic1, critic23 = d * h, h * h + h
    # target actions: every agent on every agent's minibatch, or once on the shared one
    macs = (n if independent else 1) * n * b * actor
    macs += n * b * (critic1 + critic23)  # target critics
    macs += n * b * (critic1 + critic23) * 2  # critic forward + weight gradients
    macs += n * b * actor * 3  # actor forward + backward
    macs += n * b * critic23 * 2  # actor objective through the critic head
    if mptnce:
        own = (np.mean(OBS_DIMS) + a) * h + critic23
        macs += n * b * (actor * 3 + critic23 * 2)  # D11 lookahead
        macs += n * b * own * 4  # D10 own critics: target, forward, backward
    return 2 * macs


def bench_learn(
    label: str, mptnce: MPTNCEConfig | None, rounds: int, order: str, independent: bool
) -> None:
    cfg = MADDPGConfig(update_order=order, independent_indices=independent)
    agent = MultiAgent(OBS_DIMS, ACT_DIM, cfg, mptnce, seed=0)
    ref = PerAgentMADDPG(OBS_DIMS, ACT_DIM, cfg, mptnce)
    copy_to_reference(agent.algorithm, ref)
    replay = PerAgentReplay(OBS_DIMS, ACT_DIM, cfg.buffer_size)
    rng = np.random.default_rng(1)
    fill(agent, replay, rng)
    gen = torch.Generator().manual_seed(2)
    t_ref = timed(
        lambda: reference_round(ref, replay, rng, gen, cfg.batch_size, independent), rounds
    )
    t_new = timed(agent.learn, rounds)
    rate = learn_flops(mptnce is not None, independent) / t_new / 1e9
    indices = "independent" if independent else "shared"
    print(
        f"learn round  {label:<18} {order:<12} {indices:<11}  reference {t_ref * 1e3:6.1f} ms"
        f"   batched {t_new * 1e3:5.1f} ms   speed-up {t_ref / t_new:4.2f}x  ({rate:.0f} GFLOP/s)"
    )


def bench_act(repeats: int) -> None:
    agent = MultiAgent(OBS_DIMS, ACT_DIM, MADDPGConfig(), seed=0)
    ref = PerAgentMADDPG(OBS_DIMS, ACT_DIM, MADDPGConfig())
    copy_to_reference(agent.algorithm, ref)
    rng = np.random.default_rng(3)
    obs = [rng.standard_normal((1, d), dtype=np.float32) for d in OBS_DIMS]
    gen = torch.Generator().manual_seed(4)

    def ref_act():  # PARL: one predict call per agent
        out = []
        with torch.no_grad():
            for i, ag in enumerate(ref.agents):
                logits = ag.actor(torch.from_numpy(obs[i]))
                u = torch.empty_like(logits).uniform_(1e-4, 1 - 1e-4, generator=gen)
                out.append(gumbel_sample(logits, u).numpy()[0])
        return np.stack(out)

    n = repeats
    t_ref = timed(lambda: [ref_act() for _ in range(100)], n) / 100
    t_new = timed(lambda: [agent.act(obs) for _ in range(100)], n) / 100
    t_greedy = timed(lambda: [agent.act(obs, explore=False) for _ in range(100)], n) / 100
    print(
        f"acting       8 agents, 1 world         8 module calls {t_ref * 1e6:6.1f} us   "
        f"batched {t_new * 1e6:5.1f} us (greedy {t_greedy * 1e6:5.1f} us)   "
        f"speed-up {t_ref / t_new:4.1f}x"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=10, help="timed learn rounds per figure")
    parser.add_argument(
        "--sequential", action="store_true", help="also time update_order=sequential"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, 1 thread; fp32 bmm rate {matmul_rate():.0f} GFLOP/s")
    print(f"prediction scene: {len(OBS_DIMS)} agents (4x36 + 4x34 obs), batch 1024")
    print(
        "learn round  method             order        indices      (PARL: sequential, independent)"
    )
    orders = ["simultaneous"] + (["sequential"] if args.sequential else [])
    for order in orders:
        for independent in (True, False):
            bench_learn("MADDPG", None, args.rounds, order, independent)
            bench_learn("MPT-NCE (Table 3)", MPTNCEConfig(), args.rounds, order, independent)
    bench_act(repeats=20)


if __name__ == "__main__":
    main()
