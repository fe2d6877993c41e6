"""Per-agent action sizes in ``MultiAgent`` (simple_world_comm's leader moves and speaks:
9 entries, the others 5): padded actions in and out, each agent's softmax at its own
size, checkpoints, and training on the real scene. The update math is checked against
the per-agent reference (``test_agents_reference.py``) and PARL
(``test_agents_parl_parity.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents import AgentLayout, MADDPGConfig, MPTNCEConfig, MultiAgent
from paper_env import VectorEnv
from reproduce.run.loop import env_actions, run_episode
from tests.reference.maddpg_per_agent import Actor

SMALL = MADDPGConfig(hidden=16, batch_size=8, buffer_size=64, learn_start=20, learn_every=5)
OBS, ACT = [6, 6, 6, 4], [5, 9, 5, 5]  # the 9-wide agent sits between two of its obs size


def _obs(rng, worlds=3):
    return [rng.standard_normal((worlds, d)).astype(np.float32) for d in OBS]


def test_actions_are_padded_and_each_agent_is_its_own_softmax() -> None:
    agent = MultiAgent(OBS, ACT, SMALL, seed=1)
    obs = _obs(np.random.default_rng(0))
    greedy, sample = agent.act(obs, explore=False), agent.act(obs)
    assert greedy.shape == sample.shape == (3, 4, 9)
    for i, a in enumerate(ACT):
        np.testing.assert_allclose(sample[:, i, :a].sum(-1), 1.0, atol=1e-6)
        assert np.all(sample[:, i, :a] > 0) and not sample[:, i, a:].any()
        state = agent.algorithm.model.agent_state(i)
        actor = Actor(OBS[i], a, 16)
        for layer in (1, 2, 3):
            getattr(actor, f"fc{layer}").weight.data.copy_(state[f"actor/fc{layer}/w"].T)
            getattr(actor, f"fc{layer}").bias.data.copy_(state[f"actor/fc{layer}/b"])
        expected = torch.softmax(actor(torch.from_numpy(obs[i])), -1).detach().numpy()
        np.testing.assert_allclose(greedy[:, i, :a], expected, rtol=1e-5, atol=1e-6)
        assert not greedy[:, i, a:].any()


def test_learning_stores_padded_actions_and_refuses_nonzero_padding() -> None:
    agent = MultiAgent(OBS, ACT, SMALL, MPTNCEConfig(), seed=2)
    rng = np.random.default_rng(1)
    for _ in range(30):
        obs, nxt = _obs(rng, 1), _obs(rng, 1)
        agent.store(obs, agent.act(obs), rng.standard_normal((1, 4)), nxt, np.zeros((1, 4), bool))
        agent.step_learn()
    assert agent.learn_rounds > 0
    bad = agent.act(obs)
    bad[0, 0, 7] = 0.1  # agent 0 acts with 5 entries
    with pytest.raises(ValueError, match=r"beyond an agent's own action size must be 0"):
        agent.store(obs, bad, np.zeros((1, 4)), nxt, np.zeros((1, 4), bool))


def test_checkpoint_keeps_the_per_agent_sizes(tmp_path) -> None:
    agent = MultiAgent(OBS, ACT, SMALL, seed=3)
    assert agent.state_dict()["act_dim"] == ACT
    assert MultiAgent(OBS, [5] * 4, SMALL).state_dict()["act_dim"] == 5  # old format kept
    agent.save(tmp_path / "c.pt")
    again = MultiAgent.from_checkpoint(tmp_path / "c.pt")
    assert again.layout == agent.layout
    obs = _obs(np.random.default_rng(2))
    np.testing.assert_array_equal(again.act(obs, explore=False), agent.act(obs, explore=False))
    with pytest.raises(ValueError, match="checkpoint act_dim"):
        MultiAgent(OBS, [5, 5, 9, 5], SMALL).load(tmp_path / "c.pt")


@pytest.mark.parametrize(
    ("act_dim", "message"),
    [
        ([5, 9], r"act_dim must be an integer >= 2 or a list of 4 such integers"),
        ([5, 9, 1, 5], r"act_dim\[2\] must be an integer >= 2, got 1"),
        ("5", r"act_dim must be an integer >= 2 or a list of 4"),
    ],
)
def test_bad_action_sizes_are_named(act_dim, message) -> None:
    with pytest.raises(ValueError, match=message):
        AgentLayout(OBS, act_dim)


def test_layout_groups_by_both_sizes_and_reads_each_action_once() -> None:
    layout = AgentLayout(OBS, ACT)
    assert [(g.obs_dim, g.act_dim, g.members) for g in layout.groups] == [
        (6, 5, (0, 2)),
        (6, 9, (1,)),
        (4, 5, (3,)),
    ]
    assert layout.joint_dim == sum(OBS) + sum(ACT)
    assert sorted(layout.act_rows()) == list(range(sum(OBS), layout.joint_dim))
    # padded [N, 9] block in position order (0, 2, 1, 3): agent 1's 9 entries are the third row
    assert layout.act_columns()[10:19] == list(range(18, 27))


def test_world_comm_trains_end_to_end() -> None:
    """The real scene: the leader's 9-vector reaches the env as move + say, and learning
    runs (with the learner's padded actions split per agent by ``env_actions``)."""
    env = VectorEnv("simple_world_comm", n_worlds=2, seed=0)
    assert env.action_dims == [9, 5, 5, 5, 5, 5]
    cfg = MADDPGConfig(hidden=16, batch_size=16, buffer_size=500, learn_start=60, learn_every=10)
    agent = MultiAgent(env.obs_dims, env.action_dims, cfg, MPTNCEConfig(), seed=0)
    rounds = []
    for _ in range(3):
        run_episode(agent, env, on_learn=rounds.append)
    assert agent.learn_rounds > 0 and len(rounds) > 0
    assert all(np.isfinite(s.critic_loss.numpy()).all() for s in rounds)
    act = agent.act(env.reset(), explore=False)
    split = env_actions(env, act)
    assert [a.shape[-1] for a in split] == env.action_dims
    env.step(split)
    np.testing.assert_allclose(env.state.comm[:, 0], act[:, 0, 5:9], rtol=1e-6)
