"""Scripted 5-vector actions for the physics tests: push along a direction, in either sign."""

from __future__ import annotations

import numpy as np


def push(direction: np.ndarray, noise: np.ndarray, sign: str) -> np.ndarray:
    """A 5-vector in [0, 1] whose force points along ``direction`` under ``sign``:
    openai reads u = (a1 - a2, a3 - a4), Farama (mpe2) u = (a2 - a1, a4 - a3)."""
    a = np.full(5, 0.5) + noise
    plus_x, minus_x, plus_y, minus_y = (1, 2, 3, 4) if sign == "openai" else (2, 1, 4, 3)
    a[plus_x] += 0.5 * direction[0]
    a[minus_x] -= 0.5 * direction[0]
    a[plus_y] += 0.5 * direction[1]
    a[minus_y] -= 0.5 * direction[1]
    return np.clip(a, 0.0, 1.0)


def unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v
