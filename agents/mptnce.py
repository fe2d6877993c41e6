"""MPT-NCE in a file of its own, as PARL keeps one algorithm per file; shapes as in
``agents/maddpg.py``."""

from __future__ import annotations

from functools import partial

import torch
from torch import Tensor

from agents.config import MADDPGConfig, MPTNCEConfig
from agents.maddpg import MADDPG, LearnContext, rows_of
from agents.model import MAModel, mlp_head
from agents.own_critic import OwnCritic, masked_own_value


class MPTNCE(MADDPG):
    """MPT-NCE (Li et al. 2022, Section 3.2): MADDPG with Eq. 7 and Eq. 9.

    The paper's math is exactly two overrides: ``critic_target`` (Eq. 7, performance
    discrimination; D9, D10) and ``actor_objective`` (Eq. 9, random mutation; D11).
    ``__init__`` plugs in what they read: the D10 own-state value (``agents/own_critic.py``;
    'local' adds an auxiliary network the base algorithm trains) and D11's lookahead
    uniforms. With ``alpha=1, delta=0, beta=1, phi=0`` and the default target form, every
    MADDPG loss, gradient and weight is reproduced exactly.
    """

    def __init__(self, model: MAModel, config: MADDPGConfig, mptnce: MPTNCEConfig) -> None:
        wants_own = mptnce.own_q == "local"
        if wants_own != (model.own_critics is not None):
            raise ValueError(
                f"mptnce.own_q={mptnce.own_q!r} needs MAModel(..., own_critic={wants_own})"
            )
        super().__init__(model, config)
        self.mptnce = mptnce
        self.own_target = True
        if mptnce.policy_lookahead == "lookahead":
            self.extra_noise = ("lookahead",)
        if mptnce.own_q == "local":
            own = OwnCritic(self)
            self.auxiliary.append(own)
            self.own_value = own.target_value
        elif mptnce.own_q == "masked":
            self.own_value = partial(masked_own_value, self)
        else:
            self.own_value = None
        """D10: ``ctx -> Q'_own(o'_i, a'_i) [K, B]``, or None ('none' drops Eq. 7's δ term)."""

    # ----------------------------------------------------------- Eq. 7 -----------------
    def critic_target(self, ctx: LearnContext) -> Tensor:
        """Eq. 7 (performance discrimination) in the D9 ``target_form``:

        discounted:       y = r + γ(1−d)·(α·Q'(S', A') + δ·Q'_own(s', a'))
        literal:          y = r +  (1−d)·(α·Q'(S', A') + δ·Q'_own(s', a'))
        joint_discounted: y = r +  (1−d)·(αγ·Q'(S', A') + δ·Q'_own(s', a'))

        Q'_own as D10 ``own_q`` says ('none' drops the δ term) -> ``[K, B]``."""
        m, b, gamma = self.mptnce, ctx.batch, self.config.gamma
        joint = m.alpha * ctx.q_next
        if m.target_form == "joint_discounted":
            joint = gamma * joint
        value = joint if self.own_value is None else joint + m.delta * self.own_value(ctx)
        if m.target_form == "discounted":
            return b.rew + gamma * (1.0 - b.done) * value
        return b.rew + (1.0 - b.done) * value

    # ----------------------------------------------------------- Eq. 9 -----------------
    def actor_objective(self, ctx: LearnContext, q_policy: Tensor) -> Tensor:
        """Eq. 9 (random mutation): ``β·Q_i(S, A with a_i = π_i(o_i)) + φ·Q'_i(S', A')``.

        D11 'lookahead': inside Q'_i the learner's own next action is its ONLINE actor's
        Gumbel sample on o'_i (the gradient flows through it), the other agents' next
        actions are step 1's target actions, and the target critic is frozen. 'none':
        Q'_i(S', A') of the critic target, a constant -> ``[K, B]``."""
        m = self.mptnce
        if m.policy_lookahead == "lookahead":
            plan, tp = ctx.plan, rows_of(self.target_model.critic.params(), ctx.rows)
            logits_next = self.policy_logits(ctx, ctx.batch.next_obs)
            a_look = self.sample_policy(ctx, logits_next, ctx.noise.lookahead)
            delta = a_look - plan.own_act(ctx.a_next)
            pre = ctx.target_pre1 + torch.bmm(delta, plan.own_act_weight(tp[0]))
            q_look = mlp_head(tp, pre).squeeze(-1)
        else:
            q_look = ctx.q_next
        return m.beta * q_policy + m.phi * q_look
