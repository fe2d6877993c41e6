"""Acting for all agents in one pass: every actor in one zero-padded stack.

Acting runs once per env step, where the cost is Python and kernel-launch overhead, not
arithmetic. Agents of different observation sizes live in different stacks (one per
group) for learning; for acting they are copied into one stack ``[N, d_max, H]`` whose
first-layer rows beyond an agent's observation size are zero (and, with mixed action
sizes, logits beyond its action size are -inf), so one ``baddbmm`` per layer serves every
agent (8 agents, 1 world: tens of µs instead of 8 module calls).
The copy is refreshed whenever an actor parameter has changed (torch's in-place version
counter), i.e. after each learn round or checkpoint load.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from agents.model import MAModel


class PaddedActors:
    """Zero-padded copy of all actors, position order; ``logits(obs_list) -> [N, E, A]``."""

    def __init__(self, model: MAModel) -> None:
        self.model = model
        self.layout = model.layout
        self.d_max = max(self.layout.obs_dims)
        self._params = model.get_actor_params()
        self._versions: tuple[int, ...] | None = None
        self._weights: list[Tensor] = []
        self._inputs: dict[int, np.ndarray] = {}  # worlds -> padded input buffer [N, E, d_max]

    @torch.no_grad()
    def _rebuild(self, versions: tuple[int, ...]) -> None:
        n, hidden, a = self.layout.n_agents, self.model.actors[0].hidden, self.layout.act_dim
        dev = self._params[0].device
        shapes = [(self.d_max, hidden), (1, hidden), (hidden, hidden), (1, hidden), (hidden, a)]
        shapes.append((1, a))
        ws = [torch.zeros((n, *s), device=dev) for s in shapes]
        for g, actor in zip(self.layout.groups, self.model.actors, strict=True):
            for w, p in zip(ws, actor.params(), strict=True):
                if p.dim() == 2:  # bias [G, out] -> [G, 1, out], ready for baddbmm
                    p = p.unsqueeze(1)
                w[g.start : g.stop, : p.shape[1], : p.shape[2]] = p
            if g.act_dim < a:
                # Mixed action sizes: padded logits are -inf, so the softmax (sample or
                # predict) of the padded row is the agent's own softmax with 0 appended.
                ws[5][g.start : g.stop, :, g.act_dim :] = float("-inf")
        self._weights, self._versions = ws, versions

    def logits(self, obs_list: Sequence[np.ndarray], worlds: int) -> Tensor:
        """Logits of every agent ``[N, E, A]`` (position order) from ``obs_list[i] [E, d_i]``
        (agent order, shapes already checked). No autograd graph is built: the padded copy
        does not require gradients (and skipping ``no_grad`` saves its µs per call)."""
        buf = self._inputs.get(worlds)
        if buf is None:
            buf = self._inputs[worlds] = np.zeros(
                (self.layout.n_agents, worlds, self.d_max), np.float32
            )
        for p, i in enumerate(self.layout.order):
            buf[p, :, : self.layout.obs_dims[i]] = obs_list[i]
        return forward(self.weights(), torch.from_numpy(buf))

    def weights(self) -> list[Tensor]:
        """The padded stack ``[w1, b1, w2, b2, w3, b3]`` (each ``[N, ...]``), rebuilt first
        if an actor changed; a rebuild gives a new list (``agents/lockstep.py`` caches by it)."""
        versions = tuple(p._version for p in self._params)
        if versions != self._versions:
            self._rebuild(versions)
        return self._weights


def forward(weights: list[Tensor], x: Tensor) -> Tensor:
    """Logits ``[M, E, A]`` of the padded stack ``weights`` on inputs ``x [M, E, d_max]``:
    one ``baddbmm`` per layer, each of the M slices its own product (the same bits whether
    a slice is computed in a stack of N actors or of S x N, ``tests/test_lockstep.py``)."""
    w1, b1, w2, b2, w3, b3 = weights
    x = x.to(w1.device)
    h = torch.baddbmm(b1, x, w1).relu_()
    h = torch.baddbmm(b2, h, w2).relu_()
    return torch.baddbmm(b3, h, w3)
