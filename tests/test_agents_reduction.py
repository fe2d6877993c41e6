"""MPT-NCE with alpha=1, delta=0, beta=1, phi=0 (default target form) IS MADDPG.

REPRODUCIBILITY.md's general rule: the same losses, gradients and updated weights on the
same batch and seed, exactly (``torch.equal``, no tolerance), for every D10 / D11
variant and both update orders.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from agents import MADDPG, MPTNCE, AgentLayout, MADDPGConfig, MAModel, MPTNCEConfig, MultiAgent
from agents.batch import Noise
from tests.reference.maddpg_per_agent import random_batch

OBS_DIMS = [6, 8, 6, 8]
REDUCED = dict(alpha=1.0, delta=0.0, beta=1.0, phi=0.0, target_form="discounted")


def pair(mptnce: MPTNCEConfig, cfg: MADDPGConfig):
    layout = AgentLayout(OBS_DIMS, 5)
    models = []
    for own in (False, mptnce.own_q == "local"):
        m = MAModel(layout, cfg.hidden, own_critic=own)
        m.reset_parameters(torch.Generator().manual_seed(7))  # own critics come last
        models.append(m)
    return layout, MADDPG(models[0], cfg), MPTNCE(models[1], cfg, mptnce)


def shared_params(maddpg: MADDPG, mptnce: MPTNCE):
    """Every MADDPG tensor and its MPT-NCE twin: online, target, Adam moments."""
    for a, b in ((maddpg.model, mptnce.model), (maddpg.target_model, mptnce.target_model)):
        own = dict(b.named_parameters())
        for name, p in a.named_parameters():
            yield name, p, own[name]
    for name, opt in maddpg.optimizers().items():
        twin = mptnce.optimizers()[name]
        for i, (m, v) in enumerate(zip(opt.exp_avg, opt.exp_avg_sq, strict=True)):
            yield f"{name}.m{i}", m, twin.exp_avg[i]
            yield f"{name}.v{i}", v, twin.exp_avg_sq[i]


@pytest.mark.parametrize(
    ("own_q", "lookahead", "order"),
    list(
        itertools.product(
            ("local", "masked", "none"), ("lookahead", "none"), ("simultaneous", "sequential")
        )
    ),
)
def test_reduced_mptnce_is_exactly_maddpg(own_q, lookahead, order) -> None:
    cfg = MADDPGConfig(hidden=32, update_order=order)
    mptnce = MPTNCEConfig(**REDUCED, own_q=own_q, policy_lookahead=lookahead)
    layout, maddpg, mpt = pair(mptnce, cfg)
    gen = torch.Generator().manual_seed(8)
    for _ in range(3):
        batch = random_batch(layout, 4, 64, gen)
        noise = mpt.draw_noise(4, 64, gen)
        plain = Noise(target=noise.target, actor=noise.actor)  # MADDPG draws no lookahead
        if order == "simultaneous":
            s1, g1 = maddpg.compute_gradients(batch, plain)
            s2, g2 = mpt.compute_gradients(batch, noise)
            for name, grad in g1.items():
                assert torch.equal(grad, g2[name]), name
            assert set(g2) - set(g1) == (
                {f"own{g}.{k}" for g in (0, 1) for k in ("w1", "b1", "w2", "b2", "w3", "b3")}
                if own_q == "local"
                else set()
            )
        s1, s2 = maddpg.learn(batch, plain), mpt.learn(batch, noise)
        for key in ("actor_loss", "critic_loss", "q", "target"):
            assert torch.equal(getattr(s1, key), getattr(s2, key)), key
    for name, a, b in shared_params(maddpg, mpt):
        assert torch.equal(a, b), name


def test_table3_mptnce_is_not_maddpg() -> None:
    """The check above can fail: with Table 3's coefficients the two differ at once."""
    layout, maddpg, mpt = pair(MPTNCEConfig(), MADDPGConfig(hidden=32))
    gen = torch.Generator().manual_seed(8)
    batch = random_batch(layout, 4, 64, gen)
    noise = mpt.draw_noise(4, 64, gen)
    s1 = maddpg.learn(batch, Noise(target=noise.target, actor=noise.actor))
    s2 = mpt.learn(batch, noise)
    assert not torch.allclose(s1.target, s2.target)
    assert not torch.allclose(s1.actor_loss, s2.actor_loss)


@pytest.mark.parametrize("own_q", ["local", "masked"])
def test_each_coefficient_moves_only_its_own_equation(own_q) -> None:
    """alpha, delta enter only the critic target (Eq. 7); beta, phi only the actor (Eq. 9)."""
    base = dict(REDUCED, own_q=own_q)
    variants = {
        "base": base,
        "eq7": dict(base, alpha=0.8, delta=0.2),
        "eq9": dict(base, beta=0.8, phi=0.2),
    }
    stats = {}
    for name, kw in variants.items():
        layout, _, mpt = pair(MPTNCEConfig(**kw), MADDPGConfig(hidden=32))
        gen = torch.Generator().manual_seed(9)
        batch = random_batch(layout, 4, 64, gen)
        stats[name] = mpt.learn(batch, mpt.draw_noise(4, 64, gen))
    b, e7, e9 = stats["base"], stats["eq7"], stats["eq9"]
    assert torch.equal(b.actor_loss, e7.actor_loss) and not torch.equal(b.target, e7.target)
    assert torch.equal(b.target, e9.target) and not torch.equal(b.actor_loss, e9.actor_loss)


def test_reduced_agents_with_one_seed_act_and_learn_identically() -> None:
    """Through MultiAgent: same seed, same stored data -> same actions, losses, weights.
    (policy_lookahead='none' draws no extra noise, so the two noise streams coincide.)"""
    cfg = MADDPGConfig(hidden=32, batch_size=32, buffer_size=500, learn_start=64, learn_every=4)
    mptnce = MPTNCEConfig(**REDUCED, own_q="local", policy_lookahead="none")
    a, b = MultiAgent(OBS_DIMS, 5, cfg, seed=3), MultiAgent(OBS_DIMS, 5, cfg, mptnce, seed=3)
    rng = np.random.default_rng(0)
    rounds = 0
    for _ in range(120):
        obs = [rng.standard_normal((2, d)).astype(np.float32) for d in OBS_DIMS]
        nxt = [rng.standard_normal((2, d)).astype(np.float32) for d in OBS_DIMS]
        act_a, act_b = a.act(obs), b.act(obs)
        np.testing.assert_array_equal(act_a, act_b)
        rew, done = rng.standard_normal((2, 4)), rng.random((2, 4)) < 0.05
        for agent in (a, b):
            agent.store(obs, act_a, rew, nxt, done)
        sa, sb = a.step_learn(), b.step_learn()
        assert (sa is None) == (sb is None)
        if sa is not None:
            rounds += 1
            assert torch.equal(sa.actor_loss, sb.actor_loss)
            assert torch.equal(sa.critic_loss, sb.critic_loss)
    assert rounds > 10
    for name, x, y in shared_params(a.algorithm, b.algorithm):
        assert torch.equal(x, y), name


def test_mptnce_is_two_overrides():
    # the paper's change is Eq. 7 and Eq. 9; everything else is MADDPG's machinery
    from agents.mptnce import MPTNCE

    own = {k for k, v in vars(MPTNCE).items() if callable(v) and not k.startswith("__")}
    assert own == {"critic_target", "actor_objective"}
    assert "__init__" in vars(MPTNCE)
