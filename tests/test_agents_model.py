"""Building blocks: layout, stacked networks, init, soft update, Gumbel sample, Adam, clip."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from agents import AgentLayout, MADDPGConfig, MAModel, StackedAdam, clip_grads_, soft_update
from agents.batch import gumbel_softmax, softmax
from agents.maddpg import MADDPG
from tests.reference.maddpg_per_agent import Actor, Critic, random_batch


def make_model(obs_dims, hidden=16, own=False, seed=0) -> MAModel:
    model = MAModel(AgentLayout(obs_dims, 5), hidden, own_critic=own)
    model.reset_parameters(torch.Generator().manual_seed(seed))
    return model


def test_layout_groups_agents_by_observation_size() -> None:
    layout = AgentLayout([6, 8, 6, 8, 9], 5)
    assert [(g.obs_dim, g.members) for g in layout.groups] == [(6, (0, 2)), (8, (1, 3)), (9, (4,))]
    assert layout.order == (0, 2, 1, 3, 4) and layout.position == (0, 2, 1, 3, 4)
    assert not layout.identity_order
    assert layout.obs_offset == (0, 6, 14, 20, 28) and layout.obs_total == 37
    assert layout.joint_dim == 37 + 25
    assert layout.obs_rows(layout.groups[0]) == list(range(0, 6)) + list(range(14, 20))
    scene = AgentLayout([36] * 4 + [34] * 4, 5)  # the prediction scene
    assert scene.identity_order and [g.size for g in scene.groups] == [4, 4]
    assert scene.joint_dim == 4 * 36 + 4 * 34 + 8 * 5


def test_xavier_uniform_per_agent_and_zero_biases() -> None:
    model = make_model([36, 36, 34], hidden=64)
    for stack in model.stacks():
        for layer in (1, 2, 3):
            w, b = getattr(stack, f"w{layer}"), getattr(stack, f"b{layer}")
            bound = math.sqrt(6.0 / (w.shape[1] + w.shape[2]))  # fan_in, fan_out of one layer
            assert torch.all(b == 0)
            assert w.abs().max() <= bound
            for g in range(w.shape[0]):  # each agent's slice is U(-bound, bound)
                assert w[g].abs().max() > 0.95 * bound
                assert abs(w[g].std().item() - bound / math.sqrt(3)) < 0.1 * bound
            if w.shape[0] > 1:
                assert not torch.equal(w[0], w[1])


def test_stacked_networks_equal_per_agent_modules() -> None:
    obs_dims = [6, 8, 6]
    model = make_model(obs_dims, own=True)
    layout = model.layout
    gen = torch.Generator().manual_seed(1)
    obs = [torch.randn(32, d, generator=gen) for d in obs_dims]
    act = [torch.softmax(torch.randn(32, 5, generator=gen), -1) for _ in obs_dims]
    per_group = [torch.stack([obs[i] for i in g.members]) for g in layout.groups]
    logits = model.policy(per_group)
    joint = torch.cat(obs + act, dim=1)
    q = model.value(joint.expand(3, -1, -1))
    for i, d in enumerate(obs_dims):
        state = model.agent_state(i)
        actor, critic = Actor(d, 5, 16), Critic(layout.joint_dim, 16)
        for net, prefix in ((actor, "actor"), (critic, "critic")):
            for layer in (1, 2, 3):
                fc = getattr(net, f"fc{layer}")
                fc.weight.data.copy_(state[f"{prefix}/fc{layer}/w"].T)
                fc.bias.data.copy_(state[f"{prefix}/fc{layer}/b"])
        g = layout.groups[layout.group_of[i]]
        torch.testing.assert_close(logits[g.index][layout.position[i] - g.start], actor(obs[i]))
        torch.testing.assert_close(q[layout.position[i]], critic(obs, act))


@pytest.mark.parametrize("shared", [False, True])
def test_split_first_layer_equals_the_concatenated_input(shared: bool) -> None:
    model = make_model([6, 8, 6])
    alg = MADDPG(model, MADDPGConfig(hidden=16))
    layout = model.layout
    batch = random_batch(layout, 3, 16, torch.Generator().manual_seed(2), shared=shared)
    w1, b1 = model.critic.w1, model.critic.b1
    pre = alg.critic_first_layer(w1, b1, batch.obs, batch.act)
    for p in range(3):
        q = 0 if shared else p
        obs = [
            batch.obs[layout.group_of[i]][
                q, :, layout.position[i] - layout.groups[layout.group_of[i]].start
            ]
            for i in range(3)
        ]
        act = [batch.act[q, :, layout.position[i]] for i in range(3)]
        expected = torch.cat(obs + act, 1) @ w1[p] + b1[p]
        torch.testing.assert_close(pre[p], expected, rtol=1e-5, atol=1e-5)


def test_soft_update_matches_numpy_and_touches_only_its_rows() -> None:
    gen = torch.Generator().manual_seed(3)
    target = [torch.randn(4, 3, 2, generator=gen), torch.randn(4, 2, generator=gen)]
    online = [torch.randn(4, 3, 2, generator=gen), torch.randn(4, 2, generator=gen)]
    before = [t.numpy().copy() for t in target]
    decay = 0.99
    soft_update(target, online, decay, slice(1, 3))
    for t, t0, o in zip(target, before, online, strict=True):
        expected = t0.copy()
        expected[1:3] = decay * t0[1:3] + (1 - decay) * o.numpy()[1:3]
        np.testing.assert_allclose(t.numpy(), expected, rtol=0, atol=1e-7)
        np.testing.assert_array_equal(t.numpy()[[0, 3]], t0[[0, 3]])
    soft_update(target, online, 0.0)  # decay 0: a copy (PARL's hard sync)
    for t, o in zip(target, online, strict=True):
        assert torch.equal(t, o)


def test_gumbel_softmax_is_parls_formula() -> None:
    gen = torch.Generator().manual_seed(4)
    logits = torch.randn(64, 5, generator=gen, dtype=torch.float64)
    u = torch.empty(64, 5, dtype=torch.float64).uniform_(1e-4, 1 - 1e-4, generator=gen)
    z = logits.numpy() - np.log(-np.log(u.numpy()))
    expected = np.exp(z) / np.exp(z).sum(-1, keepdims=True)
    np.testing.assert_allclose(gumbel_softmax(logits, u).numpy(), expected, rtol=1e-12)


def test_softmax_and_its_gradient_equal_torchs() -> None:
    z = torch.randn(7, 3, 5, dtype=torch.float64, generator=torch.Generator().manual_seed(5)) * 4
    z1, z2 = z.clone().requires_grad_(), z.clone().requires_grad_()
    w = torch.randn(7, 3, 5, dtype=torch.float64)
    (softmax(z1) * w).sum().backward()
    (torch.softmax(z2, -1) * w).sum().backward()
    # the written-out path (learning: autograd on) against torch's kernel
    torch.testing.assert_close(softmax(z1).detach(), torch.softmax(z, -1), rtol=1e-14, atol=1e-15)
    big = torch.randn(2000, 5, dtype=torch.float64, generator=torch.Generator().manual_seed(6))
    torch.testing.assert_close(softmax(big), torch.softmax(big, -1), rtol=1e-14, atol=1e-15)
    torch.testing.assert_close(z1.grad, z2.grad, rtol=1e-12, atol=1e-14)


def test_stacked_adam_is_torch_adam_per_agent() -> None:
    gen = torch.Generator().manual_seed(6)
    stacked = torch.randn(3, 4, 5, generator=gen)
    singles = [torch.nn.Parameter(stacked[i].clone()) for i in range(3)]
    opts = [torch.optim.Adam([p], lr=0.01, betas=(0.9, 0.999), eps=1e-8) for p in singles]
    mine = StackedAdam([stacked], 0.01, (0.9, 0.999), 1e-8)
    for _ in range(5):
        g = torch.randn(3, 4, 5, generator=gen) * 1e-3
        mine.step([g])
        for i, (p, opt) in enumerate(zip(singles, opts, strict=True)):
            p.grad = g[i].clone()
            opt.step()
    for i, p in enumerate(singles):
        assert torch.equal(stacked[i], p.detach()), f"agent {i}"  # the same arithmetic
    # Stepping one agent at a time (sequential order) leaves the others untouched.
    before = stacked.clone()
    mine.step([torch.ones(1, 4, 5)], slice(1, 2))
    assert mine.steps == [5, 6, 5]
    assert torch.equal(stacked[[0, 2]], before[[0, 2]]) and not torch.equal(stacked[1], before[1])
    # Unequal step counts: per-agent bias correction.
    mine.step([torch.full((3, 4, 5), 0.5)])
    singles[1].grad = torch.ones(4, 5)
    opts[1].step()
    for i, p in enumerate(singles):
        p.grad = torch.full((4, 5), 0.5)
        opts[i].step()
        torch.testing.assert_close(stacked[i], p.detach(), rtol=0, atol=1e-7)


def test_per_tensor_clip_is_paddles_rule_and_global_is_torchs() -> None:
    gen = torch.Generator().manual_seed(7)
    grads = [torch.randn(3, 6, 4, generator=gen), torch.randn(3, 4, generator=gen) * 0.05]
    clipped = [g.clone() for g in grads]
    clip_grads_(clipped, 0.5, "per_tensor")
    for g, c in zip(grads, clipped, strict=True):
        for a in range(3):  # Paddle's clip_by_norm on each agent's tensor separately
            norm = np.linalg.norm(g[a].numpy())
            expected = g[a].numpy() * (0.5 / norm if norm > 0.5 else 1.0)
            np.testing.assert_allclose(c[a].numpy(), expected, rtol=1e-6, atol=1e-8)
    clipped = [g.clone() for g in grads]
    clip_grads_(clipped, 0.5, "global")
    for a in range(3):
        params = [torch.nn.Parameter(torch.zeros_like(g[a])) for g in grads]
        for p, g in zip(params, grads, strict=True):
            p.grad = g[a].clone()
        torch.nn.utils.clip_grad_norm_(params, 0.5)
        for p, c in zip(params, clipped, strict=True):
            torch.testing.assert_close(c[a], p.grad, rtol=1e-6, atol=1e-8)


def test_agent_state_round_trip_and_shape_check() -> None:
    model, other = make_model([6, 8, 6], own=True, seed=0), make_model([6, 8, 6], own=True, seed=1)
    for i in range(3):
        other.load_agent_state(i, model.agent_state(i))
    for a, b in zip(model.parameters(), other.parameters(), strict=True):
        assert torch.equal(a, b)
    state = model.agent_state(1)
    assert state["actor/fc1/w"].shape == (8, 16)  # Paddle's [in, out]
    state["actor/fc1/w"] = state["actor/fc1/w"].T
    with pytest.raises(ValueError, match=r"agent 1 actor/fc1/w: shape \(16, 8\) != \(8, 16\)"):
        other.load_agent_state(1, state)
