"""``reproduce env-curves``: the training curves of the runs on PettingZoo envs
(``reproduce train --env``), one ``<results>/env_runs/<env>/fig_curves.png`` per env:
Overall (every agent's return summed, PARL's ``episode_reward``), then one panel per team
(agent-name prefix); each line one run, its window means (D21) at each window's end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import seaborn as sns
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ...analysis import metrics
from ...store.runfolder import ENV_RUNS, load_run, prefix_of, read_config


def run_curves(folder: Path) -> tuple[int, dict[str, np.ndarray]]:
    """(window, name -> window means) of one run: ``overall`` and one per prefix (none
    where a single prefix covers every agent: it is the overall curve)."""
    run = load_run(folder)
    window = int(read_config(Path(folder))["window"])
    returns = np.asarray(run.returns, dtype=np.float64)
    prefixes = np.array([prefix_of(n) for n in run.agent_names])
    curves = {"overall": returns.sum(1)}
    for p in dict.fromkeys(prefixes):
        if not (prefixes == p).all():
            curves[str(p)] = returns[:, prefixes == p].sum(1)
    return window, {k: metrics.window_means(v, window) for k, v in curves.items()}


def draw(env_dir: Path) -> Path | None:
    """``env_dir/fig_curves.png`` from every run under it with returns; None if none."""
    folders = sorted(p.parent for p in Path(env_dir).glob("*/seed*/returns.npz"))
    if not folders:
        return None
    runs = {f"{f.parent.name} seed {f.name[4:]}": run_curves(f) for f in folders}
    panels = list(dict.fromkeys(k for _, c in runs.values() for k in c))
    fig = Figure(figsize=(1.0 + 4.2 * len(panels), 3.4), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    colors = sns.color_palette("colorblind", len(runs))
    for ax, panel in zip(axes, panels, strict=True):
        for (label, (window, curves)), color in zip(runs.items(), colors, strict=True):
            if panel in curves and curves[panel].size:
                y = curves[panel]
                ax.plot(metrics.window_ends(y.size, window), y, color=color, label=label)
        ax.set_title("Overall" if panel == "overall" else f"team {panel!r}")
        ax.set_xlabel("episodes")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("episode return (window mean)")
    axes[0].legend(fontsize=8)
    windows = ", ".join(str(w) for w in sorted({w for w, _ in runs.values()}))
    fig.suptitle(f"{Path(env_dir).name}\nmeans over windows of {windows} episodes", fontsize=9)
    FigureCanvasAgg(fig)
    out = Path(env_dir) / "fig_curves.png"
    fig.savefig(out, dpi=130, metadata={"Software": None})
    return out


def draw_all(results: Path) -> list[Path]:
    """One figure per env folder under ``<results>/env_runs``."""
    root = Path(results) / ENV_RUNS
    if not root.is_dir():
        raise ValueError(f"no {root}: train a run with reproduce train --env MODULE:FACTORY")
    return [p for d in sorted(root.iterdir()) if d.is_dir() and (p := draw(d)) is not None]
