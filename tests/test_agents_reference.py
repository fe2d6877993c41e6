"""Batched = plain: the stacked-weight code gives the per-agent reference's update.

The reference (``tests/reference/maddpg_per_agent.py``) is one ``nn.Module`` per network
in PARL's loop. Both start from the same weights and see the same minibatches and Gumbel
uniforms.

Why float64 for the weights after Adam: Adam's first steps are ``lr·g/(|g| + ε)``, so an
entry whose gradient is near ε (≈1e-8, a nearly dead ReLU unit) turns float32 rounding
of g — which differs between a batched and a per-agent matmul — into weight differences
up to ~1e-4 (PARL's own fixture README shows the same effect between Paddle float32
and float64). The update math is therefore compared in float64, where both agree to
~1e-13 and the assertion is 1e-9; in float32 the losses and the clipped gradients (what
Adam is fed) are compared to 1e-6.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from agents import MADDPG, MPTNCE, AgentLayout, MADDPGConfig, MAModel, MPTNCEConfig, OptimConfig
from tests.reference.maddpg_per_agent import (
    PerAgentMADDPG,
    copy_to_reference,
    random_batch,
    unpack,
    weight_diffs,
)

NON_CONTIGUOUS = [6, 8, 6]  # agents 0 and 2 share a stack: position order != agent order
SCENE_LIKE = [5, 5, 7, 7]
# simple_world_comm's shape in small: a leader that moves and speaks (9), two adversaries
# of the leader's observation size (5), two good agents (5)
WORLD_COMM_LIKE = ([10, 10, 10, 7, 7], [9, 5, 5, 5, 5])
# the 9-wide agent between two 5-wide ones of its observation size: position order
# [0, 2, 1] != agent order, so the padded action slots are permuted too
MIXED_NON_CONTIGUOUS = ([6, 6, 6], [5, 9, 5])
MPTNCE_VARIANTS = [
    MPTNCEConfig(target_form=t, own_q=o, policy_lookahead=p)
    for t, o, p in itertools.product(
        ("discounted", "literal", "joint_discounted"),
        ("local", "masked", "none"),
        ("lookahead", "none"),
    )
]


def build(obs_dims, cfg, mptnce, dtype, seed=1, act_dims=5):
    layout = AgentLayout(obs_dims, act_dims)
    model = MAModel(layout, cfg.hidden, own_critic=mptnce is not None and mptnce.own_q == "local")
    model.reset_parameters(torch.Generator().manual_seed(seed))
    model.to(dtype)
    alg = MADDPG(model, cfg) if mptnce is None else MPTNCE(model, cfg, mptnce)
    ref = PerAgentMADDPG(obs_dims, act_dims, cfg, mptnce, dtype=dtype)
    copy_to_reference(alg, ref)
    return layout, alg, ref


def run_rounds(obs_dims, cfg, mptnce, rounds=2, batch=48, dtype=torch.float64, seed=2, act_dims=5):
    layout, alg, ref = build(obs_dims, cfg, mptnce, dtype, act_dims=act_dims)
    gen = torch.Generator().manual_seed(seed)
    shared = not cfg.independent_indices
    n = len(obs_dims)
    for _ in range(rounds):
        b = random_batch(layout, n, batch, gen, dtype, shared=shared)
        noise = alg.draw_noise(n, batch, gen, shared=shared)
        mine = alg.learn(b, noise)
        theirs = ref.learn(*unpack(layout, b, noise), order=cfg.update_order)
        for key in ("actor_loss", "critic_loss", "own_critic_loss"):
            if key in theirs:
                np.testing.assert_allclose(
                    getattr(mine, key).numpy(), theirs[key], rtol=0, atol=1e-9
                )
    return alg, ref


def label(m):
    return "MADDPG" if m is None else f"{m.target_form}-{m.own_q}-{m.policy_lookahead}"


@pytest.mark.parametrize("order", ["simultaneous", "sequential"])
@pytest.mark.parametrize("mptnce", [None, *MPTNCE_VARIANTS], ids=label)
def test_batched_equals_per_agent_reference_float64(mptnce, order) -> None:
    cfg = MADDPGConfig(hidden=32, update_order=order)
    alg, ref = run_rounds(NON_CONTIGUOUS, cfg, mptnce)
    diffs = weight_diffs(alg, ref)
    assert max(diffs.values()) < 1e-9, diffs


@pytest.mark.parametrize("shape", [WORLD_COMM_LIKE, MIXED_NON_CONTIGUOUS], ids=["wc", "perm"])
@pytest.mark.parametrize("order", ["simultaneous", "sequential"])
@pytest.mark.parametrize(
    "mptnce",
    [None, MPTNCEConfig(), MPTNCEConfig(own_q="masked"), MPTNCEConfig(policy_lookahead="none")],
    ids=label,
)
def test_batched_equals_per_agent_with_mixed_action_sizes(shape, order, mptnce) -> None:
    """Per-agent action sizes (simple_world_comm's leader): the padded batched learner
    gives the reference's update, every agent's networks at its own size."""
    obs_dims, act_dims = shape
    cfg = MADDPGConfig(hidden=32, update_order=order)
    alg, ref = run_rounds(obs_dims, cfg, mptnce, act_dims=act_dims)
    for g, actor in zip(alg.layout.groups, alg.model.actors, strict=True):
        assert actor.w3.shape[-1] == g.act_dim == act_dims[g.members[0]]
        assert {act_dims[i] for i in g.members} == {g.act_dim}
    diffs = weight_diffs(alg, ref)
    assert max(diffs.values()) < 1e-9, diffs


@pytest.mark.parametrize("target", ["sample", "greedy"])
@pytest.mark.parametrize("shared", [False, True], ids=["own-indices", "shared-indices"])
def test_mixed_action_sizes_with_other_settings(shared, target) -> None:
    cfg = MADDPGConfig(hidden=32, independent_indices=not shared, target_action=target)
    alg, ref = run_rounds(*WORLD_COMM_LIKE[:1], cfg, MPTNCEConfig(), act_dims=WORLD_COMM_LIKE[1])
    diffs = weight_diffs(alg, ref)
    assert max(diffs.values()) < 1e-9, diffs


@pytest.mark.parametrize(
    "cfg",
    [
        MADDPGConfig(hidden=32, independent_indices=False),
        MADDPGConfig(hidden=32, independent_indices=False, update_order="sequential"),
        MADDPGConfig(hidden=32, target_action="greedy"),
        MADDPGConfig(hidden=32, optim=OptimConfig(clip_mode="global", actor_lr=3e-3)),
        MADDPGConfig(hidden=32, gamma=0.2817, tau=0.05, logit_reg=0.0),
    ],
    ids=["shared-indices", "shared-sequential", "greedy-D14", "global-clip-D1", "other-numbers"],
)
@pytest.mark.parametrize("mptnce", [None, MPTNCEConfig()], ids=label)
def test_batched_equals_reference_for_other_settings(cfg, mptnce) -> None:
    alg, ref = run_rounds(SCENE_LIKE, cfg, mptnce)
    diffs = weight_diffs(alg, ref)
    assert max(diffs.values()) < 1e-9, diffs


def _double(x):
    if isinstance(x, tuple):
        return tuple(t.double() for t in x)
    return x if x is None or not isinstance(x, torch.Tensor) else x.double()


@pytest.mark.parametrize(
    "shape",
    [([12, 12, 10, 10], 5), ([34, 34, 34, 34, 28, 28], [9, 5, 5, 5, 5, 5])],
    ids=["scene-like", "world-comm"],
)
@pytest.mark.parametrize("mptnce", [None, MPTNCEConfig(), MPTNCEConfig(own_q="masked")], ids=label)
def test_float32_losses_and_gradients_equal_the_exact_values(mptnce, shape) -> None:
    """Prediction-scene-like widths (and simple_world_comm's, with the leader's 9-wide
    action) in float32: the losses and clipped gradients (what Adam is fed) equal, to
    1e-6, the reference's computed in float64 from the same float32 weights and inputs.
    (The float32 reference itself is off by up to ~1e-5 here, in one agent's actor
    gradient, so it is not the yardstick.)"""
    obs_dims, act_dims = shape
    n = len(obs_dims)
    cfg = MADDPGConfig(hidden=64)
    layout, alg, _ = build(obs_dims, cfg, mptnce, torch.float32, act_dims=act_dims)
    ref = PerAgentMADDPG(obs_dims, act_dims, cfg, mptnce, dtype=torch.float64)
    copy_to_reference(alg, ref)
    gen = torch.Generator().manual_seed(3)
    batch = random_batch(layout, n, 256, gen)
    noise = alg.draw_noise(n, 256, gen)
    stats, grads = alg.compute_gradients(batch, noise)
    batch64 = type(batch)(**{k: _double(v) for k, v in vars(batch).items()})
    noise64 = type(noise)(**{k: _double(v) for k, v in vars(noise).items()})
    exact = ref.gradients(*unpack(layout, batch64, noise64))
    nets = {"actor": "actor", "critic": "critic", "own_critic": "own"}
    checked = 0
    for i, t in enumerate(exact):
        g = layout.groups[layout.group_of[i]]
        assert abs(stats.actor_loss[i].item() - t["actor_loss"]) < 1e-6
        assert abs(stats.critic_loss[i].item() - t["critic_loss"]) < 1e-6
        for key, value in t.items():
            if not key.startswith("grad/"):
                continue
            _, net, layer, kind = key.split("/")
            stack = "critic" if net == "critic" else f"{nets[net]}{g.index}"
            row = layout.position[i] if net == "critic" else layout.position[i] - g.start
            mine = grads[f"{stack}.{kind}{layer[2]}"][row].double()
            torch.testing.assert_close(mine, value, rtol=0, atol=1e-6, msg=f"agent {i} {key}")
            checked += 1
    assert checked == n * 6 * (3 if mptnce is not None and mptnce.own_q == "local" else 2)


def test_the_update_order_matters_so_the_order_tests_can_fail() -> None:
    """Sequential and simultaneous differ (by the j < k target actions), and each matches
    only the reference run in its own order."""
    obs_dims = NON_CONTIGUOUS
    cfg_seq = MADDPGConfig(hidden=32, update_order="sequential")
    cfg_sim = MADDPGConfig(hidden=32, update_order="simultaneous")
    a_seq, _ = run_rounds(obs_dims, cfg_seq, None)
    a_sim, _ = run_rounds(obs_dims, cfg_sim, None)
    differ = [
        (a - b).abs().max().item()
        for a, b in zip(a_seq.model.parameters(), a_sim.model.parameters(), strict=True)
    ]
    assert max(differ) > 1e-6
    # A batched sequential run against a reference run simultaneously is caught.
    layout, alg, ref = build(obs_dims, cfg_seq, None, torch.float64)
    gen = torch.Generator().manual_seed(2)
    for _ in range(2):
        b = random_batch(layout, 3, 48, gen, torch.float64)
        noise = alg.draw_noise(3, 48, gen)
        alg.learn(b, noise)
        ref.learn(*unpack(layout, b, noise), order="simultaneous")
    assert max(weight_diffs(alg, ref).values()) > 1e-6
    # In one round, agent 0 (first in PARL's loop, so no updated targets to read) is the
    # same in both orders; the agents after it are not.
    one_seq, _ = run_rounds(obs_dims, cfg_seq, None, rounds=1)
    one_sim, _ = run_rounds(obs_dims, cfg_sim, None, rounds=1)
    for agent, same in ((0, True), (1, False), (2, False)):
        s0, s1 = one_seq.model.agent_state(agent), one_sim.model.agent_state(agent)
        equal = all(torch.allclose(s0[k], s1[k], rtol=0, atol=1e-12) for k in s0)
        assert equal == same, agent
