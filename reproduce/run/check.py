"""``reproduce check``: every run folder under a results folder read once, and every
problem listed in one pass (not the first one only, as loading the runs for a table
would)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

FILES = ("config.json", "manifest.json", "returns.npz", "learn.npz", "eval.json", "resume.pt",
         "resume.npz")  # fmt: skip
"""A folder holding any of these is a run folder (finished, partial or damaged)."""
OK, PROBLEMS = 0, 1
"""Exit codes: no problem; at least one (2 is a usage error, as every command's)."""


def run_folders(results: Path) -> list[Path]:
    """Every folder under ``results`` that holds a run file, sorted."""
    return sorted({p.parent for name in FILES for p in Path(results).rglob(name)})


def _json(path: Path, problems: list[str]) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        problems.append(f"{path.name}: unreadable ({type(err).__name__}: {err})")
        return None
    if not isinstance(data, dict):
        problems.append(f"{path.name}: not a JSON object")
        return None
    return data


def _npz(path: Path, problems: list[str]) -> dict[str, np.ndarray] | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as err:
        problems.append(f"{path.name}: unreadable or truncated ({type(err).__name__}: {err})")
        return None


def _recomputed_hash(cfg: dict) -> str | None:
    """The hash of the config's content, by the kind of run it is (None where unknown)."""
    if cfg.get("method") == "parl_maddpg":
        from ..parl_crosscheck.settings import config_hash

        return config_hash(cfg)
    data = {k: v for k, v in cfg.items() if k != "config_hash"}
    if ":" in str(cfg.get("experiment", "")):
        from .env_run import EnvRunConfig

        return EnvRunConfig.from_dict(data).hash()
    from .config import ExperimentConfig

    return ExperimentConfig.from_dict(data).hash()


def check_folder(folder: Path) -> list[str]:
    """Every problem of one run folder, each a line naming its file."""
    problems: list[str] = []
    have = {name for name in FILES if (folder / name).exists()}
    cfg = _json(folder / "config.json", problems) if "config.json" in have else None
    if "config.json" not in have:
        problems.append("config.json: missing (every run folder starts with it)")
    man = _json(folder / "manifest.json", problems) if "manifest.json" in have else None
    finished = man is not None and man.get("status") == "finished"
    if cfg is not None:
        missing = [k for k in ("experiment", "method", "seed") if k not in cfg]
        if missing:
            problems.append(f"config.json: missing field(s) {missing}")
        elif cfg.get("config_hash"):
            try:
                got = _recomputed_hash(cfg)
            except (ValueError, TypeError) as err:
                problems.append(f"config.json: not a valid config ({str(err).splitlines()[0]})")
            else:
                if got != cfg["config_hash"]:
                    problems.append(f"config.json: config_hash {cfg['config_hash']} is not its "
                                    f"content's ({got})")  # fmt: skip
    if man is not None and cfg is not None and man.get("config_hash") not in (
        None, cfg.get("config_hash")
    ):  # fmt: skip
        problems.append(f"manifest.json: config_hash {man.get('config_hash')} is not "
                        f"config.json's ({cfg.get('config_hash')})")  # fmt: skip
    if finished:
        needed = ["returns.npz"] + ([] if (cfg or {}).get("method") == "parl_maddpg"
                                    else ["learn.npz", "eval.json"])  # fmt: skip
        for name in needed:
            if name not in have:
                problems.append(f"{name}: missing, but manifest.json marks the run finished")
    if "returns.npz" in have:
        z = _npz(folder / "returns.npz", problems)
        if z is not None:
            _check_returns(z, cfg, man if finished else None, problems)
    if "learn.npz" in have:
        z = _npz(folder / "learn.npz", problems)
        if z is not None and not {"columns", "rows"} <= set(z):
            problems.append(f"learn.npz: missing arrays {sorted({'columns', 'rows'} - set(z))}")
        elif z is not None and z["rows"].ndim == 2 and z["rows"].shape[1] != z["columns"].size:
            problems.append(f"learn.npz: rows of {z['rows'].shape[1]} columns for "
                            f"{z['columns'].size} column names")  # fmt: skip
    if "eval.json" in have:
        _json(folder / "eval.json", problems)
    return problems


def _check_returns(z: dict, cfg: dict | None, man: dict | None, problems: list[str]) -> None:
    if not {"returns", "agent_names", "teams"} <= set(z):
        problems.append(f"returns.npz: missing arrays "
                        f"{sorted({'returns', 'agent_names', 'teams'} - set(z))}")  # fmt: skip
        return
    r, n = z["returns"], z["agent_names"].size
    if r.ndim != 2 or r.shape[1] != n or z["teams"].size != n:
        problems.append(f"returns.npz: shape {r.shape} for {n} agents and {z['teams'].size} "
                        "teams")  # fmt: skip
        return
    bad = int((~np.isfinite(r)).sum())
    if bad:
        problems.append(f"returns.npz: {bad} non-finite value(s) (NaN or inf)")
    episodes = man.get("episodes", (cfg or {}).get("episodes")) if man else None
    if episodes is not None and r.shape[0] != episodes:
        problems.append(f"returns.npz: {r.shape[0]} episodes, but the finished run has "
                        f"{episodes}")  # fmt: skip


def check(results: Path) -> tuple[int, list[str]]:
    """(exit code, report lines) for every run folder under ``results``."""
    results = Path(results)
    if not results.is_dir():
        raise ValueError(f"--results {results} is not a folder")
    folders = run_folders(results)
    lines, damaged = [], 0
    for folder in folders:
        problems = check_folder(folder)
        damaged += bool(problems)
        lines += [f"{folder}: {p}" for p in problems]
    n = len(lines)
    head = (f"checked {len(folders)} run folder(s) under {results}: "
            + (f"{n} problem(s) in {damaged} folder(s)" if n else "no problems"))  # fmt: skip
    return (PROBLEMS if n else OK), [*lines, head]
