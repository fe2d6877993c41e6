"""The documents' names and numbers are the repository's, kind by kind: every ``--set``
path and every dotted config field a document names is one that ``reproduce config
--describe`` lists; every decision-ID range is REPRODUCIBILITY.md's; each dated heading of
a pre-registration is not later than the commit that added it (or a dated correction in
the same file gives the commit's time); the file sizes results/runs/README.md quotes are
the committed files'; and what a document says a make target does about the comparison
with the committed runs is what the Makefile's recipe does."""

from __future__ import annotations

import functools
import re
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

from tests.git_history import git, require_history

ROOT = Path(__file__).resolve().parents[1]
SKIP = {".venv", ".parl-venv", ".git", "out", "__pycache__", ".pytest_cache", ".ruff_cache"}
DOCS = sorted(
    [ROOT / "README.md", ROOT / "REPRODUCIBILITY.md", ROOT / "ARCHITECTURE.md"]
    + list((ROOT / "docs").rglob("*.md"))
    + [p for p in (ROOT / "results").rglob("*.md") if not SKIP & set(p.parts)]
    + [ROOT / "reproduce" / "paper_data" / "README.md"]
)
"""Every document a reader follows: the top-level ones, docs/, every note under results/."""
REPRO = (ROOT / "REPRODUCIBILITY.md").read_text()


def _name(doc: Path) -> str:
    return str(doc.relative_to(ROOT))


# ------------------------------------------------------------------ config paths ------
@functools.cache
def _fields() -> frozenset[str]:
    """Every path ``reproduce config --describe`` lists, for each paper or benchmark scene
    and for the mpe2 env the documents train (its factory's keyword arguments included)."""
    from reproduce.protocol import BENCHMARKS, EXPERIMENTS
    from reproduce.run.describe import describe_env_run, describe_run

    texts = [describe_run(e) for e in (*EXPERIMENTS, *BENCHMARKS)]
    texts.append(describe_env_run("mpe2.simple_spread_v3:parallel_env"))
    return frozenset(m for t in texts for m in re.findall(r"^([\w.]+)(?: = |:$)", t, re.M))


def _stability_fields() -> set[str]:
    """``reproduce stability table --set`` sets a field of the stability rule instead."""
    from reproduce.analysis.stability import StabilityRule

    return set(StabilityRule.__dataclass_fields__)


PLACEHOLDERS = {"KEY", "NAME"}
"""``--set env.KEY=VALUE``: a placeholder, not a field."""


def test_every_set_path_the_documents_name_exists():
    """``--set NAME=VALUE`` in any document: NAME is a field of ``config --describe`` (of
    the stability rule on a ``stability table`` line)."""
    wrong = []
    for doc in DOCS:
        for line in doc.read_text().splitlines():
            for path in re.findall(r"--set ([\w.]+)=", line):
                if path.split(".")[-1] in PLACEHOLDERS:
                    continue
                known = _stability_fields() if "stability table" in line else _fields()
                if path not in known:
                    wrong.append(f"{_name(doc)}: --set {path}")
    assert not wrong, "\n".join(wrong)


def _d_rows() -> list[tuple[str, str, str]]:
    """(section, decision ID, its row) of every D table of REPRODUCIBILITY.md."""
    rows, section = [], ""
    for line in REPRO.splitlines():
        if line.startswith("## "):
            section = line[3:]
        m = re.match(r"\| (D\d+) \|", line)
        if m:
            rows.append((section, m[1], line))
    return rows


def test_every_config_field_of_the_decision_tables_exists():
    """A dotted field in a D table's row (`maddpg.optim.actor_lr`, `mutation.growth`) is a
    ``config --describe`` path: in full, or, in the environment's table (whose fields are
    the scene config's), below ``env.``; ``maddpg.*`` stands for every field below it."""
    wrong = []
    for section, did, row in _d_rows():
        for quoted in re.findall(r"`([^`]+)`", row):
            m = re.match(r"([a-z_]+(?:\.[a-z_*]+)+)\s*(?:=|$)", quoted)
            if not m:
                continue
            path = m[1]
            if path.endswith(".*"):
                ok = any(f.startswith(path[:-1]) for f in _fields())
            else:
                ok = path in _fields() or (
                    section.startswith("Environment") and f"env.{path}" in _fields()
                )
            if not ok:
                wrong.append(f"{did}: `{quoted}`")
    assert _d_rows() and not wrong, "\n".join(wrong)


def test_the_old_field_paths_are_refused_by_the_describe_list():
    """What the check above caught: ``optim.actor_lr`` is no field; ``--set`` needs
    ``maddpg.optim.actor_lr``."""
    assert "optim.actor_lr" not in _fields() and "maddpg.optim.actor_lr" in _fields()


# ------------------------------------------------------------------ decision IDs ------
PARTIAL = ("D1–D25 from the team's design notes",)
"""Ranges from D1 that are meant to stop short of the last decision, with their words."""


