"""Regenerate a finished run's mid-training policy (Figure 4(b)) by training it again to
the half-way episode: training is bit-reproducible, so the same config and seed give the
same actors there. Runs trained before the fix in ``train.py`` hold the final policy in
``policy_mid.pt``; this replaces it, after checking that the rerun's returns equal the
committed ones episode for episode up to that point.
"""

from __future__ import annotations

import shutil
import tempfile
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from ..store.runfolder import is_finished, read_config, run_folder
from .checkpoint import load_checkpoint
from .config import ExperimentConfig


def _config(folder: Path) -> ExperimentConfig:
    stored = read_config(folder)
    want = stored.pop("config_hash", None)
    cfg = ExperimentConfig.from_dict(stored)
    if cfg.hash() != want:
        raise ValueError(f"{folder}/config.json does not hash to its config_hash {want}")
    return cfg


def regenerate(folder: Path) -> str:
    """Retrain ``folder``'s run to its half-way episode in a scratch folder, check the
    returns, and install the half-way ``policy_mid.pt``; returns a one-line report."""
    from .process import init_worker
    from .train import half_way, train

    init_worker()

    folder = Path(folder)
    if not is_finished(folder):
        raise ValueError(f"{folder} is not a finished run")
    cfg = _config(folder)
    half = half_way(cfg)
    with tempfile.TemporaryDirectory(prefix="mid-") as tmp:
        train(cfg, Path(tmp), progress=False, stop_after=half)
        scratch = run_folder(Path(tmp), cfg)
        ck = load_checkpoint(scratch / "resume.pt")
        rerun = ck["returns"].numpy().astype(np.float32)
        with np.load(folder / "returns.npz") as z:
            committed = z["returns"][: rerun.shape[0]]
        if ck["episode"] != half or not np.array_equal(rerun, committed):
            raise RuntimeError(
                f"{folder}: the rerun's first {rerun.shape[0]} episodes differ from the "
                "committed returns; the mid policy would not be this run's"
            )
        shutil.copyfile(scratch / "policy_mid.pt", folder / "policy_mid.pt")
    return f"{folder}: policy_mid.pt from episode {half:,} (returns equal for {half:,} episodes)"


def regenerate_all(folders: list[Path], jobs: int = 2) -> int:
    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
        for line in pool.map(regenerate, folders):
            print(line, flush=True)
    return 0
