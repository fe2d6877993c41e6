"""Which agents share a network shape, and where each agent sits in the joint critic input.

The learner knows only each agent's observation size and the action size (5 in MPE).
Agents with equal observation sizes form a *group*: their actors are one stack of
weights, so a group acts and learns in one batched matmul per layer.

Two orders are used:

* **agent order** ``0 .. N-1`` — the order of the environment and of PARL's critic
  input ``concat(obs_0 … obs_{N-1}, act_0 … act_{N-1})``; every public array
  (``[envs, N, act_dim]`` actions, per-agent stats) is in agent order;
* **position order** — agents sorted by group (groups in order of first appearance,
  members ascending). Every stacked tensor (actor groups, the N critics, batches, noise)
  is indexed by position, so each group is a contiguous slice. When agents of one size
  are contiguous (both paper scenes) the two orders coincide.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Group:
    """Agents of one observation size: positions ``start .. stop-1``, agent ids ``members``."""

    index: int
    obs_dim: int
    start: int
    stop: int
    members: tuple[int, ...]

    @property
    def size(self) -> int:
        return self.stop - self.start


class AgentLayout:
    """Groups, orders and critic-input offsets of N agents.

    Args:
        obs_dims: observation size of each agent, in agent order.
        act_dim: action size of every agent (MPE: 5).
    """

    def __init__(self, obs_dims: Sequence[int], act_dim: int = 5) -> None:
        obs_dims = tuple(obs_dims)
        if len(obs_dims) == 0:
            raise ValueError("obs_dims must name at least one agent, got ()")
        for i, d in enumerate(obs_dims):
            if not isinstance(d, int) or isinstance(d, bool) or d < 1:
                raise ValueError(f"obs_dims[{i}] must be a positive integer, got {d!r}")
        if not isinstance(act_dim, int) or isinstance(act_dim, bool) or act_dim < 2:
            raise ValueError(f"act_dim must be an integer >= 2, got {act_dim!r}")
        self.obs_dims = obs_dims
        self.act_dim = act_dim
        self.n_agents = len(obs_dims)

        dims_in_order: list[int] = []
        for d in obs_dims:
            if d not in dims_in_order:
                dims_in_order.append(d)
        groups, order = [], []
        for g, d in enumerate(dims_in_order):
            members = tuple(i for i, di in enumerate(obs_dims) if di == d)
            groups.append(Group(g, d, len(order), len(order) + len(members), members))
            order.extend(members)
        self.groups: tuple[Group, ...] = tuple(groups)
        self.order: tuple[int, ...] = tuple(order)
        """``order[p]`` is the agent at position p."""
        self.position: tuple[int, ...] = tuple(order.index(i) for i in range(self.n_agents))
        """``position[i]`` is agent i's position."""
        self.identity_order = self.order == tuple(range(self.n_agents))
        self.group_of: tuple[int, ...] = tuple(
            next(g.index for g in groups if i in g.members) for i in range(self.n_agents)
        )

        offsets, acc = [], 0
        for d in obs_dims:
            offsets.append(acc)
            acc += d
        self.obs_offset: tuple[int, ...] = tuple(offsets)
        """Column of agent i's first observation entry in the joint critic input."""
        self.obs_total = acc
        self.joint_dim = acc + self.n_agents * act_dim
        """Critic input size: all observations, then all actions (PARL's concat order)."""

    def act_offset(self, agent: int) -> int:
        """Column of agent ``agent``'s first action entry in the joint critic input."""
        return self.obs_total + agent * self.act_dim

    def obs_rows(self, group: Group) -> list[int]:
        """Critic-input rows of the group's observations, members in position order."""
        return [self.obs_offset[i] + c for i in group.members for c in range(self.obs_dims[i])]

    def act_rows(self) -> list[int]:
        """Critic-input rows of all actions, agents in position order."""
        return [self.act_offset(i) + c for i in self.order for c in range(self.act_dim)]

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, AgentLayout)
            and self.obs_dims == other.obs_dims
            and self.act_dim == other.act_dim
        )

    def __hash__(self) -> int:
        return hash((self.obs_dims, self.act_dim))

    def __repr__(self) -> str:
        return f"AgentLayout(obs_dims={self.obs_dims}, act_dim={self.act_dim})"
