"""The package works without a checkout: installed (not editable) into a fresh virtual
environment and run from a folder outside the checkout, ``reproduce-all --quick`` writes
every figure and table, the paper's numbers coming from the package's own data. The
dependencies are the test environment's (a ``.pth``), so that no download is needed."""

from __future__ import annotations

import filecmp
import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

from reproduce.paper_numbers import PAPER_DIR

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def test_the_committed_copy_of_the_paper_numbers_is_the_packages():
    assert PAPER_DIR == ROOT / "reproduce" / "paper_data"
    names = sorted(p.name for p in PAPER_DIR.iterdir())
    assert names == ["README.md", "claims.csv", "table4.csv", "table5.csv"]
    match, mismatch, errors = filecmp.cmpfiles(PAPER_DIR, ROOT / "results" / "paper", names,
                                               shallow=False)  # fmt: skip
    assert match == names, (mismatch, errors)


def test_an_installed_package_runs_the_quick_pipeline_from_any_folder(tmp_path):
    venv, elsewhere = tmp_path / "venv", tmp_path / "elsewhere"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    purelib = subprocess.run([str(py), "-c", code], capture_output=True, text=True, check=True)
    Path(purelib.stdout.strip(), "deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    # built from a copy (an in-tree build/ keeps files the checkout no longer has) by this
    # environment's setuptools, then installed into the fresh venv
    src, wheels = tmp_path / "src", tmp_path / "wheels"
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("pyproject.toml", "README.md"):
        src.mkdir(exist_ok=True)
        shutil.copy2(ROOT / name, src / name)
    for pkg in ("paper_env", "agents", "reproduce"):
        shutil.copytree(ROOT / pkg, src / pkg, ignore=skip)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "-w", str(wheels), str(src)], check=True)  # fmt: skip
    [wheel] = wheels.glob("*.whl")
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", str(wheel)],
                   check=True, cwd=tmp_path)  # fmt: skip
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "REPRODUCE_PAPER_DIR")}
    code = "import reproduce; print(reproduce.__file__)"
    where = subprocess.run([str(py), "-c", code], cwd=elsewhere, env=env, capture_output=True,
                           text=True, check=True)  # fmt: skip
    assert Path(where.stdout.strip()).is_relative_to(venv)  # the installed copy, not ROOT
    res = subprocess.run([str(venv / "bin" / "reproduce-all"), "--quick", "--results", "q",
                          "--no-tensorboard", "--jobs", "2"], cwd=elsewhere, env=env,
                         capture_output=True, text=True, timeout=900)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    out = elsewhere / "q"
    for name in ("table4", "table5", "prediction_rate"):
        assert (out / "tables" / f"{name}.md").stat().st_size > 0
    for stem in ("fig5_prediction_curves", "fig6_prediction_bars", "fig9_tracking_curves",
                 "fig10_tracking_bars", "fig4_prediction_scenes"):  # fmt: skip
        assert (out / "figures" / f"{stem}.png").stat().st_size > 0
    assert (out / "paper" / "table4.csv").read_bytes() == (PAPER_DIR / "table4.csv").read_bytes()
    assert "[paper/](paper/README.md)" in (out / "README.md").read_text()
