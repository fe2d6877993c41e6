"""Frames in the paper's colours (blue detectors, red interference agents, purple mutable
agents drawn at their current size, gray hidden areas, black obstacles, the red dashed
box), and a helper that saves an episode as PNG frames and a GIF.

A fixed camera (unlike mpe2's zoom) keeps frames of different steps comparable.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .core import WorldState
from .scenarios.base import Scenario

DRAW_ORDER = {"hidden": 0, "food": 1, "obstacle": 2, "agent": 3, "mutable": 3}


def render_frame(scene: Scenario, state: WorldState, world: int = 0, size: int = 600) -> np.ndarray:
    """An RGB image ``[size, size, 3]`` uint8 of one world."""
    half = scene.arena_half or 1.0
    cam = 1.15 * half
    scale = size / (2 * cam)

    def px(p: np.ndarray) -> tuple[float, float]:
        return ((p[0] + cam) * scale, (cam - p[1]) * scale)  # y up, as in the paper's figures

    img = Image.new("RGB", (size, size), (255, 255, 255))
    draw = ImageDraw.Draw(img, "RGBA")
    if scene.arena_half is not None:
        a, b = px(np.array([-half, half])), px(np.array([half, -half]))
        draw.rectangle([a, b], outline=(90, 90, 90), width=2)
    order = sorted(range(len(scene.styles)), key=lambda e: DRAW_ORDER[scene.styles[e].kind])
    for e in order:
        style = scene.styles[e]
        x, y = px(state.pos[world, e])
        r = state.radius[world, e] * scale
        rgb = tuple(int(255 * c) for c in style.color)
        if style.kind == "hidden":
            draw.ellipse([x - r, y - r, x + r, y + r], fill=rgb + (150,), outline=(120, 120, 120))
        else:
            draw.ellipse([x - r, y - r, x + r, y + r], fill=rgb + (255,), outline=(0, 0, 0))
    if scene.red_box is not None:
        _dashed_box(draw, px, scene.red_box, color=(220, 30, 30))
    return np.asarray(img)


def _dashed_box(draw: ImageDraw.ImageDraw, px, half: float, color, dash: float = 0.04) -> None:
    corners = [(-half, -half), (half, -half), (half, half), (-half, half), (-half, -half)]
    for (x0, y0), (x1, y1) in zip(corners[:-1], corners[1:], strict=True):
        length = np.hypot(x1 - x0, y1 - y0)
        n = int(length / dash)
        for k in range(0, n, 2):
            t0, t1 = k / n, min((k + 1) / n, 1.0)
            p0 = np.array([x0 + (x1 - x0) * t0, y0 + (y1 - y0) * t0])
            p1 = np.array([x0 + (x1 - x0) * t1, y0 + (y1 - y0) * t1])
            draw.line([px(p0), px(p1)], fill=color, width=3)


def save_episode(
    env,
    out_dir: str | Path,
    policy: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]] | None = None,
    seed: int | None = None,
    stem: str = "episode",
    fps: int = 8,
) -> list[Path]:
    """Run one episode of a ``SceneParallelEnv`` and save ``stem_###.png`` frames and
    ``stem.gif``; ``policy`` maps observations to actions (random actions if ``None``).
    Returns the paths written (frames first, the GIF last)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    frames = [render_frame(env._vec.scene, env.world)]
    while env.agents:
        if policy is None:
            actions = {a: _random_action(env.action_space(a), rng) for a in env.agents}
        else:
            actions = policy(obs)
        obs, *_ = env.step(actions)
        frames.append(render_frame(env._vec.scene, env.world))
    images = [Image.fromarray(f) for f in frames]
    paths = [out / f"{stem}_{i:03d}.png" for i in range(len(images))]
    for image, p in zip(images, paths, strict=True):
        image.save(p)
    gif = out / f"{stem}.gif"
    images[0].save(gif, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return [*paths, gif]


def _random_action(space, rng: np.random.Generator):
    if hasattr(space, "n"):
        return int(rng.integers(space.n))
    return rng.uniform(0.0, 1.0, space.shape).astype(np.float32)
