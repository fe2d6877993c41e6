"""Typed, validated configuration of the learners (MADDPG and MPT-NCE).

Every default is PARL's MADDPG number (``docs/parl-maddpg.md``) or the paper's
Table 3 value, read as REPRODUCIBILITY.md decides (IDs D1..D15 in the
field docstrings). Each number is written here once; the rest of ``agents/`` reads it
from these objects.

All configs are frozen pydantic dataclasses: the annotations say what each field allows,
and a bad value raises ``pydantic.ValidationError`` (a ``ValueError``) naming the field,
the value and what is allowed, before any network or buffer exists. ``from_dict`` builds
a config from plain data (the pipeline's resolved config) and rejects unknown keys. The
scene configs (``paper_env.config``) and the run config (``reproduce.run.config``) are
built the same way.
"""

from __future__ import annotations

import dataclasses
from dataclasses import field
from typing import Annotated, Any, Literal, Self

from pydantic import ConfigDict, Field, Strict, StrictBool, TypeAdapter, WrapValidator
from pydantic.dataclasses import dataclass

TargetForm = Literal["discounted", "literal", "joint_discounted"]
OwnQ = Literal["local", "masked", "none"]
Lookahead = Literal["lookahead", "none"]
ClipMode = Literal["per_tensor", "global"]
TargetAction = Literal["sample", "greedy"]
UpdateOrder = Literal["simultaneous", "sequential"]


def _keep_int(value: Any, as_float: Any) -> Any:
    """An int given for a real is checked as a real but kept as given: the resolved config
    is hashed, and runs written before these classes were pydantic's kept their ints."""
    checked = as_float(value)
    return value if type(value) is int else checked


# Strict scalars: no bool or string for a number, no 2.5 for an int.
Real = Annotated[float, Strict(), Field(allow_inf_nan=False), WrapValidator(_keep_int)]
Positive = Annotated[Real, Field(gt=0)]
Unit = Annotated[Real, Field(ge=0, le=1)]
Beta = Annotated[Real, Field(ge=0, lt=1)]
Count = Annotated[int, Strict(), Field(ge=0)]
PositiveCount = Annotated[Count, Field(ge=1)]
Device = Annotated[str, Strict(), Field(pattern=r"^(cpu|cuda|cuda:\d+)$")]

CONFIG = ConfigDict(extra="forbid", use_attribute_docstrings=True)
"""How every config of this package (and of ``reproduce``) is validated: unknown fields
are errors, and each field's docstring becomes its description (``reproduce config
--describe``)."""


class FromDict:
    """Plain-data round trip for the frozen configs below (nested configs included)."""

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Self:
        """Build the config from plain data; unknown keys raise ``ValueError``."""
        return TypeAdapter(cls).validate_python(data)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (round-trips through ``from_dict``)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


@dataclass(frozen=True, config=CONFIG)
class OptimConfig(FromDict):
    """Adam and gradient clipping, shared by every actor and critic."""

    actor_lr: Positive = 0.01
    """Actor learning rate η of Eq. 10 (D3: PARL 2.0.x dygraph example; 1e-3 in PARL 1.x)."""
    critic_lr: Positive = 0.01
    """Critic learning rate η of Eq. 8 (D3); also the own-state critic's (D10)."""
    grad_clip: Positive = 0.5
    """Gradient-norm clip: Table 3's θ^u = θ^Q = 0.5 (D1, PARL's ``ClipGradByNorm(0.5)``)."""
    clip_mode: ClipMode = "per_tensor"
    """D1: 'per_tensor' clips each parameter tensor's gradient to norm ``grad_clip``
    separately (Paddle's ClipGradByNorm, faithful); 'global' clips one network's gradients
    by their joint norm (PARL's torch twin, ``clip_grad_norm_``)."""
    adam_betas: tuple[Beta, Beta] = (0.9, 0.999)
    """Adam β1, β2 (PARL: Paddle's defaults)."""
    adam_eps: Positive = 1e-8
    """Adam ε (PARL: Paddle's default)."""


