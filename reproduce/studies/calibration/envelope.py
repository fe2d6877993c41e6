"""Screening without training: which (detection, interference) stable rewards can a scene
reading produce at all? Scripted policies with the full state stand in for trained ones:
each team stays still, or mixes uniformly random actions with a scripted chase (detectors)
or flee (targets) with probability ``p`` per step. Every pair of team policies gives one
point, the mean D21 team returns; the points' convex hull is the reading's reachable
region. A reading is screened out when the paper's MADDPG point lies outside the hull by
more than the matching tolerance (``plan.py``); trained policies can leave the hull, so
this is a screen, not a proof."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paper_env import VectorEnv

MIXES = (0.0, 0.25, 0.5, 0.75, 1.0)
"""Probabilities of the scripted action per step; each team also gets a ``still`` policy."""
POLICIES = ("still",) + tuple(f"mix{p:g}" for p in MIXES)


def _push(direction: np.ndarray) -> np.ndarray:
    """A unit push along ``direction`` ``[..., 2]`` as a 5-vector action (openai sign:
    u = (a1 - a2, a3 - a4))."""
    norm = np.linalg.norm(direction, axis=-1, keepdims=True)
    unit = np.divide(direction, norm, out=np.zeros_like(direction), where=norm > 0)
    act = np.zeros(direction.shape[:-1] + (5,))
    act[..., 1], act[..., 2] = np.maximum(unit[..., 0], 0), np.maximum(-unit[..., 0], 0)
    act[..., 3], act[..., 4] = np.maximum(unit[..., 1], 0), np.maximum(-unit[..., 1], 0)
    return act


def scripted_actions(env: VectorEnv) -> tuple[np.ndarray, np.ndarray]:
    """Chase (detectors, toward the nearest target) and flee (targets, away from the
    detectors, weighted by inverse square distance): ``[W, D, 5]``, ``[W, T, 5]``."""
    s, sc = env.state, env.scene
    det, tgt = s.pos[:, sc.det], s.pos[:, sc.tgt]
    rel = tgt[:, None] - det[:, :, None]  # [W, D, T, 2] detector -> target
    dist = np.linalg.norm(rel, axis=-1)
    nearest = dist.argmin(-1)
    chase = np.take_along_axis(rel, nearest[..., None, None], axis=2)[:, :, 0]
    away = rel / np.maximum(dist, 1e-6)[..., None] ** 3  # detector -> target: away, 1/d^2
    flee = away.sum(1)
    return _push(chase), _push(flee)


def _team_action(name: str, scripted: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if name == "still":
        return np.zeros_like(scripted)
    p = float(name[3:])
    rand = rng.uniform(0.0, 1.0, scripted.shape)
    use = rng.uniform(size=scripted.shape[:-1] + (1,)) < p
    return np.where(use, scripted, rand)


@dataclass(frozen=True)
class EnvelopePoint:
    detector_policy: str
    target_policy: str
    detection: float
    interference: float


def envelope(
    experiment: str, env_overrides: dict, interference: str = "all", episodes: int = 200
) -> list[EnvelopePoint]:
    """One point per (detector policy, target policy) pair of ``POLICIES``; each point the
    mean over ``episodes`` episodes (all run side by side) of the team returns.
    ``interference`` ``red`` counts only the red agents (D21 variant for D28)."""
    out = []
    for i, dp in enumerate(POLICIES):
        for j, tp in enumerate(POLICIES):
            env = VectorEnv(experiment, n_worlds=episodes, config=env_overrides)
            rng = np.random.default_rng([0, i, j])
            env.reset(seed=int(rng.integers(2**31)))
            sc = env.scene
            members = sc.tgt[: sc.n_red] if interference == "red" else sc.tgt
            total = np.zeros((episodes, env.n_agents))
            for _ in range(env.max_cycles):
                chase, flee = scripted_actions(env)
                act = np.zeros((episodes, env.n_agents, 5))
                act[:, sc.det] = _team_action(dp, chase, rng)
                act[:, sc.tgt] = _team_action(tp, flee, rng)
                _, rew, _, _, _ = env.step(act)
                total += rew
            means = [float(total[:, team].sum(1).mean()) for team in (sc.det, members)]
            out.append(EnvelopePoint(dp, tp, *means))
    return out


def hull_distance(points: np.ndarray, target: np.ndarray) -> float:
    """Euclidean distance from ``target`` ``[2]`` to the convex hull of ``points`` ``[n, 2]``
    (0 inside)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError:  # collinear points (e.g. no collision term: I = -9 D exactly)
        centred = points - points.mean(0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        proj = centred @ axis
        edges = [(int(proj.argmin()), int(proj.argmax()))]
    else:
        eq = hull.equations  # rows (a, b, c): a*x + b*y + c <= 0 inside
        if (eq[:, :2] @ target + eq[:, 2] <= 1e-12).all():
            return 0.0
        edges = hull.simplices
    best = np.inf
    for a, b in edges:
        p, q = points[a], points[b]
        t = np.clip(np.dot(target - p, q - p) / max(np.dot(q - p, q - p), 1e-300), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(target - (p + t * (q - p)))))
    return best
