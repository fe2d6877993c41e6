"""LICENSE and CITATION.cff against pyproject.toml: the licence that pyproject.toml
declares (an SPDX string, PEP 639) is the LICENSE file's, and CITATION.cff names this
project as pyproject.toml does and the paper by the DOI the README gives. Building the
package prints no deprecation warning from its metadata and records the licence."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
CFF = (ROOT / "CITATION.cff").read_text()
LICENSES = {"MIT": "MIT License"}
"""SPDX identifier -> the first line of its licence text."""


def _cff(key: str, text: str = CFF) -> list[str]:
    """Every value of ``key: value`` in the CFF text (quotes removed), in order."""
    return [v.strip().strip('"') for v in re.findall(rf"^[\s-]*{key}: (.+)$", text, re.M)]


def test_the_license_file_is_the_one_pyproject_declares():
    assert isinstance(PROJECT["license"], str), "project.license must be an SPDX string"
    first = (ROOT / "LICENSE").read_text().splitlines()[0]
    assert first == LICENSES[PROJECT["license"]]


def test_citation_cff_names_this_project_and_the_paper():
    assert _cff("cff-version") == ["1.2.0"]
    assert _cff("title")[0] == PROJECT["name"] and _cff("version") == [PROJECT["version"]]
    assert _cff("abstract") == [PROJECT["description"]]
    assert _cff("license") == [PROJECT["license"]]
    paper = CFF.split("preferred-citation:", 1)[1]
    assert _cff("type", paper)[0] == "article"
    (doi,) = _cff("doi", paper)
    readme = (ROOT / "README.md").read_text()
    assert f"https://doi.org/{doi}" in readme.split("\n## ")[0], "README's pitch lacks the DOI"
    assert f"https://doi.org/{doi}" in (ROOT / "results" / "paper" / "README.md").read_text()
    names = _cff("family-names", paper)
    said = (ROOT / "reproduce" / "paper_data" / "README.md").read_text()
    assert f'from {", ".join(names)}, "' in " ".join(said.split())


def test_building_the_package_warns_of_nothing_and_records_the_license(tmp_path):
    """The wheel built from a copy (by this environment's setuptools, as the installed-package
    test builds it): no ``BuildBackendWarning`` and no deprecation, and its metadata carries
    the SPDX licence with LICENSE as its file."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    for pkg in ("paper_env", "agents", "reproduce"):
        shutil.copytree(ROOT / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                          "--no-build-isolation", "-w", str(tmp_path / "w"), str(src)],
                         capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    said = res.stdout + res.stderr
    assert "deprecat" not in said.lower() and "BuildBackendWarning" not in said, said[-3000:]
    [wheel] = (tmp_path / "w").glob("*.whl")
    with zipfile.ZipFile(wheel) as z:
        meta = z.read(next(n for n in z.namelist() if n.endswith(".dist-info/METADATA")))
    meta = meta.decode()
    assert f"License-Expression: {PROJECT['license']}\n" in meta
    assert "License-File: LICENSE\n" in meta
