"""Where one batched learn round's time goes: ms per aten op and, for every batched
matmul shape, ms and GFLOP/s (the evidence behind the learn-round speed floor of issue 3).

Run: ``.venv/bin/python -m tests.benchmarks.learn_ops [--method mptnce]
[--rounds 5]``

Prediction scene shapes and replay fill of ``tests.benchmarks.agents``, one thread, freed
memory kept in the heap as in training (``reproduce/run/memory.py``; without it the per-op
timer's own allocations make fresh outputs page-fault and inflate element-wise ops).
Each op is timed around its dispatch, so the sum runs a few ms above an untimed round,
which is printed first. Prints, does not assert.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode

from agents import MADDPGConfig, MPTNCEConfig, MultiAgent
from reproduce.run.memory import keep_heap
from tests.benchmarks.agents import ACT_DIM, FILL, OBS_DIMS, fill, timed
from tests.reference.maddpg_per_agent import PerAgentReplay

MATMULS = ("bmm", "baddbmm", "baddbmm_", "mm", "addmm")


class OpTimer(TorchDispatchMode):
    """Accumulates seconds per op name and per matmul (op, shapes, strides)."""

    def __init__(self) -> None:
        super().__init__()
        self.ops: dict[str, float] = defaultdict(float)
        self.matmuls: dict[tuple, list[float]] = defaultdict(lambda: [0.0, 0, 0.0])

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        t = time.perf_counter()
        out = func(*args, **(kwargs or {}))
        dt = time.perf_counter() - t
        name = func.__name__.split(".")[0]
        self.ops[name] += dt
        if name in MATMULS:
            a, b = [x for x in args if isinstance(x, torch.Tensor)][-2:]
            key = (name, tuple(a.shape), a.stride(), tuple(b.shape), b.stride())
            entry = self.matmuls[key]
            entry[0] += dt
            entry[1] += 1
            entry[2] = (
                2.0
                * a.shape[-2]
                * a.shape[-1]
                * b.shape[-1]
                * (a.numel() // a.shape[-2] // a.shape[-1])
            )
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", choices=("maddpg", "mptnce"), default="maddpg")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--top", type=int, default=15, help="rows printed per table")
    args = ap.parse_args()
    torch.set_num_threads(1)
    keep_heap()
    mptnce = MPTNCEConfig() if args.method == "mptnce" else None
    agent = MultiAgent(OBS_DIMS, ACT_DIM, MADDPGConfig(), mptnce, seed=0)
    fill(agent, PerAgentReplay(OBS_DIMS, ACT_DIM, FILL), np.random.default_rng(1))
    untimed = timed(agent.learn, args.rounds)
    timer = OpTimer()
    with timer:
        for _ in range(args.rounds):
            agent.learn()
    r = args.rounds
    total = sum(timer.ops.values()) / r
    print(f"{args.method}: untimed round {untimed * 1e3:.1f} ms; per-op sum {total * 1e3:.1f} ms")
    print("ms/round  op")
    for name, t in sorted(timer.ops.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"{t / r * 1e3:8.2f}  {name}")
    mm = sorted(timer.matmuls.items(), key=lambda kv: -kv[1][0])
    mm_total = sum(v[0] for _, v in mm) / r
    print(f"matmuls: {mm_total * 1e3:.1f} ms/round in {len(mm)} shapes")
    print("ms/round  calls  GFLOP/s  op, a shape, a strides, b shape, b strides")
    for (name, sa, ta, sb, tb), (t, n, flop) in mm[: args.top]:
        rate = flop * n / t / 1e9
        print(f"{t / r * 1e3:8.2f}  {n / r:5.1f}  {rate:7.1f}  {name} {sa} {ta} {sb} {tb}")


if __name__ == "__main__":
    main()
