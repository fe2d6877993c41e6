"""The paper's Table 2, one episode of every world: act, step, store, learn. The one loop
that training (``reproduce/run/train.py``) and the speed benchmarks (``tests/benchmarks/``)
run, so what is timed is what trains."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def run_episode(
    agent,
    env,
    on_learn: Callable | None = None,
    clock: Callable[[str], None] | None = None,
) -> np.ndarray:
    """One episode of ``env``'s worlds under ``agent`` (exploring, learning on PARL's
    cadence); returns each world's per-agent return ``[W, A]`` (float64).

    ``on_learn(stats)`` is called after each learn round; ``clock(phase)`` (benchmarks)
    after each phase of a step: ``start``, ``act``, ``env``, ``store``, ``learn``.
    """
    obs = env.reset()
    total = np.zeros((env.n_worlds, env.n_agents))
    for _ in range(env.max_cycles):
        if clock:
            clock("start")
        act = agent.act(obs, explore=True)  # (b): A_t = pi(S_t), a Gumbel sample
        if clock:
            clock("act")
        next_obs, rew, term, trunc, _ = env.step(env_actions(env, act))
        if clock:
            clock("env")
        agent.store(obs, act, rew, next_obs, term, trunc)  # (c): into D
        if clock:
            clock("store")
        stats = agent.step_learn()  # (d): every 100 transitions once D is warm
        if clock:
            clock("learn")
        if stats is not None and on_learn is not None:
            on_learn(stats)
        total += rew
        obs = next_obs
    return total


def env_actions(env, act: np.ndarray):
    """The learner's padded actions ``[W, A, act_dim]`` as ``env.step`` takes them: the
    array itself, or per-agent arrays at each agent's own size where sizes differ
    (``simple_world_comm``'s leader moves and speaks: 9 entries, the others 5)."""
    dims = env.action_dims
    if all(d == act.shape[-1] for d in dims):
        return act
    return [act[:, i, :d] for i, d in enumerate(dims)]
