"""It learns: MADDPG and MPT-NCE solve a tiny chase task within a CI budget.

The task (pure numpy, no ``paper_env``): E worlds in [−1, 1]²; two chasers with
different observation sizes (agent 0: own position, offset to the goal — 4 numbers;
agent 1: the same plus the offset to agent 0 — 6 numbers) and one goal per episode.
A chaser moves ``0.1·(a₁ − a₂, a₃ − a₄)`` per step (MPE's reading of the 5-vector) and
gets −distance to the goal; episodes last 25 steps and end by truncation only.

A random policy scores about −26 per chaser and episode, the untrained greedy actors
about the same, going straight to the goal about −5. Each run trains for 30 episodes
× 8 worlds (6,000 transitions, 500 learn rounds of batch 64) and must gain at least 10.
Seeded: the result is the same on every run (−8 to −9 here, for every seed tried).
"""

from __future__ import annotations

import numpy as np
import pytest

from agents import MADDPGConfig, MPTNCEConfig, MultiAgent

CONFIG = MADDPGConfig(
    hidden=32, batch_size=64, buffer_size=20_000, learn_start=1000, learn_every=10
)  # PARL's lr, γ, τ, clip, regulariser; a smaller network, batch and warm-up


class Chase:
    obs_dims = (4, 6)

    def __init__(self, worlds: int, rng: np.random.Generator) -> None:
        self.e, self.rng = worlds, rng

    def reset(self) -> list[np.ndarray]:
        self.t = 0
        self.pos = self.rng.uniform(-1, 1, (self.e, 2, 2))
        self.goal = self.rng.uniform(-1, 1, (self.e, 2))
        return self.observe()

    def observe(self) -> list[np.ndarray]:
        offset = self.goal[:, None] - self.pos
        o0 = np.concatenate([self.pos[:, 0], offset[:, 0]], 1)
        o1 = np.concatenate([self.pos[:, 1], offset[:, 1], self.pos[:, 0] - self.pos[:, 1]], 1)
        return [o0.astype(np.float32), o1.astype(np.float32)]

    def step(self, act: np.ndarray):
        move = np.stack([act[..., 1] - act[..., 2], act[..., 3] - act[..., 4]], -1)
        self.pos = np.clip(self.pos + 0.1 * move, -1, 1)
        self.t += 1
        reward = -np.linalg.norm(self.goal[:, None] - self.pos, axis=-1)
        return self.observe(), reward, self.t >= 25


def mean_return(agent: MultiAgent | None, episodes: int = 20, seed: int = 123) -> np.ndarray:
    """Greedy (``explore=False``) return per chaser; a random policy when agent is None."""
    env, rng = Chase(episodes, np.random.default_rng(seed)), np.random.default_rng(seed)
    obs, total, done = env.reset(), 0.0, False
    while not done:
        if agent is None:
            act = rng.dirichlet(np.ones(5), (episodes, 2))
        else:
            act = agent.act(obs, explore=False)
        obs, reward, done = env.step(act)
        total = total + reward.sum(0)
    return total / episodes


def train(agent: MultiAgent, episodes: int, seed: int, worlds: int = 8) -> None:
    env = Chase(worlds, np.random.default_rng(seed))
    for _ in range(episodes):
        obs, done = env.reset(), False
        while not done:
            act = agent.act(obs)
            nxt, reward, done = env.step(act)
            truncated = np.full((worlds, 2), done)
            agent.store(obs, act, reward, nxt, np.zeros((worlds, 2), bool), truncated)
            agent.step_learn()
            obs = nxt


@pytest.mark.parametrize(
    "mptnce",
    [
        None,
        MPTNCEConfig(),  # Table 3 with the D9, D10, D11 defaults
        MPTNCEConfig(target_form="joint_discounted", own_q="masked", policy_lookahead="none"),
    ],
    ids=["MADDPG", "MPT-NCE-defaults", "MPT-NCE-alternatives"],
)
def test_learns_to_chase(mptnce) -> None:
    agent = MultiAgent(Chase.obs_dims, 5, CONFIG, mptnce, seed=0)
    before, random = mean_return(agent), mean_return(None)
    train(agent, episodes=30, seed=0)
    after = mean_return(agent)
    assert agent.learn_rounds == 500
    assert np.all(after > before + 10), (before, after)
    assert np.all(after > random + 10), (random, after)
