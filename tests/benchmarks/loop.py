"""Where a training run's time goes: the prediction loop of ``reproduce/run/train.py``, phase
by phase, one thread.

Run: ``.venv/bin/python -m tests.benchmarks.loop [--episodes 1400]
[--no-keep-heap]``

Prints µs per env step for acting, the env step and storing, ms per learn round, and
minor page faults per learn round (``reproduce/run/memory.py`` removes them; compare with
``--no-keep-heap``). Learning starts after 1,024 episodes (25,600 transitions), so the
default 1,400 episodes give about 90 rounds. Prints, does not assert: absolute times on a
shared 2-core machine drift by ±30 %.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import torch

from paper_env import VectorEnv
from reproduce.run.config import ExperimentConfig
from reproduce.run.loop import run_episode
from reproduce.run.memory import keep_heap
from reproduce.run.train import make_agent


def faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1400)
    ap.add_argument("--method", choices=("maddpg", "mptnce"), default="maddpg")
    ap.add_argument("--no-keep-heap", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    kept = False if args.no_keep_heap else keep_heap()
    cfg = ExperimentConfig(experiment="prediction", method=args.method)
    env = VectorEnv(cfg.experiment, n_worlds=1, config=cfg.scene_config())
    env.rng = np.random.default_rng(0)
    agent = make_agent(cfg, env.obs_dims)
    phases = {"act": [], "env": [], "store": []}
    rounds, round_faults = [], []
    pc = time.perf_counter
    last = {"t": 0.0, "faults": 0}

    def clock(phase: str) -> None:  # reproduce/run/loop.py calls it after each phase of a step
        now = pc()
        if phase in phases:
            phases[phase].append(now - last["t"])
        elif phase == "learn" and agent.learn_rounds > last.get("rounds", 0):
            rounds.append(now - last["t"])
            round_faults.append(faults() - last["faults"])
            last["rounds"] = agent.learn_rounds
        if phase == "store":
            last["faults"] = faults()
        last["t"] = pc()

    for _ in range(args.episodes):
        run_episode(agent, env, clock=clock)
    print(f"prediction {args.method}, {args.episodes} episodes, keep_heap={kept}")
    for k, v in phases.items():
        print(f"  {k:<6} {1e6 * float(np.median(v)):7.1f} us/step (median)")
    if rounds:
        skip = min(5, len(rounds) - 1)  # the first rounds also allocate Adam state
        print(
            f"  learn  {1e3 * float(np.median(rounds[skip:])):7.1f} ms/round over {len(rounds)} "
            f"rounds, {float(np.median(round_faults[skip:])):.0f} minor page faults per round"
        )


if __name__ == "__main__":
    main()
