"""Equal to PARL: our batched ``MADDPG.learn`` reproduces PARL 2.2.1's on Paddle 2.6.2.

Fixture (``tests/fixtures/parl/``, see its README): produced once by
``make_parl_reference.py`` with **PARL 2.2.1 on PaddlePaddle 2.6.2 (CPU)** — the
functions ``parl.algorithms.MADDPG.learn`` (→ ``_actor_learn``, ``_critic_learn``,
``sync_target``; Gumbel sample in ``MADDPG.sample`` via ``SoftCategoricalDistribution``
with the ``paddle.uniform`` draw replaced by stored uniforms), Paddle's ``Adam`` with
``ClipGradByNorm(0.5)`` and ``Model.sync_weights_to``. Three agents of observation sizes
8, 10 and 12 (each its own stack here), act_dim 5, hidden 64, batch 256; each agent
learns twice from its initial weights on one batch with a supplied target Q.

This test needs no Paddle: it loads the stored initial weights, batch, target Q and
uniforms into our ``MADDPG`` and compares updated online and target weights and both
losses after the first and the second learn call (the second checks Adam's state).
The float64 re-run (same start, one documented substitution of Paddle's missing
float64 clip kernel) is matched to 1e-10; the float32 file to 1e-5, except at the two
entries (of ~90,000) where PARL's own float32 and float64 runs part by ~1.1e-5.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from agents import MADDPG, AgentLayout, MADDPGConfig, MAModel, OptimConfig
from agents.batch import Batch, Noise

FIXTURES = Path(__file__).parent / "fixtures" / "parl"
NETS = ("actor", "critic", "target_actor", "target_critic")


def load(name: str) -> dict[str, np.ndarray]:
    path = FIXTURES / name
    if not path.exists():
        pytest.skip(f"PARL fixture {path} is absent (made by make_parl_reference.py)")
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def shape_of(z: dict[str, np.ndarray]) -> tuple[list[int], list[int]]:
    """The fixture's agents: observation and action sizes, agent order."""
    n = sum(1 for k in z if k.startswith("obs"))
    return [z[f"obs{j}"].shape[1] for j in range(n)], [z[f"act{j}"].shape[1] for j in range(n)]


def _padded(x: torch.Tensor, width: int, fill: float) -> torch.Tensor:
    return torch.nn.functional.pad(x, (0, width - x.shape[-1]), value=fill)


def run_parl_case(z: dict[str, np.ndarray], dtype: torch.dtype, optim: OptimConfig | None = None):
    """Our MADDPG on the fixture's inputs: per learn call, (stats, weights by PARL name)."""
    assert str(z["meta/parl_version"]) == "2.2.1" and str(z["meta/paddle_version"]) == "2.6.2"
    b = z["obs0"].shape[0]
    obs_dims, act_dims = shape_of(z)
    agents = len(obs_dims)
    layout = AgentLayout(obs_dims, act_dims)
    a = layout.act_dim
    # PARL's numbers are the defaults: lr 0.01, tau 0.01, clip 0.5 per tensor, Adam eps 1e-8
    cfg = MADDPGConfig(batch_size=b, optim=optim or OptimConfig())
    model = MAModel(layout, hidden=64)
    for k in range(agents):
        model.load_agent_state(k, {n: z[f"k{k}/init/{n}"] for n in _names("actor", "critic")})
    model.to(dtype)
    alg = MADDPG(model, cfg)  # target = deep copy, hard-synced (PARL's sync_target(0))

    def t(x):
        return torch.as_tensor(x, dtype=dtype)

    assert layout.identity_order  # agents of one stack are adjacent: position = agent order
    obs = tuple(
        torch.stack([t(z[f"obs{j}"]) for j in g.members], dim=1)[None] for g in layout.groups
    )
    batch = Batch(  # one minibatch for all learners; actions padded with 0 to the widest
        obs=obs,
        act=torch.stack([_padded(t(z[f"act{j}"]), a, 0.0) for j in range(agents)], dim=1)[None],
        rew=torch.zeros(agents, b, dtype=dtype),
        next_obs=obs,  # unused: the target is supplied
        done=torch.zeros(agents, b, dtype=dtype),
        shared=True,
    )
    target_q = torch.stack([t(z[f"k{k}/target_q"]) for k in range(agents)])
    out = []
    for suffix in ("", "2"):
        u = torch.stack([_padded(t(z[f"k{k}/gumbel_u{suffix}"]), a, 0.5) for k in range(agents)])
        noise = Noise(target=torch.full((1, b, agents, a), 0.5, dtype=dtype), actor=u)
        stats = alg.learn(batch, noise, target_q=target_q)
        weights = {}
        for k in range(agents):
            online, target = model.agent_state(k), alg.target_model.agent_state(k)
            for n in _names("actor", "critic"):
                weights[f"k{k}/{n}"] = online[n].clone()
                weights[f"k{k}/target_{n}"] = target[n].clone()
        out.append((stats, weights))
    return out


def _names(*nets: str) -> list[str]:
    return [f"{net}/fc{layer}/{p}" for net in nets for layer in (1, 2, 3) for p in ("w", "b")]


