"""Config defaults are PARL's numbers and Table 3's; bad values fail before training."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from agents import (
    MADDPG,
    MPTNCE,
    AgentLayout,
    MADDPGConfig,
    MAModel,
    MPTNCEConfig,
    MultiAgent,
    OptimConfig,
)


def test_defaults_are_parl_numbers_and_table3() -> None:
    c, o, m = MADDPGConfig(), OptimConfig(), MPTNCEConfig()
    # docs/parl-maddpg.md "Numbers" and D1-D4, D8, D14, D15
    assert (o.actor_lr, o.critic_lr, o.adam_betas, o.adam_eps) == (0.01, 0.01, (0.9, 0.999), 1e-8)
    assert (o.grad_clip, o.clip_mode) == (0.5, "per_tensor")
    assert (c.gamma, c.tau, c.batch_size, c.buffer_size) == (0.95, 0.01, 1024, 100_000)
    assert (c.learn_start, c.learn_every, c.hidden) == (25_600, 100, 64)
    assert (c.logit_reg, c.gumbel_eps) == (1e-3, 1e-4)
    assert (c.target_action, c.truncation_as_done, c.independent_indices) == ("sample", False, True)
    assert c.update_order == "simultaneous" and c.device == "cpu" and c.optim == o
    # Table 3 and D9-D11
    assert (m.alpha, m.delta, m.beta, m.phi) == (0.8, 0.2, 0.8, 0.2)
    assert (m.target_form, m.own_q, m.policy_lookahead) == ("discounted", "local", "lookahead")


@pytest.mark.parametrize(
    ("make", "field", "allowed"),
    [
        (lambda: MPTNCEConfig(target_form="foo"), "target_form",
         "'discounted', 'literal' or 'joint_discounted'"),
        (lambda: MPTNCEConfig(own_q="global"), "own_q", "'local', 'masked' or 'none'"),
        (lambda: MPTNCEConfig(policy_lookahead="yes"), "policy_lookahead", "'lookahead' or 'none'"),
        (lambda: MPTNCEConfig(alpha=1.5), "alpha", "less than or equal to 1"),
        (lambda: MPTNCEConfig(phi=-0.1), "phi", "greater than or equal to 0"),
        (lambda: MPTNCEConfig(beta=float("nan")), "beta", "finite number"),
        (lambda: OptimConfig(actor_lr=-0.01), "actor_lr", "greater than 0"),
        (lambda: OptimConfig(critic_lr=0), "critic_lr", "greater than 0"),
        (lambda: OptimConfig(clip_mode="norm"), "clip_mode", "'per_tensor' or 'global'"),
        (lambda: OptimConfig(adam_betas=(0.9, 1.0)), "adam_betas.1", "less than 1"),
        (lambda: MADDPGConfig(gamma=1.2), "gamma", "less than or equal to 1"),
        (lambda: MADDPGConfig(batch_size=0), "batch_size", "greater than or equal to 1"),
        (lambda: MADDPGConfig(batch_size=True), "batch_size", "valid integer"),
        (lambda: MADDPGConfig(learn_every=2.5), "learn_every", "valid integer"),
        (lambda: MADDPGConfig(hidden="64"), "hidden", "valid integer"),
        (lambda: MADDPGConfig(tau="0.1"), "tau", "valid number"),
        (lambda: MADDPGConfig(update_order="random"), "update_order",
         "'simultaneous' or 'sequential'"),
        (lambda: MADDPGConfig(target_action="argmax"), "target_action", "'sample' or 'greedy'"),
        (lambda: MADDPGConfig(device="tpu"), "device", "cuda:"),
        (lambda: MADDPGConfig(truncation_as_done="no"), "truncation_as_done", "valid boolean"),
        (lambda: MADDPGConfig(truncation_as_done=1), "truncation_as_done", "valid boolean"),
    ],
)  # fmt: skip
def test_bad_values_fail_with_a_message_naming_field_value_and_choices(make, field, allowed):
    with pytest.raises(ValidationError) as err:
        make()
    (problem,) = err.value.errors()
    assert ".".join(map(str, problem["loc"])) == field
    assert allowed in problem["msg"] and repr(problem["input"]) in str(err.value)


def test_cross_field_rule_names_both_fields() -> None:
    with pytest.raises(ValueError, match=r"learn_start must be <= buffer_size \(100\), got 200"):
        MADDPGConfig(learn_start=200, buffer_size=100)


def test_an_int_is_a_valid_real_and_is_kept_as_given() -> None:
    c = MADDPGConfig(gamma=1, optim=OptimConfig(adam_betas=[0, 0.5]))
    assert c.gamma == 1 and type(c.gamma) is int and c.optim.adam_betas == (0, 0.5)
    assert type(MADDPGConfig(gamma=np.float64(0.5)).gamma) is float


def test_configs_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        MADDPGConfig().gamma = 0.5  # type: ignore[misc]


def test_from_dict_round_trips_and_rejects_unknown_keys() -> None:
    c = MADDPGConfig(gamma=0.9, optim=OptimConfig(actor_lr=1e-3, clip_mode="global"))
    assert MADDPGConfig.from_dict(c.to_dict()) == c
    m = MPTNCEConfig(alpha=1.0, own_q="masked")
    assert MPTNCEConfig.from_dict(m.to_dict()) == m
    with pytest.raises(ValueError, match=r"lr\n  Unexpected keyword argument"):
        MADDPGConfig.from_dict({"lr": 0.1})
    with pytest.raises(ValueError, match=r"optim.betas\n  Unexpected keyword argument"):
        MADDPGConfig.from_dict({"optim": {"betas": [0.9, 0.99]}})
    with pytest.raises(ValueError, match=r"optim.actor_lr\n  Input should be greater than 0"):
        MADDPGConfig.from_dict({"optim": {"actor_lr": -1.0}})


def test_bad_shapes_fail_before_any_network_is_built() -> None:
    with pytest.raises(ValueError, match=r"obs_dims\[1\] must be a positive integer, got 0"):
        MultiAgent([4, 0])
    with pytest.raises(ValueError, match="obs_dims must name at least one agent"):
        AgentLayout([])
    with pytest.raises(ValueError, match="act_dim must be an integer >= 2, got 1"):
        MultiAgent([4, 4], act_dim=1)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        MultiAgent([4, 4], seed=-1)
    with pytest.raises(ValueError, match="config must be a MADDPGConfig"):
        MultiAgent([4, 4], config=MPTNCEConfig())  # type: ignore[arg-type]


def test_mptnce_refuses_a_model_that_does_not_match_own_q() -> None:
    model = MAModel(AgentLayout([4, 6]), hidden=8, own_critic=False)
    with pytest.raises(ValueError, match=r"own_q='local' needs MAModel\(\.\.\., own_critic=True\)"):
        MPTNCE(model, MADDPGConfig(), MPTNCEConfig(own_q="local"))
    MPTNCE(model, MADDPGConfig(), MPTNCEConfig(own_q="masked"))  # fine without
    MADDPG(model, MADDPGConfig())


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the no-CUDA message")
def test_cuda_without_cuda_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match=r"device='cuda' requested but torch.cuda.is_available"):
        MultiAgent([4, 4], config=MADDPGConfig(device="cuda"))


def test_mptnce_learn_refuses_a_supplied_target_and_missing_lookahead_noise() -> None:
    agent = MultiAgent([3, 4], config=MADDPGConfig(hidden=8, batch_size=4), mptnce=MPTNCEConfig())
    rng = np.random.default_rng(0)
    obs = [rng.standard_normal((8, d)).astype(np.float32) for d in (3, 4)]
    agent.store(obs, agent.act(obs), np.zeros((8, 2)), obs, np.zeros((8, 2), bool))
    batch = agent.replay.gather(agent.replay.sample_indices(2, 4))
    noise = agent.algorithm.draw_noise(2, 4, agent.learn_generator)
    with pytest.raises(ValueError, match="target_q must be None"):
        agent.algorithm.learn(batch, noise, target_q=torch.zeros(2, 4))
    noise.lookahead = None
    with pytest.raises(ValueError, match="needs Noise.lookahead"):
        agent.algorithm.learn(batch, noise)
    with pytest.raises(ValueError, match="needs Noise.lookahead"):
        agent.algorithm.compute_gradients(batch, noise)
