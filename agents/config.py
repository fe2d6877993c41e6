"""Typed, validated configuration of the learners (MADDPG and MPT-NCE).

Every default is PARL's MADDPG number (``docs/parl-maddpg.md``) or the paper's
Table 3 value, read as REPRODUCIBILITY.md decides (IDs D1..D15 in the
field docstrings). Each number is written here once; the rest of ``agents/`` reads it
from these objects.

All configs are frozen dataclasses validated in ``__post_init__``: a bad value raises
``ValueError`` naming the field, the value and what is allowed, before any network or
buffer exists. ``from_dict`` builds a config from plain data (the pipeline's resolved
config) and rejects unknown keys.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Self

TARGET_FORMS = ("discounted", "literal", "joint_discounted")
OWN_Q_MODES = ("local", "masked", "none")
LOOKAHEAD_MODES = ("lookahead", "none")
CLIP_MODES = ("per_tensor", "global")
TARGET_ACTIONS = ("sample", "greedy")
UPDATE_ORDERS = ("simultaneous", "sequential")


def _fail(name: str, value: Any, allowed: str) -> None:
    raise ValueError(f"{name} must be {allowed}, got {value!r}")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        _fail(name, value, f"one of {choices}")


def _check_real(name: str, value: Any, lo: float, hi: float, lo_open: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        _fail(name, value, f"a real number in {'(' if lo_open else '['}{lo}, {hi}]")


def _check_int(name: str, value: Any, lo: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < lo:
        _fail(name, value, f"an integer >= {lo}")


class _FromDict:
    """``from_dict`` for the frozen configs below (nested configs are built recursively)."""

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Self:
        """Build the config from plain data; unknown keys raise ``ValueError``."""
        if not isinstance(data, dict):
            raise ValueError(f"{cls.__name__}.from_dict needs a dict, got {type(data).__name__}")
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ValueError(
                f"unknown {cls.__name__} key(s) {unknown}; allowed keys are {sorted(fields)}"
            )
        kwargs = {}
        for name, value in data.items():
            default = getattr(cls, "_nested", {}).get(name)
            if default is not None and isinstance(value, dict):
                value = default.from_dict(value)
            elif isinstance(value, list):
                value = tuple(value)
            kwargs[name] = value
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (round-trips through ``from_dict``)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


@dataclass(frozen=True)
class OptimConfig(_FromDict):
    """Adam and gradient clipping, shared by every actor and critic."""

    actor_lr: float = 0.01
    """Actor learning rate η of Eq. 10 (D3: PARL 2.0.x dygraph example; 1e-3 in PARL 1.x)."""
    critic_lr: float = 0.01
    """Critic learning rate η of Eq. 8 (D3); also the own-state critic's (D10)."""
    grad_clip: float = 0.5
    """Gradient-norm clip: Table 3's θ^u = θ^Q = 0.5 (D1, PARL's ``ClipGradByNorm(0.5)``)."""
    clip_mode: str = "per_tensor"
    """D1: 'per_tensor' clips each parameter tensor's gradient to norm ``grad_clip``
    separately (Paddle's ClipGradByNorm, faithful); 'global' clips one network's gradients
    by their joint norm (PARL's torch twin, ``clip_grad_norm_``)."""
    adam_betas: tuple[float, float] = (0.9, 0.999)
    """Adam β1, β2 (PARL: Paddle's defaults)."""
    adam_eps: float = 1e-8
    """Adam ε (PARL: Paddle's default)."""

    def __post_init__(self) -> None:
        _check_real("optim.actor_lr", self.actor_lr, 0.0, math.inf, lo_open=True)
        _check_real("optim.critic_lr", self.critic_lr, 0.0, math.inf, lo_open=True)
        _check_real("optim.grad_clip", self.grad_clip, 0.0, math.inf, lo_open=True)
        _check_choice("optim.clip_mode", self.clip_mode, CLIP_MODES)
        betas = self.adam_betas
        if not (isinstance(betas, tuple) and len(betas) == 2):
            _fail("optim.adam_betas", betas, "a pair (beta1, beta2)")
        for i, b in enumerate(betas):
            _check_real(f"optim.adam_betas[{i}]", b, 0.0, 1.0)
            if b == 1.0:
                _fail(f"optim.adam_betas[{i}]", b, "< 1")
        _check_real("optim.adam_eps", self.adam_eps, 0.0, math.inf, lo_open=True)


