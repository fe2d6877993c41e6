"""Opt-in fast kernels: the thin products of a learn round in a faster formulation.

A network's last layer has 5 outputs (actors) or 1 (critics): ``[G, B, 64] x [G, 64, N]``
with N <= 5, where a CPU's GEMM runs at a few GFLOP/s against tens for square shapes
(``make bench-ops``). In ``fast`` mode that product runs transposed, ``(w^T h^T)^T``, and
its weight gradient as ``(g^T h)^T``: the same sums in another order, so the last bits
may differ from ``exact`` (the default, PARL's order, what every committed run used).

An execution option like the device: set per process by ``REPRODUCE_KERNELS`` (``exact`` |
``fast``; ``reproduce ... --kernels fast`` sets it for the workers), recorded in each
run's manifest and not in its config hash, so ``reproduce compare-rerun`` pairs fast runs
with their exact twins and judges the difference statistically.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

import torch
from torch import Tensor

MODES = ("exact", "fast")
ENV = "REPRODUCE_KERNELS"
THIN = 8
"""Widest output that counts as thin."""


def mode() -> str:
    """This process's kernel mode (``REPRODUCE_KERNELS``, default ``exact``)."""
    value = os.environ.get(ENV, "exact")
    if value not in MODES:
        raise ValueError(f"{ENV} must be one of {MODES}, got {value!r}")
    return value


@contextmanager
def using(value: str):
    """This process in kernel mode ``value`` inside the block (``verify-run`` retrains a run
    in the mode it was trained in)."""
    if value not in MODES:
        raise ValueError(f"kernel mode must be one of {MODES}, got {value!r}")
    before = os.environ.get(ENV)
    os.environ[ENV] = value
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = before


class _ThinHead(torch.autograd.Function):
    """``baddbmm(b, h, w)`` for a thin ``w [G, H, N]``: forward and weight gradient
    transposed; the input gradient ``g w^T`` is already fast as it is."""

    @staticmethod
    def forward(ctx, b: Tensor, h: Tensor, w: Tensor) -> Tensor:
        ctx.save_for_backward(h, w)
        return _transposed(b, h, w)

    @staticmethod
    def backward(ctx, g: Tensor):
        h, w = ctx.saved_tensors
        gb = g.sum(1, keepdim=True) if ctx.needs_input_grad[0] else None
        gh = torch.bmm(g, w.transpose(1, 2)) if ctx.needs_input_grad[1] else None
        gw = torch.bmm(g.transpose(1, 2), h).transpose(1, 2) if ctx.needs_input_grad[2] else None
        return gb, gh, gw


def head(b: Tensor, h: Tensor, w: Tensor) -> Tensor:
    """A last layer ``b + h w`` (``b [G, 1, N]``, ``h [G, B, H]``, ``w [G, H, N]``): in
    ``fast`` mode and for a thin ``w``, ``_ThinHead``; else ``torch.baddbmm``."""
    if w.shape[-1] > THIN or mode() != "fast":
        return torch.baddbmm(b, h, w)
    if torch.is_grad_enabled() and (b.requires_grad or h.requires_grad or w.requires_grad):
        return _ThinHead.apply(b, h, w)
    return _transposed(b, h, w)


def _transposed(b: Tensor, h: Tensor, w: Tensor) -> Tensor:
    """``(b^T + w^T h^T)^T``: ``w^T`` made contiguous (a few hundred floats), ``h^T`` a
    column-major view, which the GEMM reads without a copy."""
    wt = w.transpose(1, 2).contiguous()
    return torch.baddbmm(b.transpose(1, 2), wt, h.transpose(1, 2)).transpose(1, 2)
