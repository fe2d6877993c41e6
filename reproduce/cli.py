"""``reproduce`` command line. For now: ``demo`` (a rendered rollout of both paper scenes)."""

from __future__ import annotations

import argparse
from pathlib import Path

from paper_env import parallel_env
from paper_env.render import save_episode


def demo(out: Path, seed: int) -> list[Path]:
    """One random-policy episode of each paper scene, saved as PNG frames and a GIF."""
    written = []
    for scenario in ("prediction", "tracking"):
        env = parallel_env(scenario, render_mode="rgb_array")
        paths = save_episode(env, out / scenario, seed=seed, stem=scenario)
        written += [paths[0], paths[-2], paths[-1]]
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="render one random episode of each paper scene")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--seed", type=int, default=0, help="episode seed")
    args = parser.parse_args(argv)
    if args.command == "demo":
        for path in demo(args.out, args.seed):
            print(path)
    return 0