def compare(calls, z, atol, loose=None, loose_atol: float | None = 5e-5, agents=None):
    """Assert every loss and weight within ``atol`` of fixture ``z``; entries flagged in
    ``loose`` (same keys, boolean masks) only within ``loose_atol`` (None: not compared).
    ``calls`` may hold the first learn call only; ``agents``: which (default all).
    Returns the worst difference over the compared entries."""
    worst = 0.0
    assert len(calls) in (1, 2), len(calls)  # the first learn call, or both
    agents = range(len(shape_of(z)[0])) if agents is None else agents
    for call, (stats, weights) in zip(("after", "after2"), calls, strict=False):
        suffix = "" if call == "after" else "2"
        for k in agents:
            for loss in ("actor_loss", "critic_loss"):
                expected = float(z[f"k{k}/{loss}{suffix}"])
                got = getattr(stats, loss)[k].item()
                assert abs(got - expected) <= atol, f"{call} k{k} {loss}: {got} vs {expected}"
            for net in NETS:
                for n in _names(net.replace("target_", "")):
                    key = f"k{k}/{call}/{net}/{n.split('/', 1)[1]}"
                    diff = np.abs(weights[f"k{k}/{net}" + n[n.index("/") :]].numpy() - z[key])
                    tol = np.full(diff.shape, atol)
                    if loose is not None:
                        tol[loose[key]] = np.inf if loose_atol is None else loose_atol
                        diff = np.where(np.isinf(tol), 0.0, diff)
                    assert np.all(diff <= tol), f"{key}: max |diff| {diff.max():.3g}"
                    worst = max(worst, float(diff.max()))
    return worst


def test_maddpg_learn_matches_parl_float64() -> None:
    """Same start, float64 throughout: our update is PARL's to 1e-10."""
    z = load("maddpg_learn_reference_f64.npz")
    assert compare(run_parl_case(z, torch.float64), z, atol=1e-10) < 1e-10


def test_maddpg_learn_matches_parl_float32() -> None:
    """PARL exactly as shipped (float32), two learn calls, three agents (obs 8, 10, 12).

    Our float32 update is within 1e-5 of PARL's exact (float64) update everywhere. Against
    PARL's float32 output it is within 1e-5 except at entries where Adam's first step is
    not saturated (|g| ≲ 1e-9, so float32 rounding of g moves the weight by ~1e-5): those
    are the entries where PARL's own float32 and float64 runs differ by more than 5e-6;
    the fixture README names one, k0 actor fc1/w[2, 27]. There the bound is 5e-5.
    """
    z32, z64 = load("maddpg_learn_reference.npz"), load("maddpg_learn_reference_f64.npz")
    calls = run_parl_case(z32, torch.float32)
    compare(calls, z64, atol=1e-5)
    loose = {k: np.abs(z32[k] - z64[k]) > 5e-6 for k in z32 if "/after" in k}
    n_loose = sum(int(m.sum()) for m in loose.values())
    assert 0 < n_loose <= 4, n_loose  # a handful of ill-conditioned entries, not a blanket
    compare(calls, z32, atol=1e-5, loose=loose)


def test_parity_check_is_sensitive() -> None:
    """The comparison can fail: the global-norm clip of PARL's torch twin misses Paddle's
    per-tensor clip on the float64 fixture (its README: 1.6e-4 after call 1)."""
    z = load("maddpg_learn_reference_f64.npz")
    (_, weights), _ = run_parl_case(z, torch.float64, OptimConfig(clip_mode="global"))
    worst = max(
        np.abs(weights[f"k{k}/{n}"].numpy() - z[f"k{k}/after/{n}"]).max()
        for k in range(3)
        for n in _names("critic")
    )
    assert worst > 1e-6


WORLD_COMM = "maddpg_learn_reference_world_comm"


def test_mixed_action_sizes_match_parl_float64() -> None:
    """simple_world_comm's shape (six agents; the leader's action 9 wide, the others 5;
    the three adversaries in one stack): float64 throughout, PARL's update to 1e-10."""
    z = load(f"{WORLD_COMM}_f64.npz")
    assert shape_of(z) == ([34, 34, 34, 34, 28, 28], [9, 5, 5, 5, 5, 5])
    assert compare(run_parl_case(z, torch.float64), z, atol=1e-10) < 1e-10


def test_mixed_action_sizes_match_parl_float32() -> None:
    """The same case with PARL as shipped (float32). One learn step: every loss, and every
    weight where float32 determines it, within 1e-5 of PARL's float32 output.

    Float32 does not determine a weight whose gradient is ~1e-9 (a hidden unit alive in
    a few batch rows): Adam's first step is ±lr by the gradient's sign, which float32
    rounding can flip. PARL's own float32 and float64 runs part (by more than 5e-6) at 45
    such online weights, 44 in agent 2's actor and one in agent 1's critic, and at 9 of
    their targets (fixture README); they are left out, and must stay that rare (54 of
    about 310,000 entries). The second call is compared for the agents the first left
    fully determined."""
    z32, z64 = load(f"{WORLD_COMM}.npz"), load(f"{WORLD_COMM}_f64.npz")
    calls = run_parl_case(z32, torch.float32)
    undetermined = {k: np.abs(z32[k] - z64[k]) > 5e-6 for k in z32 if "/after/" in k}
    assert 0 < sum(int(m.sum()) for m in undetermined.values()) <= 60
    compare(calls[:1], z32, atol=1e-5, loose=undetermined, loose_atol=None)
    clean = [k for k in range(6) if not any(m.any() for key, m in undetermined.items()
                                            if key.startswith(f"k{k}/"))]  # fmt: skip
    assert clean == [0, 3, 4, 5]
    later = {k: np.abs(z32[k] - z64[k]) > 5e-6 for k in z32 if "/after" in k}
    compare(calls, z32, atol=1e-5, loose=later, agents=clean)