@dataclass(frozen=True)
class MADDPGConfig(_FromDict):
    """PARL's MADDPG, number by number (docs/parl-maddpg.md), plus the batching choices."""

    _nested = {"optim": OptimConfig}

    gamma: float = 0.95
    """Discount γ of Eq. 3 / Eq. 7. D2: Table 3's '3−e' is garbled; PARL's 0.95
    (the literal 3−e ≈ 0.2817 is the alternative)."""
    tau: float = 0.01
    """Soft-update coefficient τ (Table 3 and PARL): θ' ← (1−τ)θ' + τθ after every learn."""
    batch_size: int = 1024
    """Minibatch size per agent and learn round (D8, PARL)."""
    buffer_size: int = 100_000
    """Replay capacity in transitions (D8: PARL's 1e5 per agent; one joint ring buffer)."""
    learn_start: int = 25_600
    """Learning starts once the replay holds MORE than this many transitions (D8, PARL:
    ``rpm.size() <= batch_size * 25`` skips the update); first update at env step 25,700."""
    learn_every: int = 100
    """One learn round per this many env transitions (D4, PARL's ``global_train_step % 100``).
    Transitions are counted over all worlds, so E parallel worlds keep PARL's ratio of
    updates to stored transitions; with one world the rounds fall on PARL's exact steps."""
    hidden: int = 64
    """Width of both hidden layers of every actor and critic (D8, PARL: 64-64 ReLU)."""
    logit_reg: float = 1e-3
    """Weight of PARL's actor regulariser mean(logits²) (``act_reg * 1e-3``)."""
    gumbel_eps: float = 1e-4
    """Gumbel-softmax uniforms are drawn from U(eps, 1 − eps) (PARL's SoftCategorical)."""
    target_action: str = "sample"
    """D14: 'sample' uses the target actors' noisy Gumbel-softmax sample in the TD target
    (PARL); 'greedy' uses softmax(target logits) without noise."""
    truncation_as_done: bool = False
    """D15: False bootstraps through the time limit (truncation is not termination; the
    PARL 2.0.x / openai-MPE behaviour); True treats truncation as terminal (PARL 2.2.1)."""
    update_order: str = "simultaneous"
    """'simultaneous' (default, a documented deviation from PARL): every agent's update in a
    round uses the targets as they were at the start of the round, so all N agents update
    in one batched pass. 'sequential' is PARL's loop: agents update in index order and
    agent k's target actions use the already soft-updated target actors of agents j < k.
    The two differ only in those target actions (one soft update, τ = 0.01 of one Adam
    step), which is why the batched order is the default; see agents/algorithm.py."""
    independent_indices: bool = True
    """True (PARL, default): every agent draws its own minibatch index each round. False (a
    deviation, faster): one index shared by all agents, target actions once per round and
    one first-layer product for all critics."""
    device: str = "cpu"
    """Torch device for networks, replay storage and noise: 'cpu', 'cuda' or 'cuda:<n>'."""
    optim: OptimConfig = field(default_factory=OptimConfig)
    """Adam and clipping settings (D1, D3)."""

    def __post_init__(self) -> None:
        _check_real("gamma", self.gamma, 0.0, 1.0)
        _check_real("tau", self.tau, 0.0, 1.0, lo_open=True)
        _check_int("batch_size", self.batch_size, 1)
        _check_int("buffer_size", self.buffer_size, 1)
        _check_int("learn_start", self.learn_start, 0)
        _check_int("learn_every", self.learn_every, 1)
        _check_int("hidden", self.hidden, 1)
        _check_real("logit_reg", self.logit_reg, 0.0, math.inf)
        _check_real("gumbel_eps", self.gumbel_eps, 0.0, 0.5, lo_open=True)
        if self.gumbel_eps == 0.5:
            _fail("gumbel_eps", self.gumbel_eps, "< 0.5")
        _check_choice("target_action", self.target_action, TARGET_ACTIONS)
        if not isinstance(self.truncation_as_done, bool):
            _fail("truncation_as_done", self.truncation_as_done, "a bool")
        _check_choice("update_order", self.update_order, UPDATE_ORDERS)
        if not isinstance(self.independent_indices, bool):
            _fail("independent_indices", self.independent_indices, "a bool")
        dev = self.device
        if not isinstance(dev, str) or not (
            dev == "cpu" or dev == "cuda" or (dev.startswith("cuda:") and dev[5:].isdigit())
        ):
            _fail("device", dev, "'cpu', 'cuda' or 'cuda:<index>'")
        if not isinstance(self.optim, OptimConfig):
            _fail("optim", self.optim, "an OptimConfig")
        if self.learn_start > self.buffer_size:
            _fail("learn_start", self.learn_start, f"<= buffer_size ({self.buffer_size})")


