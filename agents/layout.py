"""Which agents share a network shape, and where each agent sits in the joint critic input.

The learner knows only each agent's observation size and action size (5 in MPE; 9 for
``simple_world_comm``'s leader, which moves and speaks). Agents with equal observation
and action sizes form a *group*: their actors are one stack of weights, so a group acts
and learns in one batched matmul per layer.

Actions travel padded: every ``[..., N, A]`` action tensor has ``A = act_dim``, the
largest action size, and an agent's entries beyond its own size are exactly 0 (so they
add nothing to any product). The critic reads only the real entries: its input is
PARL's ``concat(obs_0 … obs_{N-1}, act_0 … act_{N-1})`` with each agent's own size.

Two orders are used:

* **agent order** ``0 .. N-1`` — the order of the environment, of PARL's critic input
  above and of every public array (``[envs, N, act_dim]`` actions, per-agent stats);
* **position order** — agents sorted by group (groups in order of first appearance,
  members ascending). Every stacked tensor (actor groups, the N critics, batches, noise)
  is indexed by position, so each group is a contiguous slice. When agents of one size
  are contiguous (both paper scenes) the two orders coincide.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import accumulate


@dataclass(frozen=True)
class Group:
    """Agents of one observation and action size: positions ``start .. stop-1``, agent ids
    ``members``."""

    index: int
    obs_dim: int
    start: int
    stop: int
    members: tuple[int, ...]
    act_dim: int = 5

    @property
    def size(self) -> int:
        return self.stop - self.start


class AgentLayout:
    """Groups, orders and critic-input offsets of N agents.

    Args:
        obs_dims: observation size of each agent, in agent order.
        act_dim: action size of every agent (MPE: 5), or one size per agent.
    """

    def __init__(self, obs_dims: Sequence[int], act_dim: int | Sequence[int] = 5) -> None:
        obs_dims = tuple(obs_dims)
        if len(obs_dims) == 0:
            raise ValueError("obs_dims must name at least one agent, got ()")
        for i, d in enumerate(obs_dims):
            if not isinstance(d, int) or isinstance(d, bool) or d < 1:
                raise ValueError(f"obs_dims[{i}] must be a positive integer, got {d!r}")
        act_dims = _act_dims(act_dim, len(obs_dims))
        self.obs_dims = obs_dims
        self.act_dims: tuple[int, ...] = act_dims
        """Action size of each agent, in agent order."""
        self.act_dim = max(act_dims)
        """The padded action width: the largest action size."""
        self.uniform_actions = len(set(act_dims)) == 1
        self.n_agents = len(obs_dims)

        shapes = list(zip(obs_dims, act_dims, strict=True))
        groups, order = [], []
        for g, (d, a) in enumerate(dict.fromkeys(shapes)):  # in order of first appearance
            members = tuple(i for i, s in enumerate(shapes) if s == (d, a))
            groups.append(Group(g, d, len(order), len(order) + len(members), members, a))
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

        self.obs_offset: tuple[int, ...] = tuple(accumulate(obs_dims, initial=0))[:-1]
        """Column of agent i's first observation entry in the joint critic input."""
        self.obs_total = sum(obs_dims)
        self.joint_dim = self.obs_total + sum(act_dims)
        """Critic input size: all observations, then all actions (PARL's concat order)."""

    def act_offset(self, agent: int) -> int:
        """Column of agent ``agent``'s first action entry in the joint critic input."""
        return self.obs_total + sum(self.act_dims[:agent])

    def obs_rows(self, group: Group) -> list[int]:
        """Critic-input rows of the group's observations, members in position order."""
        return [self.obs_offset[i] + c for i in group.members for c in range(self.obs_dims[i])]

    def act_rows(self) -> list[int]:
        """Critic-input rows of all actions, agents in position order."""
        return [self.act_offset(i) + c for i in self.order for c in range(self.act_dims[i])]

    def act_columns(self) -> list[int]:
        """Where the real entries of a padded ``[N, act_dim]`` action block (position order,
        flattened) are, in the order of ``act_rows``."""
        a = self.act_dim
        return [p * a + c for p, i in enumerate(self.order) for c in range(self.act_dims[i])]

    def own_act_rows(self, agent: int) -> list[int]:
        """``act_dim`` critic-input rows for agent ``agent``'s padded action: its own rows,
        then its first row again for each padding entry. Padding entries are 0, so the
        repeated rows contribute nothing; they only keep the result ``[act_dim, H]``."""
        own = [self.act_offset(agent) + c for c in range(self.act_dims[agent])]
        return own + [own[0]] * (self.act_dim - len(own))

    def stored_act_dim(self) -> int | list[int]:
        """The action size as configs and checkpoints store it: one int when all agents
        share it (every scene of the paper), else the list."""
        return self.act_dim if self.uniform_actions else list(self.act_dims)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, AgentLayout)
            and self.obs_dims == other.obs_dims
            and self.act_dims == other.act_dims
        )

    def __hash__(self) -> int:
        return hash((self.obs_dims, self.act_dims))

    def __repr__(self) -> str:
        return f"AgentLayout(obs_dims={self.obs_dims}, act_dim={self.stored_act_dim()})"


def _act_dims(act_dim: int | Sequence[int], n: int) -> tuple[int, ...]:
    def ok(a) -> bool:
        return isinstance(a, int) and not isinstance(a, bool) and a >= 2

    if isinstance(act_dim, int) and not isinstance(act_dim, bool):
        if not ok(act_dim):
            raise ValueError(f"act_dim must be an integer >= 2, got {act_dim!r}")
        return (act_dim,) * n
    if not isinstance(act_dim, Sequence) or isinstance(act_dim, str) or len(act_dim) != n:
        raise ValueError(
            f"act_dim must be an integer >= 2 or a list of {n} such integers (one per agent), "
            f"got {act_dim!r}"
        )
    for i, a in enumerate(act_dim):
        if not ok(a):
            raise ValueError(f"act_dim[{i}] must be an integer >= 2, got {a!r}")
    return tuple(act_dim)