@dataclass(frozen=True, config=CONFIG)
class MADDPGConfig(FromDict):
    """PARL's MADDPG, number by number (docs/parl-maddpg.md), plus the batching choices."""

    gamma: Unit = 0.95
    """Discount γ of Eq. 3 / Eq. 7. D2: Table 3's '3−e' is garbled; PARL's 0.95
    (the literal 3−e ≈ 0.2817 is the alternative)."""
    tau: Annotated[Unit, Field(gt=0)] = 0.01
    """Soft-update coefficient τ (Table 3 and PARL): θ' ← (1−τ)θ' + τθ after every learn."""
    batch_size: PositiveCount = 1024
    """Minibatch size per agent and learn round (D8, PARL)."""
    buffer_size: PositiveCount = 100_000
    """Replay capacity in transitions (D8: PARL's 1e5 per agent; one joint ring buffer)."""
    learn_start: Count = 25_600
    """Learning starts once the replay holds MORE than this many transitions (D8, PARL:
    ``rpm.size() <= batch_size * 25`` skips the update); first update at env step 25,700."""
    learn_every: PositiveCount = 100
    """One learn round per this many env transitions (D4, PARL's ``global_train_step % 100``).
    Transitions are counted over all worlds, so E parallel worlds keep PARL's ratio of
    updates to stored transitions; with one world the rounds fall on PARL's exact steps."""
    hidden: PositiveCount = 64
    """Width of both hidden layers of every actor and critic (D8, PARL: 64-64 ReLU)."""
    logit_reg: Annotated[Real, Field(ge=0)] = 1e-3
    """Weight of PARL's actor regulariser mean(logits²) (``act_reg * 1e-3``)."""
    gumbel_eps: Annotated[Real, Field(gt=0, lt=0.5)] = 1e-4
    """Gumbel-softmax uniforms are drawn from U(eps, 1 − eps) (PARL's SoftCategorical)."""
    target_action: TargetAction = "sample"
    """D14: 'sample' uses the target actors' noisy Gumbel-softmax sample in the TD target
    (PARL); 'greedy' uses softmax(target logits) without noise."""
    truncation_as_done: StrictBool = False
    """D15: False bootstraps through the time limit (truncation is not termination; the
    PARL 2.0.x / openai-MPE behaviour); True treats truncation as terminal (PARL 2.2.1)."""
    update_order: UpdateOrder = "simultaneous"
    """'simultaneous' (default, a documented deviation from PARL): every agent's update in a
    round uses the targets as they were at the start of the round, so all N agents update
    in one batched pass. 'sequential' is PARL's loop: agents update in index order and
    agent k's target actions use the already soft-updated target actors of agents j < k.
    The two differ only in those target actions (one soft update, τ = 0.01 of one Adam
    step), which is why the batched order is the default; see agents/maddpg.py."""
    independent_indices: StrictBool = True
    """True (PARL, default): every agent draws its own minibatch index each round. False (a
    deviation, faster): one index shared by all agents, target actions once per round and
    one first-layer product for all critics."""
    device: Device = "cpu"
    """Torch device for networks, replay storage and noise: 'cpu', 'cuda' or 'cuda:<n>'."""
    optim: OptimConfig = field(default_factory=OptimConfig)
    """Adam and clipping settings (D1, D3)."""

    def __post_init__(self) -> None:
        if self.learn_start > self.buffer_size:
            raise ValueError(
                f"learn_start must be <= buffer_size ({self.buffer_size}), got {self.learn_start}"
            )


@dataclass(frozen=True, config=CONFIG)
class MPTNCEConfig(FromDict):
    """MPT-NCE's two modules (Section 3.2): Eq. 7 and Eq. 9 coefficients and their readings.

    With ``alpha=1, delta=0, beta=1, phi=0`` and ``target_form='discounted'`` MPT-NCE is
    exactly MADDPG (tests/test_agents_reduction.py).
    """

    alpha: Unit = 0.8
    """Eq. 7 discriminant parameter α, weight of the joint target Q'(S', A') (Table 3)."""
    delta: Unit = 0.2
    """Eq. 7 evaluation parameter δ, weight of the own-state target Q'(s', a') (Table 3)."""
    beta: Unit = 0.8
    """Eq. 9 mutation coefficient β, weight of Q(S, A) in the actor objective (Table 3)."""
    phi: Unit = 0.2
    """Eq. 9 target mutation coefficient φ, weight of Q'(S', A') (Table 3)."""
    target_form: TargetForm = "discounted"
    """D9, Eq. 7 target y_i: 'discounted' = r + γ(αQ'_joint + δQ'_own) (default);
    'literal' = r + αQ'_joint + δQ'_own (Eq. 7 as printed, no γ);
    'joint_discounted' = r + αγQ'_joint + δQ'_own. The (1 − done) mask applies to the
    bootstrapped part in every form."""
    own_q: OwnQ = "local"
    """D10, the own-state value Q'(s_{t+1}, a_{t+1}): 'local' = a second critic per agent
    Q_own(o_i, a_i) with its own target copy, trained by its own TD loss
    y = r_i + γQ'_own(o'_i, a'_i) with the same clip and critic lr (default); 'masked' =
    the joint target critic with every other agent's observation and action slots zeroed;
    'none' = no own-state term (δ is ignored)."""
    policy_lookahead: Lookahead = "lookahead"
    """D11, Eq. 9's φQ'(S', A') term: 'lookahead' = a'_i = π_i(o'_i) from agent i's ONLINE
    actor (Gumbel sample, gradient flows), other agents' a'_j from their target actors,
    scored by the frozen target critic (default); 'none' = the term is a constant."""
