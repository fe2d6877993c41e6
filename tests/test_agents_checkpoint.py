"""Checkpoints resume a run bit for bit: weights, targets, Adam, replay, RNGs, counters."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents import MADDPGConfig, MPTNCEConfig, MultiAgent

CFG = MADDPGConfig(hidden=16, batch_size=16, buffer_size=100, learn_start=30, learn_every=4)
OBS_DIMS = [4, 6, 4]


def drive(agent: MultiAgent, steps: int, seed: int) -> list[np.ndarray]:
    """An env-free loop: random observations, the agent's own actions, 2 worlds."""
    rng = np.random.default_rng(seed)
    trace = []
    for _ in range(steps):
        obs = [rng.standard_normal((2, d)).astype(np.float32) for d in OBS_DIMS]
        nxt = [rng.standard_normal((2, d)).astype(np.float32) for d in OBS_DIMS]
        act = agent.act(obs)
        agent.store(obs, act, rng.standard_normal((2, 3)), nxt, rng.random((2, 3)) < 0.1)
        stats = agent.step_learn()
        trace.append(act)
        if stats is not None:
            trace.extend(v.numpy() for v in (stats.actor_loss, stats.critic_loss))
    return trace


def everything(agent: MultiAgent) -> dict[str, torch.Tensor]:
    out = dict(agent.algorithm.model.state_dict())
    out.update({"target." + k: v for k, v in agent.algorithm.target_model.state_dict().items()})
    for name, opt in agent.algorithm.optimizers().items():
        for i, (m, v) in enumerate(zip(opt.exp_avg, opt.exp_avg_sq, strict=True)):
            out[f"{name}.m{i}"], out[f"{name}.v{i}"] = m, v
    for i, x in enumerate(agent.replay._arrays()):
        out[f"replay{i}"] = x
    return out


@pytest.mark.parametrize("mptnce", [None, MPTNCEConfig()], ids=["MADDPG", "MPT-NCE"])
def test_resume_is_bit_for_bit(tmp_path, mptnce) -> None:
    straight = MultiAgent(OBS_DIMS, 5, CFG, mptnce, seed=11)
    first = drive(straight, 40, seed=1)
    rest = drive(straight, 40, seed=2)

    part = MultiAgent(OBS_DIMS, 5, CFG, mptnce, seed=11)
    first_again = drive(part, 40, seed=1)
    assert part.learn_rounds > 0
    path = tmp_path / "agent.pt"
    part.save(path)
    resumed = MultiAgent.from_checkpoint(path)
    del part
    rest_again = drive(resumed, 40, seed=2)

    for a, b in zip(first + rest, first_again + rest_again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert (resumed.env_steps, resumed.learn_checks, resumed.learn_rounds) == (
        straight.env_steps,
        straight.learn_checks,
        straight.learn_rounds,
    )
    mine, theirs = everything(straight), everything(resumed)
    assert set(mine) == set(theirs)
    for key, value in mine.items():
        assert torch.equal(value, theirs[key]), key
    for name, opt in straight.algorithm.optimizers().items():
        assert opt.steps == resumed.algorithm.optimizers()[name].steps


def test_load_into_an_existing_agent_and_refuse_a_different_config(tmp_path) -> None:
    agent = MultiAgent(OBS_DIMS, 5, CFG, seed=3)
    drive(agent, 20, seed=4)
    path = tmp_path / "a.pt"
    agent.save(path)
    twin = MultiAgent(OBS_DIMS, 5, CFG, seed=99)  # another seed: everything is overwritten
    twin.load(path)
    np.testing.assert_array_equal(drive(agent, 20, seed=5)[-1], drive(twin, 20, seed=5)[-1])
    other = MultiAgent(
        OBS_DIMS,
        5,
        MADDPGConfig(
            hidden=16, batch_size=16, buffer_size=100, learn_start=30, learn_every=4, gamma=0.9
        ),
    )
    with pytest.raises(ValueError, match="checkpoint config"):
        other.load(path)
    with pytest.raises(ValueError, match="checkpoint mptnce"):
        MultiAgent(OBS_DIMS, 5, CFG, MPTNCEConfig()).load(path)
    with pytest.raises(ValueError, match="checkpoint obs_dims"):
        MultiAgent([4, 6, 5], 5, CFG).load(path)
