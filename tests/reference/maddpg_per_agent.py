"""Plain per-agent MADDPG and MPT-NCE: one ``nn.Module`` per network, PARL's loop order.

Written from ``docs/parl-maddpg.md`` (and REPRODUCIBILITY.md's D9–D11, D14) as
directly as possible, with no batching across agents and no shared first layer, so that
the batched code in ``agents/`` can be checked against it (tests) and timed beside it
(``tests/benchmarks/agents.py``). Per agent, one learn call is PARL's:

    target actions a'_j of every agent (target actors, Gumbel sample)   # MAAgent.learn
    target_q = r + γ(1 − done)·Q'(S', A')                                # (Eq. 7 for MPT-NCE)
    actor:  cost = mean(−Q(S, A with a_i = sample(π_i(o_i)))) + 1e-3·mean(logits²)
            (MPT-NCE Eq. 9: −(β·Q + φ·Q'(S', A' with a'_i = sample(π_i(o'_i)))))
    critic: cost = mean((Q(S, A) − target_q)²)
    (MPT-NCE D10 'local': own critic cost = mean((Q_own(o_i, a_i) − y_own)²))
    soft update of agent i's targets (decay = 1 − τ)

``order='sequential'`` is PARL's loop (agent k's target actions use the already updated
target actors of agents j < k); ``order='simultaneous'`` computes every agent's target
values before any update.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from agents.config import MADDPGConfig, MPTNCEConfig


def gumbel_sample(logits: Tensor, u: Tensor) -> Tensor:
    return torch.softmax(logits - torch.log(-1.0 * torch.log(u)), dim=-1)


class Actor(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.fc3 = nn.Linear(hidden, act_dim)

    def forward(self, obs: Tensor) -> Tensor:
        return self.fc3(torch.relu(self.fc2(torch.relu(self.fc1(obs)))))


class Critic(nn.Module):
    """``value(obs_n, act_n)``: concat of all observations then all actions -> ``[B]``."""

    def __init__(self, in_dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(in_dim, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.fc3 = nn.Linear(hidden, 1)

    def forward(self, obs_n: list[Tensor], act_n: list[Tensor]) -> Tensor:
        x = torch.cat(obs_n + act_n, dim=1)
        return self.fc3(torch.relu(self.fc2(torch.relu(self.fc1(x))))).squeeze(1)


@dataclass
class AgentBatch:
    """Agent k's minibatch: every agent's obs / act / next_obs (agent order), its reward."""

    obs_n: list[Tensor]
    act_n: list[Tensor]
    rew: Tensor
    next_obs_n: list[Tensor]
    done: Tensor


@dataclass
class AgentNoise:
    """Agent k's Gumbel uniforms: target actions of every agent j, its own sample, lookahead."""

    target: list[Tensor]
    actor: Tensor
    lookahead: Tensor | None


def clip_per_tensor(params, clip: float) -> None:
    """Paddle's ClipGradByNorm: each tensor's gradient scaled to norm ``clip`` if above."""
    for p in params:
        if p.grad is not None:
            norm = p.grad.norm()
            if norm > clip:
                p.grad.mul_(clip / norm)


class RefAgent:
    """One agent's networks, targets and optimizers."""

    def __init__(
        self, index: int, obs_dims, act_dims: list[int], cfg: MADDPGConfig, own: bool, dtype
    ) -> None:
        h, o = cfg.hidden, cfg.optim
        self.index = index
        a = act_dims[index]
        self.actor = Actor(obs_dims[index], a, h).to(dtype)
        self.critic = Critic(sum(obs_dims) + sum(act_dims), h).to(dtype)
        self.own_critic = Critic(obs_dims[index] + a, h).to(dtype) if own else None
        self.target_actor = copy.deepcopy(self.actor).requires_grad_(False)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.target_own = copy.deepcopy(self.own_critic).requires_grad_(False) if own else None

        def adam(module, lr):
            return torch.optim.Adam(module.parameters(), lr=lr, betas=o.adam_betas, eps=o.adam_eps)

        self.actor_opt = adam(self.actor, o.actor_lr)
        self.critic_opt = adam(self.critic, o.critic_lr)
        self.own_opt = adam(self.own_critic, o.critic_lr) if own else None

    def networks(self) -> dict[str, nn.Module]:
        out = {
            "actor": self.actor,
            "critic": self.critic,
            "target_actor": self.target_actor,
            "target_critic": self.target_critic,
        }
        if self.own_critic is not None:
            out["own_critic"] = self.own_critic
            out["target_own_critic"] = self.target_own
        return out


