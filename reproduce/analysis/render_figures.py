"""Figures 4, 7 and 8: rendered scenes of trained (and untrained) policies.

- Fig. 4 (prediction): the last frame of one episode under the policy (a) before
  training, (b) at mid-training, (c) after training, plus a GIF of each episode;
- Fig. 7 (tracking experiment 1, no mutation) and Fig. 8 (tracking experiment 2, a
  purple agent mutates): frames at the start, middle and end of one episode under the
  trained policy, plus GIFs.

The policies come from the first finished MPT-NCE run (lowest seed) of each experiment.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from paper_env import VectorEnv
from paper_env.render import render_frame
from paper_env.scenarios.paper import BLACK, BLUE, GRAY, PURPLE, RED

from ..run.config import ExperimentConfig
from ..run.train import load_policy
from ..store.runfolder import finished_runs, read_config
from .tables import METHOD_LABEL

SCENE_SEED = 2022


def _episode(agent, scene_config, seed: int) -> tuple[list[np.ndarray], bool]:
    """Frames of one greedy episode, and whether a purple agent mutated in it."""
    env = VectorEnv(scene_config.scenario, n_worlds=1, config=scene_config, seed=seed)
    obs = env.reset()
    frames = [render_frame(env.scene, env.state)]
    while True:
        obs, _, _, trunc, _ = env.step(agent.act(obs, explore=False))
        frames.append(render_frame(env.scene, env.state))
        if trunc.all():
            return frames, bool(env.state.mutated.any())


def _rgb(c) -> tuple[int, int, int]:
    return tuple(int(255 * v) for v in c)


KEY = (
    ("blue detection agent", _rgb(BLUE), "disc"),
    ("red interference agent", _rgb(RED), "disc"),
    ("purple mutable agent", _rgb(PURPLE), "disc"),
    ("gray hidden area", _rgb(GRAY), "disc"),
    ("black obstacle", _rgb(BLACK), "disc"),
    ("red dashed box (prediction)", (220, 30, 30), "dash"),
)
"""The colour key under every panel (the paper's colours, ``paper_env/render.py``)."""


def _panel(frames: list[np.ndarray], path: Path, labels: list[str], title: str) -> Path:
    """Frames side by side with a title (figure, method, seed, scene), a readable label
    over each frame and the colour key under them."""
    big, small = ImageFont.load_default(size=22), ImageFont.load_default(size=17)
    h, w = frames[0].shape[:2]
    top, bottom = 80, 46
    img = Image.new("RGB", (w * len(frames), h + top + bottom), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    draw.text((10, 8), title, fill=(0, 0, 0), font=big)
    for i, (f, label) in enumerate(zip(frames, labels, strict=True)):
        img.paste(Image.fromarray(f), (i * w, top))
        draw.text((i * w + 10, 46), label, fill=(0, 0, 0), font=small)
    x, y = 10, h + top + 12
    for name, rgb, kind in KEY:
        if kind == "disc":
            draw.ellipse([x, y, x + 20, y + 20], fill=rgb, outline=(0, 0, 0))
        else:
            for k in range(0, 20, 8):
                draw.line([(x + k, y + 10), (x + k + 4, y + 10)], fill=rgb, width=3)
        draw.text((x + 26, y), name, fill=(0, 0, 0), font=small)
        x += 36 + int(draw.textlength(name, font=small))
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path)
    return path


def _who(run, scene_seed: int = SCENE_SEED) -> str:
    return f"{METHOD_LABEL[run.method]}, seed {run.seed}, scene seed {scene_seed}"


STAGES = ("mid", "final")
"""Saved policies rendered after the untrained start (``policy_<stage>.pt``)."""


def _gif(frames: list[np.ndarray], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f).resize((300, 300)) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=125, loop=0)
    return path


def _policy_run(results: Path, experiment: str):
    """The finished run whose actors are rendered: MPT-NCE before MADDPG, lowest seed first,
    among runs that still hold their policy files (a clone holds seed 0's only)."""
    runs = [r for r in finished_runs(Path(results) / "runs") if r.experiment == experiment]
    if not runs:
        return None, None
    runs.sort(key=lambda r: (r.method != "mptnce", r.seed))
    have = [r for r in runs if all((r.folder / f"policy_{s}.pt").exists() for s in STAGES)]
    if not have:
        raise ValueError(
            f"no finished {experiment} run under {results}/runs holds policy_mid.pt and "
            f"policy_final.pt (only seed 0's are committed); rerun seed {runs[0].seed} to "
            "regenerate them"
        )
    run = have[0]
    stored = read_config(run.folder)
    stored.pop("config_hash", None)
    return run, ExperimentConfig.from_dict(stored)


def render_paper_scenes(results: Path) -> list[Path]:
    out = Path(results) / "figures"
    written: list[Path] = []
    run, cfg = _policy_run(results, "prediction")
    if run is not None:
        dims = VectorEnv("prediction", config=cfg.scene_config()).obs_dims
        last = []
        for stage in ("start", *STAGES):
            path = None if stage == "start" else run.folder / f"policy_{stage}.pt"
            agent = load_policy(cfg, dims, path)
            frames, _ = _episode(agent, cfg.scene_config(), SCENE_SEED)
            written.append(_gif(frames, out / f"fig4_prediction_{stage}.gif"))
            last.append(frames[-1])
        half = cfg.episodes // 2
        labels = ["(a) before training (episode 0)", f"(b) mid-training (episode {half:,})",
                  f"(c) after training (episode {cfg.episodes:,})"]  # fmt: skip
        title = f"Fig. 4 redrawn: prediction experiment, last step of one episode ({_who(run)})"
        written.append(_panel(last, out / "fig4_prediction_scenes.png", labels, title))
    run, cfg = _policy_run(results, "tracking")
    if run is not None:
        dims = VectorEnv("tracking", config=cfg.scene_config()).obs_dims
        agent = load_policy(cfg, dims, run.folder / "policy_final.pt")
        scene = cfg.scene_config()
        off = dataclasses.replace(
            scene, mutation=dataclasses.replace(scene.mutation, enabled=False)
        )
        for fig, sc, want_mutation in (("fig7", off, False), ("fig8", scene, True)):
            for used in range(SCENE_SEED, SCENE_SEED + 200):
                frames, mutated = _episode(agent, sc, used)
                if mutated or not want_mutation:
                    break
            picks = [frames[0], frames[len(frames) // 2], frames[-1]]
            note = "" if mutated == want_mutation else " (no mutation found in 200 scenes)"
            n = len(frames) - 1
            labels = [f"(a) step 0{note}", f"(b) step {n // 2}", f"(c) step {n}"]
            stem = f"{fig}_tracking_{'mutation' if want_mutation else 'no_mutation'}"
            what = "after the purple agents' mutation" if want_mutation else "no mutation"
            title = (f"Fig. {fig[3:]} redrawn: tracking experiment {2 if want_mutation else 1} "
                     f"({what}), trained policy ({_who(run, used)})")  # fmt: skip
            written.append(_panel(picks, out / f"{stem}.png", labels, title))
            written.append(_gif(frames, out / f"{stem}.gif"))
    return written