@dataclass(frozen=True)
class MPTNCEConfig(_FromDict):
    """MPT-NCE's two modules (Section 3.2): Eq. 7 and Eq. 9 coefficients and their readings.

    With ``alpha=1, delta=0, beta=1, phi=0`` and ``target_form='discounted'`` MPT-NCE is
    exactly MADDPG (tests/test_agents_reduction.py).
    """

    alpha: float = 0.8
    """Eq. 7 discriminant parameter α, weight of the joint target Q'(S', A') (Table 3)."""
    delta: float = 0.2
    """Eq. 7 evaluation parameter δ, weight of the own-state target Q'(s', a') (Table 3)."""
    beta: float = 0.8
    """Eq. 9 mutation coefficient β, weight of Q(S, A) in the actor objective (Table 3)."""
    phi: float = 0.2
    """Eq. 9 target mutation coefficient φ, weight of Q'(S', A') (Table 3)."""
    target_form: str = "discounted"
    """D9, Eq. 7 target y_i: 'discounted' = r + γ(αQ'_joint + δQ'_own) (default);
    'literal' = r + αQ'_joint + δQ'_own (Eq. 7 as printed, no γ);
    'joint_discounted' = r + αγQ'_joint + δQ'_own. The (1 − done) mask applies to the
    bootstrapped part in every form."""
    own_q: str = "local"
    """D10, the own-state value Q'(s_{t+1}, a_{t+1}): 'local' = a second critic per agent
    Q_own(o_i, a_i) with its own target copy, trained by its own TD loss
    y = r_i + γQ'_own(o'_i, a'_i) with the same clip and critic lr (default); 'masked' =
    the joint target critic with every other agent's observation and action slots zeroed;
    'none' = no own-state term (δ is ignored)."""
    policy_lookahead: str = "lookahead"
    """D11, Eq. 9's φQ'(S', A') term: 'lookahead' = a'_i = π_i(o'_i) from agent i's ONLINE
    actor (Gumbel sample, gradient flows), other agents' a'_j from their target actors,
    scored by the frozen target critic (default); 'none' = the term is a constant."""

    def __post_init__(self) -> None:
        for name in ("alpha", "delta", "beta", "phi"):
            _check_real(f"mptnce.{name}", getattr(self, name), 0.0, 1.0)
        _check_choice("mptnce.target_form", self.target_form, TARGET_FORMS)
        _check_choice("mptnce.own_q", self.own_q, OWN_Q_MODES)
        _check_choice("mptnce.policy_lookahead", self.policy_lookahead, LOOKAHEAD_MODES)
