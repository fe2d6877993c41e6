"""Every study's "before the runs" statement against the git history: the commit that added
its rule or pre-registration, against the first run's start time that the manifests record
(or, for the stability fit, which has no runs of its own, the commit of its first table).
And every such statement in the documents is one of those checked here.

Skipped where the history is not at hand (an exported tree, a shallow clone); CI clones in
full."""

from __future__ import annotations

import json
import re
import subprocess
from datetime import datetime
from pathlib import Path

import pytest

from tests.git_history import git, require_history

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
REPRO = " ".join((ROOT / "REPRODUCIBILITY.md").read_text().split())


@pytest.fixture(scope="module")
def history():
    require_history()


def _time(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def _commit(rev: str) -> tuple[str, datetime]:
    sha, when = git("show", "-s", "--format=%H %cI", rev).split()
    return sha, _time(when)


def _added(path: str) -> tuple[str, datetime]:
    """The commit that added ``path``, and its time."""
    (sha,) = git("log", "--diff-filter=A", "--format=%H", "--", path).split()
    return _commit(sha)


def _first_with(text: str, path: str) -> tuple[str, datetime]:
    """The first commit whose change to ``path`` (under any of its names) added ``text``."""
    names = set(git("log", "--follow", "--name-only", "--format=", "--", path).split())
    sha = git("log", "--reverse", "--format=%H", "-S", text, "--", *names).split()[0]
    return _commit(sha)


def _manifests(folder: Path) -> list[dict]:
    return [json.loads(m.read_text()) for m in sorted(folder.rglob("manifest.json"))]


def test_the_calibration_was_preregistered_before_its_first_run(history):
    """results/calibration/PREREGISTRATION.md: "before any calibration training run";
    REPRODUCIBILITY.md: "committed in 58e3aad before the first calibration run (e9bda7f)"."""
    pre = "results/calibration/PREREGISTRATION.md"
    assert "before any calibration training run" in " ".join((ROOT / pre).read_text().split())
    sha, at = _added(pre)
    runs = _manifests(RESULTS / "calibration" / "candidates")
    assert runs and at < min(_time(m["started_utc"]) for m in runs)
    (named, first) = re.findall(r"committed in (\w+) before the first calibration run \((\w+)\)",
                                REPRO)[0]  # fmt: skip
    assert sha.startswith(named)
    first_run = git("log", "--reverse", "--format=%H", "--", "results/calibration/candidates")
    assert first_run.split()[0].startswith(first)


def test_amendment_1_came_before_the_runs_it_affects(history):
    """Amendment 1 (2b8ba6d, "before the runs it affects"): the runs trained at a commit that
    holds it all started after it, among them every run of the candidates its re-screen
    added (none of which had a run before it)."""
    pre = "results/calibration/PREREGISTRATION.md"
    sha, at = _first_with("## Amendment 1", pre)
    (named,) = re.findall(r"Amendment 1 \((\w+), before the runs it affects\)", REPRO)
    assert sha.startswith(named)
    folder = RESULTS / "calibration" / "candidates"
    runs = [(p.relative_to(folder).parts[0], json.loads(p.read_text()))
            for p in sorted(folder.rglob("manifest.json"))]  # fmt: skip

    def holds(commit: str) -> bool:
        probe = ["git", "merge-base", "--is-ancestor", sha, commit]
        return subprocess.run(probe, cwd=ROOT).returncode == 0

    after = [(c, m) for c, m in runs if holds(m["commit"])]
    assert after and all(_time(m["started_utc"]) > at for _, m in after)
    added = {c for c, _ in after} - {c for c, m in runs if not holds(m["commit"])}
    assert added, "the amendment's re-screen added no candidate: reword the statement"
    assert all(_time(m["started_utc"]) > at for c, m in runs if c in added)


def test_the_stability_rule_was_preregistered_before_the_fits_first_table(history):
    """results/stability/PREREGISTRATION.md and REPRODUCIBILITY.md: "before the fit's first
    table" (the fit reads committed runs, so the commit order is what can be checked)."""
    pre = "results/stability/PREREGISTRATION.md"
    assert "before the fit's first table" in " ".join((ROOT / pre).read_text().split())
    assert "(committed before the fit's first table" in REPRO
    sha, at = _added(pre)
    fit, fit_at = _added("results/stability/fit.md")
    assert at < fit_at
    assert (
        subprocess.run(["git", "merge-base", "--is-ancestor", sha, fit], cwd=ROOT).returncode == 0
    )


def test_the_parl_rule_commit_is_the_one_the_report_and_reproducibility_name(history):
    """The PARL crosscheck's rule: the report states when it came from the manifests against
    ``RULE_COMMIT``, which must be the commit that added the rule and its time; the times
    REPRODUCIBILITY.md quotes must be the manifests'."""
    from reproduce.studies.parl_crosscheck import table as pct

    sha, at = _first_with("Difference = PARL mean - ours mean", pct.__file__)
    assert sha.startswith(pct.RULE_COMMIT[0]) and at == _time(pct.RULE_COMMIT[1])
    table = " ".join((RESULTS / "parl_crosscheck" / "table.md").read_text().split())
    assert f"Verdict rule ({pct.rule_timing(pct.side_runs(RESULTS))})." in table
    m = re.search(r"the verdict rule, committed in (\w+) at (\d\d:\d\d) UTC on ([\d-]+): "
                  r"after PARL seeds 0 and 1 had started \((\d\d:\d\d)\) and before either "
                  r"finished \((\d\d:\d\d)\), before seeds 2–9 started, and after our side's "
                  r"runs had finished \(on ([\d-]+);", REPRO)  # fmt: skip
    assert m, "REPRODUCIBILITY.md's PARL rule sentence changed: update this test with it"
    assert sha.startswith(m[1]) and at.strftime("%H:%M %Y-%m-%d") == f"{m[2]} {m[3]}"
    parl = {m_["seed"]: m_ for m_ in _manifests(RESULTS / "parl_crosscheck" / "runs")}
    first_two = [parl[0], parl[1]]
    assert {_time(x["started_utc"]).strftime("%H:%M") for x in first_two} == {m[4]}
    assert min(_time(x["finished_utc"]) for x in first_two).strftime("%H:%M") == m[5]
    assert all(_time(x["started_utc"]) < at < _time(x["finished_utc"]) for x in first_two)
    assert all(_time(parl[s]["started_utc"]) > at for s in range(2, 10))
    ours = _manifests(RESULTS / "benchmark" / "runs" / "simple_tag" / "maddpg")
    assert {x["finished_utc"][:10] for x in ours} == {m[6]}
    assert all(_time(x["finished_utc"]) < at for x in ours)


STATEMENT = re.compile(
    r"\b(?:written|committed)\b[^.]{0,60}?\bbefore\b"
    r"|\bbefore (?:the |any |either )[^.;:()]{0,40}?\b(?:runs?|finished|started|table|training)\b",
    re.IGNORECASE,
)
"""A statement that something came before a study's runs (or table)."""
CHECKED = (
    "before any calibration training run",
    "committed in 58e3aad before the first calibration run",
    "before the runs it affects",
    "before the fit's first table",
    "and before either finished",
    "before PARL's seeds 2-9 started",
    "written before e588d05 record as",  # manifests "written before" a commit: not a study
    "go at the end of this file, dated, before the runs they affect",  # the procedure
    "computed on the committed runs before this commit",  # what was computed: not in git
)
"""What the tests above check, and three sentences that are not statements git can check."""


def test_every_before_the_runs_statement_is_one_checked_here():
    docs = [ROOT / "README.md", ROOT / "REPRODUCIBILITY.md", *(ROOT / "docs").rglob("*.md")]
    docs += [p for p in RESULTS.rglob("*.md") if "runs" not in p.relative_to(RESULTS).parts]
    unchecked = []
    for doc in docs:
        text = " ".join(doc.read_text().split())
        for m in STATEMENT.finditer(text):
            around = text[max(0, m.start() - 80) : m.end() + 80]
            if not any(c in around for c in CHECKED):
                unchecked.append(f"{doc.relative_to(ROOT)}: ...{around}...")
    assert not unchecked, "check these against git log here:\n" + "\n".join(unchecked)