def test_every_decision_id_range_is_reproducibilitys():
    """Every "D1–Dn" in a document ends at the last ID REPRODUCIBILITY.md defines, but the
    ranges of ``PARTIAL``, which say what part they are."""
    last = max(int(n) for n in re.findall(r"^\| D(\d+) \|", REPRO, flags=re.M))
    wrong = []
    for doc in DOCS:
        text = " ".join(doc.read_text().split())
        for m in re.finditer(r"\bD1[–-]D(\d+)\b", text):
            if int(m[1]) != last and not any(text.startswith(p, m.start()) for p in PARTIAL):
                wrong.append(f"{_name(doc)}: {text[max(0, m.start() - 40) : m.end() + 30]}")
    assert not wrong, f"REPRODUCIBILITY.md defines D1–D{last}:\n" + "\n".join(wrong)


# ------------------------------------------------------------------ pre-registrations -
@pytest.fixture(scope="module")
def history():
    require_history()


DATED = re.compile(r"^## (.+?) \((\d{4}-\d\d-\d\d)(?:, (\d\d:\d\d) UTC)?\)", re.M)
"""A dated heading: ``## Amendment 1 (2026-12-15, 15:50 UTC), ...``."""


def _stated(date: str, time: str | None) -> datetime:
    """The latest moment the heading's date (and minute) allows."""
    return datetime.fromisoformat(f"{date}T{time or '23:59'}:59+00:00")


def _added(path: str, heading: str) -> tuple[str, datetime]:
    """The first commit whose change to ``path`` added ``heading``, and its time."""
    shas = git("log", "--reverse", "--format=%H", "-S", heading, "--", path).split()
    if not shas:  # not committed yet: the commit that adds it is dated after the heading
        return "", datetime.now(UTC)
    return shas[0], datetime.fromisoformat(git("show", "-s", "--format=%cI", shas[0]))


def test_each_dated_heading_of_a_preregistration_is_not_after_its_commit(history):
    """A heading that dates itself later than the commit that added it (a pre-registration
    that says it was written after it was committed) is wrong, unless a dated correction in
    the same file names that commit and gives its time (the pre-registration's text is not
    edited after the fact)."""
    wrong = []
    for pre in sorted((ROOT / "results").rglob("PREREGISTRATION.md")):
        rel, text = str(pre.relative_to(ROOT)), pre.read_text()
        joined = " ".join(text.split())
        for m in DATED.finditer(text):
            sha, at = _added(rel, f"## {m[1]} (")
            if at.astimezone(UTC) >= _stated(m[2], m[3]) - _slack(m[3]):
                continue
            said = f"dated {at.astimezone(UTC):%H:%M:%S} UTC"
            corrected = (
                f"{sha[:7]}, is {said}" in joined and f"Its time is {at:%H:%M} UTC" in joined
            )
            if not corrected:
                wrong.append(f"{rel}: '{m[0]}' is later than {sha[:7]} ({at.isoformat()})")
    assert not wrong, "\n".join(wrong)


def _slack(time: str | None):
    """A heading's minute covers its 60 seconds; a date alone, the whole day."""
    return timedelta(seconds=59) if time else timedelta(hours=23, minutes=59, seconds=59)


def test_the_amendment_heading_that_was_late_is_corrected(history):
    """The case the check above was written for: Amendment 1 says 15:50 UTC, its commit
    2b8ba6d is dated 15:45:23; the correction at the file's end says so."""
    pre = "results/calibration/PREREGISTRATION.md"
    sha, at = _added(pre, "## Amendment 1 (")
    assert sha.startswith("2b8ba6d") and f"{at:%H:%M:%S}" == "15:45:23"
    (m,) = [m for m in DATED.finditer((ROOT / pre).read_text()) if m[1] == "Amendment 1"]
    assert _stated(m[2], m[3]) - _slack(m[3]) > at  # late as written: only the note saves it
    assert "## Correction (" in (ROOT / pre).read_text()


# ------------------------------------------------------------------ file sizes --------
SIZE = re.compile(r"about ([\d.]+) (KB|MB) each(?: in (\w+))?|, ([\d.]+) (KB|MB) in (\w+)")
UNIT = {"KB": 1e3, "MB": 1e6}


def test_the_file_sizes_the_run_folder_readme_quotes_are_the_files():
    """results/runs/README.md's table: a row naming committed files and their size ("about
    N KB each", per experiment where it says "in prediction") is within 10% of every such
    committed file; a file that is not committed (its size cannot be checked here) is
    skipped."""
    runs = ROOT / "results" / "runs"
    checked, wrong = 0, []
    for row in (runs / "README.md").read_text().splitlines():
        if not row.startswith("| `"):
            continue
        names = re.findall(r"`([\w.]+\.\w+)`", row.split("|")[1])
        for m in SIZE.finditer(row):
            value, unit, where = (m[1], m[2], m[3]) if m[1] else (m[4], m[5], m[6])
            for name in names:
                files = [f for f in runs.glob(f"*/*/*/{name}")
                         if where is None or f.relative_to(runs).parts[0] == where]  # fmt: skip
                for f in files:
                    checked += 1
                    quoted, size = float(value) * UNIT[unit], f.stat().st_size
                    if abs(size - quoted) > 0.1 * size:
                        wrong.append(
                            f"{f.relative_to(ROOT)}: {size:,} bytes, quoted {value} {unit}"
                        )
    assert checked, "results/runs/README.md quotes no size of a committed file"
    assert not wrong, "\n".join(wrong)