class PerAgentMADDPG:
    """N ``RefAgent``s learning in PARL's loop; ``mptnce`` selects MPT-NCE. ``act_dim``: one
    action size for all, or one per agent (each agent's tensors at its own size)."""

    def __init__(
        self,
        obs_dims,
        act_dim: int | list[int] = 5,
        config: MADDPGConfig | None = None,
        mptnce: MPTNCEConfig | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        self.cfg = MADDPGConfig() if config is None else config
        self.m = mptnce
        self.obs_dims = list(obs_dims)
        n = len(obs_dims)
        self.act_dims = [act_dim] * n if isinstance(act_dim, int) else list(act_dim)
        own = mptnce is not None and mptnce.own_q == "local"
        self.agents = [
            RefAgent(i, self.obs_dims, self.act_dims, self.cfg, own, dtype) for i in range(n)
        ]

    # ------------------------------------------------------------------ weights --------
    @torch.no_grad()
    def load_state(self, online: list[dict], target: list[dict]) -> None:
        """Per agent, ``MAModel.agent_state``-style dicts (``[in, out]`` weights)."""
        for ag, on, tg in zip(self.agents, online, target, strict=True):
            for prefix, state in (("", on), ("target_", tg)):
                for net in ("actor", "critic", "own_critic"):
                    name = "target_own_critic" if (prefix and net == "own_critic") else prefix + net
                    module = ag.networks().get(name)
                    if module is None:
                        continue
                    for layer in (1, 2, 3):
                        fc = getattr(module, f"fc{layer}")
                        fc.weight.copy_(torch.as_tensor(state[f"{net}/fc{layer}/w"]).T)
                        fc.bias.copy_(torch.as_tensor(state[f"{net}/fc{layer}/b"]))

    def state(self, agent: int) -> dict[str, Tensor]:
        """``{network}/fc{l}/{w,b}`` with ``[in, out]`` weights (Paddle's convention)."""
        out = {}
        for name, module in self.agents[agent].networks().items():
            for layer in (1, 2, 3):
                fc = getattr(module, f"fc{layer}")
                out[f"{name}/fc{layer}/w"] = fc.weight.detach().T
                out[f"{name}/fc{layer}/b"] = fc.bias.detach()
        return out

    # ------------------------------------------------------------------ learning -------
    def _clip(self, params) -> None:
        if self.cfg.optim.clip_mode == "per_tensor":
            clip_per_tensor(params, self.cfg.optim.grad_clip)
        else:
            torch.nn.utils.clip_grad_norm_(list(params), self.cfg.optim.grad_clip)

    @torch.no_grad()
    def _targets(self, k: int, b: AgentBatch, u: AgentNoise):
        """Target actions of every agent and agent k's critic target (and own target)."""
        a_next = []
        for j, ag in enumerate(self.agents):
            logits = ag.target_actor(b.next_obs_n[j])
            if self.cfg.target_action == "sample":
                a_next.append(gumbel_sample(logits, u.target[j]))
            else:
                a_next.append(torch.softmax(logits, dim=-1))
        me = self.agents[k]
        q_next = me.target_critic(b.next_obs_n, a_next)
        gamma, not_done = self.cfg.gamma, 1.0 - b.done
        own_next = None
        if self.m is None:
            return a_next, b.rew + gamma * not_done * q_next, None
        if self.m.own_q == "local":
            own_next = me.target_own([b.next_obs_n[k]], [a_next[k]])
        elif self.m.own_q == "masked":
            obs_m = [x if j == k else torch.zeros_like(x) for j, x in enumerate(b.next_obs_n)]
            act_m = [x if j == k else torch.zeros_like(x) for j, x in enumerate(a_next)]
            own_next = me.target_critic(obs_m, act_m)
        joint = self.m.alpha * q_next
        if self.m.target_form == "joint_discounted":
            joint = gamma * joint
        value = joint if own_next is None else joint + self.m.delta * own_next
        if self.m.target_form == "discounted":
            y = b.rew + gamma * not_done * value
        else:
            y = b.rew + not_done * value
        y_own = None if own_next is None else b.rew + gamma * not_done * own_next
        return a_next, y, y_own

    def _update(
        self, k: int, b: AgentBatch, u: AgentNoise, a_next, y, y_own, step: bool = True
    ) -> dict:
        """PARL's ``MADDPG.learn`` for agent k. ``step=False`` skips the optimizer steps and
        soft update and returns the clipped gradients too (under ``grad/...``)."""
        me = self.agents[k]
        grads = {}

        def apply(name, module, opt):
            self._clip(module.parameters())
            if step:
                opt.step()
            else:
                for layer in (1, 2, 3):
                    fc = getattr(module, f"fc{layer}")
                    grads[f"grad/{name}/fc{layer}/w"] = fc.weight.grad.T.clone()
                    grads[f"grad/{name}/fc{layer}/b"] = fc.bias.grad.clone()

        # actor (PARL's _actor_learn; MPT-NCE Eq. 9)
        logits = me.actor(b.obs_n[k])
        act_in = list(b.act_n)
        act_in[k] = gumbel_sample(logits, u.actor)
        q = me.critic(b.obs_n, act_in)
        if self.m is not None:
            if self.m.policy_lookahead == "lookahead":
                nxt = list(a_next)
                nxt[k] = gumbel_sample(me.actor(b.next_obs_n[k]), u.lookahead)
                q_look = me.target_critic(b.next_obs_n, nxt)
            else:
                q_look = me.target_critic(b.next_obs_n, a_next).detach()
            q = self.m.beta * q + self.m.phi * q_look
        cost = torch.mean(-1.0 * q) + torch.mean(torch.square(logits)) * self.cfg.logit_reg
        me.actor_opt.zero_grad()
        cost.backward()
        apply("actor", me.actor, me.actor_opt)
        # critic (PARL's _critic_learn)
        pred = me.critic(b.obs_n, b.act_n)
        c_cost = torch.mean(torch.square(pred - y))
        me.critic_opt.zero_grad()
        c_cost.backward()
        apply("critic", me.critic, me.critic_opt)
        out = {"actor_loss": cost.item(), "critic_loss": c_cost.item()}
        # own-state critic (D10 'local')
        if me.own_critic is not None:
            own_pred = me.own_critic([b.obs_n[k]], [b.act_n[k]])
            o_cost = torch.mean(torch.square(own_pred - y_own))
            me.own_opt.zero_grad()
            o_cost.backward()
            apply("own_critic", me.own_critic, me.own_opt)
            out["own_critic_loss"] = o_cost.item()
        if not step:
            out.update(grads)
            return out
        # soft update (PARL's sync_target)
        decay = 1.0 - self.cfg.tau
        with torch.no_grad():
            pairs = [(me.target_actor, me.actor), (me.target_critic, me.critic)]
            if me.own_critic is not None:
                pairs.append((me.target_own, me.own_critic))
            for target, online in pairs:
                for tp, p in zip(target.parameters(), online.parameters(), strict=True):
                    tp.copy_(decay * tp + (1 - decay) * p)
        return out

    def gradients(self, batches: list[AgentBatch], noises: list[AgentNoise]) -> list[dict]:
        """Per agent: losses and clipped gradients from the current weights, no update."""
        return [
            self._update(k, b, u, *self._targets(k, b, u), step=False)
            for k, (b, u) in enumerate(zip(batches, noises, strict=True))
        ]

    def learn(self, batches: list[AgentBatch], noises: list[AgentNoise], order: str) -> dict:
        """One learn round; returns per-agent losses (numpy arrays, agent order)."""
        n = len(self.agents)
        results = [None] * n
        if order == "sequential":
            for k in range(n):
                results[k] = self._update(
                    k, batches[k], noises[k], *self._targets(k, batches[k], noises[k])
                )
        elif order == "simultaneous":
            targets = [self._targets(k, batches[k], noises[k]) for k in range(n)]
            for k in range(n):
                results[k] = self._update(k, batches[k], noises[k], *targets[k])
        else:
            raise ValueError(order)
        return {key: np.array([r[key] for r in results]) for key in results[0]}


def unpack(layout, batch, noise) -> tuple[list[AgentBatch], list[AgentNoise]]:
    """The batched code's ``Batch``/``Noise`` (position order, padded actions) as per-agent
    structures, each agent's actions and uniforms at its own size."""
    pos, dims = layout.position, layout.act_dims

    def per_agent(per_group, p):
        out = []
        for j in range(layout.n_agents):
            g = layout.groups[layout.group_of[j]]
            out.append(per_group[g.index][p, :, pos[j] - g.start])
        return out

    batches, noises = [], []
    for k in range(layout.n_agents):
        p = pos[k]
        q = 0 if batch.shared else p  # a shared minibatch has one copy for every learner
        t = 0 if noise.target.shape[0] == 1 else p
        batches.append(
            AgentBatch(
                obs_n=per_agent(batch.obs, q),
                act_n=[batch.act[q, :, pos[j], : dims[j]] for j in range(layout.n_agents)],
                rew=batch.rew[p],
                next_obs_n=per_agent(batch.next_obs, q),
                done=batch.done[p],
            )
        )
        noises.append(
            AgentNoise(
                target=[noise.target[t, :, pos[j], : dims[j]] for j in range(layout.n_agents)],
                actor=noise.actor[p, :, : dims[k]],
                lookahead=None if noise.lookahead is None else noise.lookahead[p, :, : dims[k]],
            )
        )
    return batches, noises


class PerAgentReplay:
    """PARL's replay: one set of numpy arrays per agent, appended in lockstep."""

    def __init__(self, obs_dims, act_dim: int, capacity: int) -> None:
        self.obs = [np.zeros((capacity, d), np.float32) for d in obs_dims]
        self.next_obs = [np.zeros((capacity, d), np.float32) for d in obs_dims]
        self.act = [np.zeros((capacity, act_dim), np.float32) for _ in obs_dims]
        self.rew = [np.zeros(capacity, np.float32) for _ in obs_dims]
        self.done = [np.zeros(capacity, np.float32) for _ in obs_dims]

    def batch_for(self, k: int, idx: np.ndarray) -> AgentBatch:
        """PARL's ``sample_batch_by_index`` for every agent, then ``to_tensor``."""
        t = torch.from_numpy
        n = len(self.obs)
        return AgentBatch(
            obs_n=[t(self.obs[j][idx]) for j in range(n)],
            act_n=[t(self.act[j][idx]) for j in range(n)],
            rew=t(self.rew[k][idx]),
            next_obs_n=[t(self.next_obs[j][idx]) for j in range(n)],
            done=t(self.done[k][idx]),
        )


# ---------------------------------------------------------------------------------------
# Helpers shared by the tests and the benchmark: random inputs, weight transfer, comparison.


def random_batch(
    layout,
    n_sets: int,
    batch_size: int,
    generator: torch.Generator,
    dtype=torch.float32,
    shared: bool = False,
):
    """A ``Batch`` of random data (position order), terminal flags ~10 %; ``shared``: one
    minibatch of observations and actions for all ``n_sets`` learners."""
    from agents.batch import Batch

    def rand(*shape, normal=True):
        fn = torch.randn if normal else torch.rand
        return fn(*shape, generator=generator).to(dtype)

    k = 1 if shared else n_sets

    def obs():
        return tuple(rand(k, batch_size, g.size, g.obs_dim) for g in layout.groups)

    act = rand(k, batch_size, layout.n_agents, layout.act_dim, normal=False)
    pad = torch.arange(layout.act_dim) >= torch.tensor(layout.act_dims)[list(layout.order), None]
    act = act.masked_fill(pad, 0.0)  # each agent's action at its own size, padding 0
    return Batch(
        obs=obs(),
        act=act / act.sum(-1, keepdim=True),
        rew=rand(n_sets, batch_size),
        next_obs=obs(),
        done=(rand(n_sets, batch_size, normal=False) < 0.1).to(dtype),
        shared=shared,
    )


def copy_to_reference(algorithm, ref: PerAgentMADDPG) -> None:
    """Load the batched algorithm's online and target weights into the reference."""
    n = algorithm.layout.n_agents
    ref.load_state(
        [algorithm.model.agent_state(i) for i in range(n)],
        [algorithm.target_model.agent_state(i) for i in range(n)],
    )


def weight_diffs(algorithm, ref: PerAgentMADDPG) -> dict[str, float]:
    """Max |batched − reference| per network kind, over all agents and tensors."""
    out: dict[str, float] = {}
    for i in range(algorithm.layout.n_agents):
        mine = {k: v for k, v in algorithm.model.agent_state(i).items()}
        mine.update({"target_" + k: v for k, v in algorithm.target_model.agent_state(i).items()})
        theirs = ref.state(i)
        if set(mine) != set(theirs):
            raise AssertionError(f"network names differ: {sorted(mine)} vs {sorted(theirs)}")
        for name, value in mine.items():
            kind = name.rsplit("/", 2)[0]
            diff = (value - theirs[name]).abs().max().item()
            out[kind] = max(out.get(kind, 0.0), diff)
    return out
