"""Q'(s_{t+1}, a_{t+1}) of Eq. 7, "the value based on the state and action of agent of
itself" (D10), in its two readings.

- ``OwnCritic`` ('local'): one own-state critic per agent, ``Q_own(o_i, a_i)``, with its
  own target copy and optimizer, trained by its own TD loss
  ``mean((Q_own(o_i, a_i) − (r_i + γ(1−d_i)·Q'_own(o'_i, a'_i)))²)`` with the joint
  critic's clipping and learning rate. It is an auxiliary network of the base algorithm
  (``MADDPG.auxiliary``): the algorithm adds its losses to the pass, soft-updates it with
  the pass's learners and saves its optimizers with the others.
- ``masked_own_value`` ('masked'): the joint target critic with every other agent's
  observation and action slots zeroed.

Both return ``[K, B]`` for the K learners of a pass, ``a'_i`` the learner's own target
action of step 1, and share the value within the pass (``ctx.cache``), so Eq. 7 and the
own critic's TD target read the same numbers.
"""

from __future__ import annotations

import torch
from torch import Tensor

from agents.maddpg import Trainable, row_leaves, rows_of
from agents.model import mlp_forward, mlp_head, soft_update
from agents.optim import StackedAdam


def _own_size(act: Tensor, part) -> Tensor:
    """The part's learners' rows of padded actions ``[K, B, A]``, cut to their own size."""
    x = act[part.k]
    return x if x.shape[-1] == part.act_dim else x[..., : part.act_dim]


class OwnCritic:
    """D10 'local' for an algorithm whose model holds ``own_critics`` (one stack a group)."""

    def __init__(self, algorithm) -> None:
        self.algorithm = algorithm
        o = algorithm.config.optim
        self.opts = [
            StackedAdam(c.params(), o.critic_lr, o.adam_betas, o.adam_eps)
            for c in algorithm.model.own_critics
        ]

    def optimizers(self) -> dict[str, StackedAdam]:
        return {f"own{g}": opt for g, opt in enumerate(self.opts)}

    @torch.no_grad()
    def target_value(self, ctx) -> Tensor:
        """``Q'_own(o'_i, a'_i)`` from the own-state critics' target copies."""
        if "own_next" not in ctx.cache:
            plan, b = ctx.plan, ctx.batch
            a_own = plan.own_act(ctx.a_next)
            values = []
            for part in plan.parts:
                target = self.algorithm.target_model.own_critics[part.g]
                ps = rows_of(target.params(), part.local)
                x = torch.cat([part.own(b.next_obs), _own_size(a_own, part)], dim=-1)
                values.append(mlp_forward(ps, x).squeeze(-1))
            ctx.cache["own_next"] = torch.cat(values)
        return ctx.cache["own_next"]

    def losses(self, ctx) -> list:
        """Each learner group's TD loss ``[M]`` with its ``Trainable``."""
        b, plan = ctx.batch, ctx.plan
        gamma = self.algorithm.config.gamma
        y_own = b.rew + gamma * (1.0 - b.done) * self.target_value(ctx)
        act_own = plan.own_act(b.act)
        out = []
        for part in plan.parts:
            leaves = row_leaves(self.algorithm.model.own_critics[part.g].params(), part.local)
            x = torch.cat([part.own(b.obs), _own_size(act_own, part)], dim=-1)
            q_own = mlp_forward(leaves, x)
            loss = (q_own.squeeze(-1) - y_own[part.k]).square().mean(dim=1)
            out.append((Trainable(f"own{part.g}", self.opts[part.g], part.local, leaves), loss))
        return out

    def soft_update(self, ctx, decay: float) -> None:
        model, target = self.algorithm.model, self.algorithm.target_model
        for part in ctx.plan.parts:
            online, copy = model.own_critics[part.g], target.own_critics[part.g]
            soft_update(copy.params(), online.params(), decay, part.local)


@torch.no_grad()
def masked_own_value(algorithm, ctx) -> Tensor:
    """D10 'masked': the joint target critic on (o'_i, a'_i) alone, every other agent's
    slots zeroed: only learner i's observation and action blocks enter its first layer."""
    if "own_next" not in ctx.cache:
        plan, b = ctx.plan, ctx.batch
        a_own = plan.own_act(ctx.a_next)
        tp = rows_of(algorithm.target_model.critic.params(), ctx.rows)
        pre = torch.baddbmm(tp[1].unsqueeze(1), a_own, plan.own_act_weight(tp[0]))
        obs_terms = [torch.bmm(p.own(b.next_obs), p.own_obs_weight(tp[0])) for p in plan.parts]
        ctx.cache["own_next"] = mlp_head(tp, pre + torch.cat(obs_terms)).squeeze(-1)
    return ctx.cache["own_next"]