# ------------------------------------------------------------------ make targets ------
def _recipes() -> dict[str, str]:
    """Each Makefile target's recipe (its tab-indented lines)."""
    out, current = {}, []
    for line in (ROOT / "Makefile").read_text().splitlines():
        m = re.match(r"^([\w-]+(?: [\w-]+)*):(?!=)(.*)$", line)
        if m and "=" not in m[2]:
            current = m[1].split()
            for t in current:
                out.setdefault(t, "")
        elif line.startswith("\t"):
            for t in current:
                out[t] += line + "\n"
        elif not line.startswith("#"):
            current = [] if not line.strip() else current
    return out


NONE = re.compile(r"no comparison|makes no comparison|no `--against`", re.I)
SOME = re.compile(r"compar", re.I)


def _claims(text: str) -> list[tuple[str, bool, str]]:
    """(target, says it compares, the sentence) for every sentence or table row that names
    one plain `make TARGET` (no variables after it) and says whether it compares."""
    lines = text.splitlines()
    units = [ln for ln in lines if ln.startswith(("|", "#"))]
    for para in re.split(r"\n(?:\s*\n|[|#].*\n)+", text):
        units += re.split(r"(?<=[.:;])\s+(?=[A-Z`(])", " ".join(para.split()))
    out = []
    for unit in units:
        targets = set(re.findall(r"`make ([\w-]+)`", unit))
        if len(targets) != 1 or not SOME.search(unit):
            continue
        out.append((targets.pop(), not NONE.search(unit), unit))
    return out


def test_what_the_documents_say_a_make_target_compares_is_what_it_does():
    """For the targets whose recipe runs the pipeline itself (``reproduce-all`` or
    ``reproduce all``): a sentence saying it compares with the committed runs is about a
    recipe that passes ``--against``, one saying it makes no comparison about one that
    does not."""
    recipes = {t: r for t, r in _recipes().items() if re.search(r"reproduce[- ]all", r)}
    wrong, seen = [], 0
    for doc in (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))):
        for target, compares, unit in _claims(doc.read_text()):
            if target not in recipes:
                continue
            seen += 1
            does = "--against" in recipes[target]
            if compares != does:
                wrong.append(f"{_name(doc)}: `make {target}` {'does' if does else 'makes no'} "
                             f"comparison, yet: {unit.strip()}")  # fmt: skip
    assert seen >= 3, "the documents no longer say which targets compare: update this test"
    assert not wrong, "\n".join(wrong)


def test_the_old_quick_sentence_is_caught():
    """The statement this check was written for: `make quick` has no comparison step."""
    old = ("`make quick` runs the same pipeline shrunk to a few minutes into `out/quick/` — a "
           "smoke check, not a result; its runs have no committed twin, so the comparison "
           "step says so and skips.")  # fmt: skip
    [(target, compares, _)] = _claims(old)
    assert target == "quick" and compares and "--against" not in _recipes()["quick"]


# ------------------------------------------------------------ the lockstep rerun ------
def test_the_lockstep_protocol_time_the_readme_quotes_fits_its_runs():
    """README.md's measured lockstep protocol: its 40 runs are in
    results/reruns/amd-epyc-lockstep/, trained in lockstep with fast kernels on that CPU in
    every sitting, and the hours it quotes are no less than their cores' time on the 2
    cores it names (each run's share summed, halved) and at most a quarter more (idle
    tails, light work beside it); REPRODUCIBILITY.md quotes the same hours."""
    import json

    said = re.search(r"\*\*(\d+\.\d) h\*\* for the 40 runs on a 2-core AMD EPYC",
                     " ".join((ROOT / "README.md").read_text().split()))  # fmt: skip
    assert said, "README.md no longer quotes the measured lockstep protocol"
    hours = float(said.group(1))
    manifests = sorted((ROOT / "results/reruns/amd-epyc-lockstep/runs").glob("*/*/*/manifest.json"))
    runs = [json.loads(m.read_text()) for m in manifests]
    assert len(runs) == 40 and all(r["status"] == "finished" for r in runs)
    assert all(r["hardware"]["processor"] == "AMD EPYC" for r in runs)
    assert all(set(r["kernels"]) == {"fast"} and min(r["lockstep_seeds"]) > 1 for r in runs)
    core = sum(r["wall_time_s"] for r in runs) / 2 / 3600
    assert core - 0.05 <= hours <= core * 1.25, (hours, core)
    assert f"**{hours} h** for the 40 runs" in " ".join(REPRO.split())
