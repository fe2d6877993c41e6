"""MultiAgent: acting, storing, the learn cadence, the joint replay, devices."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents import JointReplay, MADDPGConfig, MPTNCEConfig, MultiAgent
from tests.reference.maddpg_per_agent import Actor

SMALL = MADDPGConfig(hidden=16, batch_size=8, buffer_size=64, learn_start=20, learn_every=5)


def random_step(agent: MultiAgent, rng: np.random.Generator, worlds: int = 1):
    dims, n = agent.layout.obs_dims, agent.layout.n_agents
    obs = [rng.standard_normal((worlds, d)).astype(np.float32) for d in dims]
    nxt = [rng.standard_normal((worlds, d)).astype(np.float32) for d in dims]
    return obs, agent.act(obs), rng.standard_normal((worlds, n)), nxt, np.zeros((worlds, n), bool)


def test_act_returns_agent_order_actions_for_every_world() -> None:
    obs_dims = [6, 8, 6]  # agents 0 and 2 share a stack
    agent = MultiAgent(obs_dims, 5, SMALL, seed=1)
    rng = np.random.default_rng(0)
    obs = [rng.standard_normal((4, d)).astype(np.float32) for d in obs_dims]
    greedy, sample = agent.act(obs, explore=False), agent.act(obs)
    assert greedy.shape == sample.shape == (4, 3, 5) and greedy.dtype == np.float32
    np.testing.assert_allclose(sample.sum(-1), 1.0, atol=1e-6)
    assert np.all(sample > 0)
    np.testing.assert_array_equal(greedy, agent.act(obs, explore=False))  # deterministic
    assert not np.array_equal(sample, agent.act(obs))  # fresh Gumbel noise each call
    for i, d in enumerate(obs_dims):  # each agent's own actor, in agent order
        state = agent.algorithm.model.agent_state(i)
        actor = Actor(d, 5, 16)
        for layer in (1, 2, 3):
            getattr(actor, f"fc{layer}").weight.data.copy_(state[f"actor/fc{layer}/w"].T)
            getattr(actor, f"fc{layer}").bias.data.copy_(state[f"actor/fc{layer}/b"])
        expected = torch.softmax(actor(torch.from_numpy(obs[i])), -1).detach().numpy()
        np.testing.assert_allclose(greedy[:, i], expected, rtol=1e-5, atol=1e-6)


def test_acting_copy_follows_learning() -> None:
    agent = MultiAgent([3, 4], 5, SMALL, seed=2)
    rng = np.random.default_rng(1)
    probe = [rng.standard_normal((1, d)).astype(np.float32) for d in (3, 4)]
    before = agent.act(probe, explore=False)
    for _ in range(30):
        agent.store(*random_step(agent, rng))
        agent.step_learn()
    assert agent.learn_rounds > 0
    after = agent.act(probe, explore=False)
    assert not np.allclose(before, after)
    x = [torch.from_numpy(probe[0])[None], torch.from_numpy(probe[1])[None]]
    with torch.no_grad():
        logits = torch.cat(agent.algorithm.model.policy(x))[:, 0]
    np.testing.assert_allclose(after[0], torch.softmax(logits, -1).numpy(), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda a, o: a.act(o[:1]), r"obs_list must hold one array per agent \(2\), got 1"),
        (
            lambda a, o: a.act([o[0], o[0]]),
            r"obs_list\[1\] must have shape \[envs, 4\], got \(2, 3\)",
        ),
        (
            lambda a, o: a.act([o[0][0], o[1]]),
            r"obs_list\[0\] must have shape \[envs, 3\], got \(3,\)",
        ),
        (lambda a, o: a.act([o[0], o[1][:1]]), r"obs_list\[1\] has 1 worlds, obs_list\[0\] has 2"),
        (
            lambda a, o: a.store(
                o, np.zeros((2, 2, 4)), np.zeros((2, 2)), o, np.zeros((2, 2), bool)
            ),
            r"actions must have shape \[2, 2, 5\] \[envs, agents, act_dim\], got \(2, 2, 4\)",
        ),
        (
            lambda a, o: a.store(
                o, np.zeros((2, 2, 5)), np.zeros((2, 3)), o, np.zeros((2, 2), bool)
            ),
            r"rewards must have shape \[2, 2\] \[envs, agents\], got \(2, 3\)",
        ),
        (
            lambda a, o: a.store(
                o, np.zeros((2, 2, 5)), np.zeros((2, 2)), [o[1], o[0]], np.zeros((2, 2))
            ),
            r"next_obs_list\[0\] must have shape \[envs, 3\]",
        ),
        (
            lambda a, o: a.store(o, np.zeros((2, 2, 5)), np.zeros((2, 2)), o, np.zeros(2, bool)),
            r"terminated must have shape \[2, 2\]",
        ),
    ],
)
def test_mismatched_shapes_are_clear_errors(call, message) -> None:
    agent = MultiAgent([3, 4], 5, SMALL)
    obs = [np.zeros((2, 3), np.float32), np.zeros((2, 4), np.float32)]
    with pytest.raises(ValueError, match=message):
        call(agent, obs)
    assert len(agent.replay) == 0


def test_learn_cadence_is_parls_with_one_world() -> None:
    """PARL: learn when the step count is a multiple of learn_every and the memory holds
    MORE than learn_start transitions (learn_start=20, learn_every=5: steps 25, 30, ...)."""
    agent = MultiAgent([3, 4], 5, SMALL, seed=0)
    rng = np.random.default_rng(2)
    learned_at = []
    for step in range(1, 41):
        agent.store(*random_step(agent, rng))
        if agent.step_learn() is not None:
            learned_at.append(step)
    assert learned_at == [25, 30, 35, 40]
    assert agent.env_steps == 40 and agent.learn_rounds == 4 and agent.learn_checks == 8


def test_learn_cadence_counts_transitions_over_worlds() -> None:
    """4 worlds: one round per 5 stored transitions, as with one world (20 steps after
    warm-up = 80 transitions = 16 rounds), run as they fall due."""
    agent = MultiAgent([3, 4], 5, SMALL, seed=0)
    rng = np.random.default_rng(3)
    rounds = []
    for _ in range(25):
        before = agent.learn_rounds
        agent.store(*random_step(agent, rng, worlds=4))
        agent.step_learn()
        rounds.append(agent.learn_rounds - before)
    # 100 transitions; due at 5, 10, ..., 100; memory > 20 from the 6th call (24 rows) on.
    assert agent.env_steps == 100 and sum(rounds) == 100 // 5 - 4
    assert rounds[:5] == [0, 0, 0, 0, 0] and set(rounds[6:]) == {0, 1}


def test_replay_is_a_ring_buffer_and_gathers_exact_rows() -> None:
    agent = MultiAgent([2, 3, 2], 5, MADDPGConfig(hidden=8, buffer_size=10, learn_start=0))
    rows = []
    for t in range(13):  # wraps around a 10-row buffer
        obs = [np.full((1, d), t + 0.1 * i, np.float32) for i, d in enumerate((2, 3, 2))]
        nxt = [x + 100 for x in obs]
        act = np.full((1, 3, 5), t, np.float32) + np.arange(3)[None, :, None]
        rew = np.array([[t, -t, 2 * t]], np.float32)
        agent.store(obs, act, rew, nxt, np.array([[t % 2 == 0, False, True]]))
        rows.append(t)
    replay = agent.replay
    assert len(replay) == 10 and replay.ptr == 3
    idx = np.array([[0, 3, 9], [1, 2, 3], [5, 5, 5]])  # storage rows; row 0 holds t=10
    batch = replay.gather(idx)
    t_of_row = {r: (r + 10 if r < 3 else r) for r in range(10)}
    layout = agent.layout
    for k in range(3):  # learner at position k = agent layout.order[k]
        agent_k = layout.order[k]
        for j, r in enumerate(idx[k]):
            t = t_of_row[r]
            for i in range(3):
                g = layout.groups[layout.group_of[i]]
                got = batch.obs[g.index][k, j, layout.position[i] - g.start]
                np.testing.assert_allclose(got.numpy(), t + 0.1 * i)
                np.testing.assert_allclose(
                    batch.next_obs[g.index][k, j, layout.position[i] - g.start].numpy(),
                    t + 0.1 * i + 100,
                )
                np.testing.assert_allclose(batch.act[k, j, layout.position[i]].numpy(), t + i)
            assert batch.rew[k, j].item() == [t, -t, 2 * t][agent_k]
            assert batch.done[k, j].item() == float([t % 2 == 0, False, True][agent_k])
    assert rows


def test_storing_worlds_together_equals_storing_them_one_by_one() -> None:
    """4 worlds per call (the tensor path when a call wraps the ring, in place otherwise)
    leave the same rows as one world per call (always in place)."""
    cfg = MADDPGConfig(hidden=8, buffer_size=10, learn_start=0)
    together, alone = MultiAgent([2, 3, 2], 5, cfg), MultiAgent([2, 3, 2], 5, cfg)
    rng = np.random.default_rng(7)
    for _ in range(4):  # 16 rows into 10: the third call wraps, the fourth does not
        obs, act, rew, nxt, done = random_step(together, rng, worlds=4)
        done = rng.random(done.shape) < 0.5
        together.store(obs, act, rew, nxt, done)
        for w in range(4):
            one = slice(w, w + 1)
            alone.store([o[one] for o in obs], act[one], rew[one], [x[one] for x in nxt], done[one])
    assert together.replay.ptr == alone.replay.ptr == 6
    for a, b in zip(together.replay._arrays(), alone.replay._arrays(), strict=True):
        assert torch.equal(a, b)


def test_d15_truncation_bootstraps_unless_asked() -> None:
    rng = np.random.default_rng(4)
    for as_done, expected in ((False, 0.0), (True, 1.0)):
        cfg = MADDPGConfig(hidden=8, buffer_size=16, learn_start=0, truncation_as_done=as_done)
        agent = MultiAgent([3, 4], 5, cfg)
        obs, act, rew, nxt, term = random_step(agent, rng)
        agent.store(obs, act, rew, nxt, term, truncated=np.ones((1, 2), bool))
        assert agent.replay.done[0].tolist() == [expected, expected]


@pytest.mark.parametrize("independent", [True, False])
def test_independent_indices_draw_one_index_per_agent(independent) -> None:
    cfg = MADDPGConfig(
        hidden=8, batch_size=16, buffer_size=256, learn_start=0, independent_indices=independent
    )
    agent = MultiAgent([3, 4, 3], 5, cfg, seed=5)
    rng = np.random.default_rng(5)
    for _ in range(200):
        agent.store(*random_step(agent, rng))
    seen = []
    original = agent.replay.gather

    def spy(idx, learners=None):
        seen.append(np.array(idx))
        return original(idx, learners)

    agent.replay.gather = spy
    agent.learn()
    assert seen[0].shape == ((3, 16) if independent else (1, 16))
    if independent:
        assert not np.array_equal(seen[0][0], seen[0][1])


def test_seeds_make_runs_repeatable_and_distinct() -> None:
    def run(seed):
        agent = MultiAgent([3, 4], 5, SMALL, MPTNCEConfig(), seed=seed)
        rng = np.random.default_rng(6)
        out = []
        for _ in range(40):
            step = random_step(agent, rng)
            out.append(step[1])
            agent.store(*step)
            stats = agent.step_learn()
            if stats is not None:
                out.append(stats.critic_loss.numpy())
        return np.concatenate([x.ravel() for x in out])

    a, b, c = run(0), run(0), run(1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_joint_replay_refuses_empty_sampling() -> None:
    agent = MultiAgent([3, 4], 5, SMALL)
    assert isinstance(agent.replay, JointReplay)
    with pytest.raises(ValueError, match="empty replay memory"):
        agent.replay.sample_indices(2, 4)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_run_matches_cpu_layout() -> None:  # pragma: no cover - GPU only
    cfg = MADDPGConfig(
        hidden=16, batch_size=8, buffer_size=64, learn_start=20, learn_every=5, device="cuda"
    )
    agent = MultiAgent([3, 4], 5, cfg, MPTNCEConfig(), seed=0)
    cpu = MultiAgent([3, 4], 5, SMALL, MPTNCEConfig(), seed=0)
    for a, b in zip(
        agent.algorithm.model.parameters(), cpu.algorithm.model.parameters(), strict=True
    ):
        assert a.device.type == "cuda" and torch.equal(a.cpu(), b)  # same init on every device
    rng = np.random.default_rng(7)
    for _ in range(40):
        agent.store(*random_step(agent, rng))
        agent.step_learn()
    assert agent.learn_rounds == 4
    assert agent.act([np.zeros((2, 3), np.float32), np.zeros((2, 4), np.float32)]).shape == (
        2,
        2,
        5,
    )
