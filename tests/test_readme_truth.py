"""What README.md and REPRODUCIBILITY.md state by hand agrees with the repository: the
verbs of the command line, the range of decision IDs, the run counts and study statuses,
the cluster-cost arithmetic, and the calibration's screen and selection. Numbers of the
verdicts themselves are not restated by hand: results/README.md's summary, written by the
pipeline, holds them."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

from reproduce.cli import build_parser
from reproduce.run.runlog import is_finished

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
REPRO = (ROOT / "REPRODUCIBILITY.md").read_text()
RESULTS = ROOT / "results"
WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7}


def _verbs() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sorted(sub.choices)


def _finished(root: Path) -> tuple[int, int]:
    folders = [m.parent for m in root.glob("**/seed*/config.json")]
    return sum(is_finished(f) for f in folders), len(folders)


def test_readme_and_the_cli_docstring_name_every_verb():
    import reproduce.cli

    missing = [v for v in _verbs() if f"`{v}`" not in README and f"`{v} " not in README]
    assert not missing, f"README.md's verb list lacks {missing}"
    doc = reproduce.cli.__doc__
    word = r"(?<![\w-]){}(?![\w-])"
    assert not [v for v in _verbs() if not re.search(word.format(re.escape(v)), doc)]


def test_decision_id_ranges_stated_are_the_ones_defined():
    defined = max(int(n) for n in re.findall(r"^\| D(\d+) \|", REPRO, flags=re.M))
    stated = re.findall(r"IDs D1[–-]D(\d+)", README + REPRO)
    assert stated and all(int(n) == defined for n in stated), (stated, defined)


def test_run_counts_stated_are_the_committed_ones():
    (n,) = re.findall(r"all (\d+) runs of the protocol", README)
    assert _finished(RESULTS / "runs") == (int(n), int(n))
    (n,) = re.findall(r"\(`results/calibrated/`, (\d+) runs\)", README)
    assert _finished(RESULTS / "calibrated" / "runs") == (int(n), int(n))


def test_nothing_is_called_in_progress_when_every_study_run_has_finished():
    studies = [RESULTS / "runs", RESULTS / "calibrated", RESULTS / "robustness"]
    studies.append(RESULTS / "benchmark")
    unfinished = sum(t - f for f, t in map(_finished, studies))
    said = [ln for ln in (README + REPRO).splitlines() if "in progress" in ln.lower()]
    assert unfinished or not said, f"all study runs finished, yet: {said}"


def test_cluster_cost_follows_the_whole_waves_rule():
    text = " ".join(README.split())
    m = re.search(r"the (\d+)-run protocol at (\d+)–(\d+) minutes a run is one wave, about "
                  r"(\d+) minutes, on (\d+) CPUs, and (\w+) waves, about (\d+) minutes, on "
                  r"(\d+)", text)  # fmt: skip
    assert m, "README's cluster cost sentence changed: update this test with it"
    runs, _, top, one, cpus_a, waves, minutes, cpus_b = m.groups()
    assert int(one) == int(top) and math.ceil(int(runs) / int(cpus_a)) == 1
    assert WORDS[waves] == math.ceil(int(runs) / int(cpus_b))
    assert int(minutes) == WORDS[waves] * int(top)


def test_calibration_screen_and_selection_are_stated_as_committed():
    rows = list(csv.DictReader((RESULTS / "calibration" / "screen.csv").open()))
    survive = {e: [r for r in rows if r["experiment"] == e and r["candidate"] != "default"
                   and r["survives"] == "True"] for e in ("prediction", "tracking")}  # fmt: skip
    text = " ".join(REPRO.split())
    (p,) = re.findall(r"in prediction (\d+) of the (\d+) non-default candidates survive", text)
    n_pred = sum(r["experiment"] == "prediction" and r["candidate"] != "default" for r in rows)
    assert (int(p[0]), int(p[1])) == (len(survive["prediction"]), n_pred)
    (t,) = re.findall(r"(\d+) candidates survive, (\w+) in the open arena and the walled "
                      r"`([\w-]+)`", text)  # fmt: skip
    walled = [r["candidate"] for r in survive["tracking"] if "arena=open" not in r["env"]]
    assert int(t[0]) == len(survive["tracking"]) and walled == [t[2]]
    assert WORDS[t[1]] == len(survive["tracking"]) - 1
    chosen = json.loads((RESULTS / "calibration" / "selection.json").read_text())
    assert chosen["prediction"]["matched"] and "in prediction a 1×1 arena" in README
    assert not chosen["tracking"]["matched"] and "in tracking no reading of the" in README


def test_the_own_environment_run_is_described_as_committed():
    """README's "On your own environment" quotes the committed run's curve."""
    from reproduce.analysis import metrics
    from reproduce.run.runlog import load_run

    run = load_run(RESULTS / "env_runs/mpe2.simple_spread_v3.parallel_env/maddpg/seed0")
    means = metrics.window_means(metrics.team_curves(run)["overall"], 1000)
    text = " ".join(README.split())
    for value in (means[0], means[1], means[-1]):
        assert f"−{abs(value):.1f}" in text, f"README does not state {value:.1f}"
    final = json.loads((run.folder / "eval.json").read_text())["final"]["mean_return"]
    assert f"−{abs(final['overall']):.2f} on 1,000 fresh episodes" in text


def test_parl_crosscheck_status_counts_the_committed_parl_runs():
    text = " ".join(REPRO.split())
    (n,) = re.findall(r"\*\*Status \([\d-]+\): (\d+) of 10 PARL seeds trained", text)
    assert _finished(RESULTS / "parl_crosscheck" / "runs")[0] == int(n)


def test_runs_stated_at_a_commit_are_the_manifests_that_record_it():
    """Each count of runs at a commit ("12 runs at ccbda14", "8 (after Amendment 1) at
    9b8863b", "the other 33 at dda00ab") is the committed manifests that record it."""
    commits = [json.loads(m.read_text())["commit"] for m in RESULTS.rglob("manifest.json")]
    text = " ".join(REPRO.split())
    stated = re.findall(r"(\d+) (?:runs |\([^)]*\) )?at ([0-9a-f]{7,})\b", text)
    assert len(stated) >= 4, "the protocols' commit counts changed form: update this test"
    wrong = [(n, sha, sum(c.startswith(sha) for c in commits)) for n, sha in stated]
    assert not [w for w in wrong if int(w[0]) != w[2]], wrong
