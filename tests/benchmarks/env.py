"""Environment speed, beside mpe2 and the per-entity reference, in one run, on one core.

    .venv/bin/python -m tests.benchmarks.env [--repeats 7] [--steps 500]

The issue's targets: the prediction scene (8 agents) at 1 world at least 20x faster per
step than mpe2's ``simple_world_comm`` with 4 + 4 agents, and at least 30,000
world-steps/s at 64 worlds on one core. Every loop resets its episodes every 25 steps
(as training does, so reset cost is counted in) and cycles through pre-drawn random
actions; each figure is the median of several repetitions after a warm-up, the loops
taking turns. Ratios are
what to read on a noisy shared machine; the absolute times move with the load.
This prints and never asserts.
"""

from __future__ import annotations

import os
import sys

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"  # one core: must happen before numpy is first imported
_NUMPY_WAS_LOADED = "numpy" in sys.modules

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from paper_env import SceneParallelEnv, VectorEnv  # noqa: E402
from tests.reference.mpe_openai_core import confine, from_scene  # noqa: E402

EPISODE = 25
MPE2_KW = dict(num_good=4, num_adversaries=4, num_obstacles=2, num_food=2, num_forests=2)


def _median_times(loops: dict, reps: int) -> dict:
    """Seconds per step of each loop ``{name: (run, steps)}``: the median of ``reps`` timed
    runs. The loops take turns (one repetition of each, then the next round), so a load
    spike from other processes on this shared machine hits all of them alike and the
    ratios hold; every loop is warmed up first."""
    for run, steps in loops.values():
        run(min(steps, 2 * EPISODE))
    times: dict = {name: [] for name in loops}
    for _ in range(reps):
        for name, (run, steps) in loops.items():
            t0 = time.perf_counter()
            run(steps)
            times[name].append((time.perf_counter() - t0) / steps)
    return {name: statistics.median(t) for name, t in times.items()}


# ----- the loops ------------------------------------------------------------------------
def _cycling(reset, step, pool):
    """A loop of ``steps`` env steps over the action ``pool``, resetting every episode."""

    def run(steps: int) -> None:
        reset()
        for k in range(steps):
            if k and k % EPISODE == 0:
                reset()
            step(pool[k % EPISODE])

    return run


def _dict_pool(env, rng: np.random.Generator) -> list[dict]:
    """One episode of random dict actions, drawn before timing."""
    return [
        {a: rng.random(env.action_space(a).shape).astype(np.float32) for a in env.possible_agents}
        for _ in range(EPISODE)
    ]


def mpe2_loop(seed: int = 0):
    from mpe2 import simple_world_comm_v3

    env = simple_world_comm_v3.parallel_env(continuous_actions=True, max_cycles=EPISODE, **MPE2_KW)
    env.reset(seed=seed)
    pool = _dict_pool(env, np.random.default_rng(seed))
    return _cycling(env.reset, env.step, pool), len(env.possible_agents)


def reference_loop(seed: int = 0):
    """openai-style per-entity physics (+ walls and red box) on the prediction scene."""
    env = VectorEnv("prediction", n_worlds=1, seed=seed)
    s = env.scene
    rng = np.random.default_rng(seed)
    pool = rng.random((EPISODE, s.n_agents, 5))
    half, box = env.config.half_extent, s.red_box

    def new_world():
        return from_scene(s, s.reset(env.rng, 1), 0)

    def run(steps: int) -> None:
        world = new_world()
        red = [world.agents[t] for t in s.tgt]
        for k in range(steps):
            if k and k % EPISODE == 0:
                world = new_world()
                red = [world.agents[t] for t in s.tgt]
            world.set_actions(pool[k % EPISODE])
            world.step()
            confine(world.agents, half)
            confine(red, box)

    return run


def vector_loop(n_worlds: int, seed: int = 0):
    env = VectorEnv("prediction", n_worlds=n_worlds, seed=seed)
    pool = np.random.default_rng(seed).random((EPISODE, n_worlds, env.n_agents, 5))
    return _cycling(env.reset, env.step, pool)


def parallel_loop(seed: int = 0):
    env = SceneParallelEnv("prediction")
    env.reset(seed=seed)
    return _cycling(env.reset, env.step, _dict_pool(env, np.random.default_rng(seed)))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7, help="timed repetitions (median taken)")
    p.add_argument("--steps", type=int, default=500, help="steps per repetition at 1 world")
    p.add_argument("--no-256", action="store_true", help="skip the 256-world row")
    args = p.parse_args(argv)
    reps, steps = args.repeats, args.steps
    warnings.filterwarnings("ignore")

    half = max(steps // 2, 2 * EPISODE)
    loops = {
        "mpe2": (mpe2_loop()[0], half),
        "ref": (reference_loop(), half),
        "par": (parallel_loop(), steps),
        "vec1": (vector_loop(1), steps),
        "vec64": (vector_loop(64), half),
    }
    if not args.no_256:
        loops["vec256"] = (vector_loop(256), max(steps // 5, 2 * EPISODE))
    t = _median_times(loops, reps)
    t_mpe, t_ref, t_par, t1, t64 = (t[k] for k in ("mpe2", "ref", "par", "vec1", "vec64"))
    k = MPE2_KW
    rows = [  # (label, seconds per env step, worlds)
        (
            f"mpe2 simple_world_comm, {k['num_adversaries']}+{k['num_good']} agents, "
            f"{k['num_obstacles']} obst, {k['num_forests']} forests, {k['num_food']} food "
            "(parallel_env, dicts)",
            t_mpe,
            1,
        ),
        ("per-entity openai reference, prediction (physics + walls only)", t_ref, 1),
        ("ours: SceneParallelEnv prediction, 1 world (dicts)", t_par, 1),
        ("ours: VectorEnv prediction, 1 world (arrays, obs + rewards)", t1, 1),
        ("ours: VectorEnv prediction, 64 worlds", t64, 64),
    ]
    if "vec256" in t:
        rows.append(("ours: VectorEnv prediction, 256 worlds", t["vec256"], 256))

    warn = " (WARNING: numpy was imported before they were set)" if _NUMPY_WAS_LOADED else ""
    print(f"numpy {np.__version__}, BLAS/OpenMP threads pinned to 1 via env vars{warn}")
    print(
        f"median of {reps} interleaved repetitions after a warm-up; episodes reset every "
        f"{EPISODE} steps (counted in)\n"
    )
    w = max(len(r[0]) for r in rows)
    print(f"{'what':<{w}}  {'us/step':>9}  {'world-steps/s':>13}  {'mpe2 / this':>11}")
    print(f"{'':<{w}}  {'':>9}  {'':>13}  {'(per world)':>11}")
    for label, sec, n in rows:
        print(f"{label:<{w}}  {sec * 1e6:>9.1f}  {n / sec:>13,.0f}  {t_mpe / (sec / n):>10.1f}x")
    print()
    speedup = t_mpe / t1
    rate64 = 64 / t64
    print(
        f"target 1: prediction at 1 world >= 20x faster than mpe2 4+4: "
        f"{speedup:.1f}x -> {'met' if speedup >= 20 else 'MISSED'}"
    )
    print(
        f"target 2: >= 30,000 world-steps/s at 64 worlds: {rate64:,.0f} -> "
        f"{'met' if rate64 >= 30_000 else 'MISSED'}"
    )
    print(
        f"(for scale: per-entity reference / ours at 1 world = {t_ref / t1:.1f}x; "
        f"PettingZoo dict wrapper overhead = {(t_par - t1) * 1e6:.0f} us/step)"
    )


if __name__ == "__main__":
    main()
