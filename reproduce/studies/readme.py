"""The studies' sections of ``results/README.md``: each embeds the table its study's
``report`` step wrote, and is absent where the results folder holds no such table."""

from __future__ import annotations

from pathlib import Path

from .reruns.compare import headline


def sections(results_dir: Path, tables: dict) -> tuple[list[str], list[str]]:
    """``analysis.report.Sections`` of the main README: above the protocol's verdicts, the
    summary; below them, the calibration's and every other study's sections."""
    from .calibration.report import calibrated_tables, calibration_sections
    from .summary import summary_section

    calibrated = calibrated_tables(results_dir)
    above = summary_section(results_dir, tables, calibrated)
    below = calibration_sections(results_dir, tables, calibrated) + study_sections(results_dir)
    return above, below


def _body(path: Path) -> list[str]:
    """The table file without its title line."""
    lines = path.read_text().splitlines()
    return lines[1:] if lines and lines[0].startswith("# ") else lines


def _section(title: str, intro: str, body: list[str]) -> list[str]:
    return ["", f"## {title}", "", intro, *body]


def study_sections(results_dir: Path) -> list[str]:
    results_dir = Path(results_dir)
    out: list[str] = []
    rob = results_dir / "robustness" / "table.md"
    if rob.exists():
        out += _section(
            "Robustness: every claim under MPT-NCE's readings",
            "Is a verdict a property of one reading? MPT-NCE under the readings the paper "
            'allows (D9 with D15, D10, D11, a Table 3 variant; REPRODUCIBILITY.md, "The '
            "readings grid\"), each against the calibrated protocol's MADDPG runs (and "
            "`literal-terminal` against its own, D15 being a setting of both methods), on "
            "the calibrated scenes. "
            "From [robustness/table.md](robustness/table.md) (`reproduce robustness report`)"
            + (
                "; every Table 4 / 5 row's % and CI per reading, beside the paper's: "
                "[robustness/fig_robustness.png](robustness/fig_robustness.png)."
                if (results_dir / "robustness" / "fig_robustness.png").exists()
                else "."
            ),
            _body(rob),
        )
    stab = results_dir / "stability" / "summary.md"
    if stab.exists():
        out += _section(
            "Table 5's stability rule: the readings the paper's own MADDPG numbers allow",
            "D22 (a band of +-10% of a curve's own final value) cannot be met by a curve that "
            "ends near zero, yet the paper's MADDPG settles such curves. 24 readings of the "
            "rule's sentence (D30-D32) were fitted on our MADDPG's stable times against the "
            "paper's six MADDPG rows of Table 5, pre-registered in "
            "[stability/PREREGISTRATION.md](stability/PREREGISTRATION.md); every reading's "
            "fit: [stability/fit.md](stability/fit.md); Table 5 under every reading x scene "
            "reading: [stability/grid.md](stability/grid.md); the noise of our window means "
            "against D22's band: [stability/noise.md](stability/noise.md). From "
            "`reproduce stability report`:",
            ["", *stab.read_text().splitlines()],
        )
    parl = results_dir / "parl_crosscheck" / "table.md"
    if parl.exists():
        out += _section(
            "PARL's own MADDPG against our port (simple_tag)",
            "PARL 2.2.1's `parl.algorithms.MADDPG` in PaddlePaddle 2.6.2 on our `simple_tag`, "
            "against our MADDPG's benchmark runs of the same scene and settings. From "
            "[parl_crosscheck/table.md](parl_crosscheck/table.md) (`reproduce parl-crosscheck "
            "report`); curves: [parl_crosscheck/fig_curves.png](parl_crosscheck/fig_curves.png).",
            _body(parl),
        )
    bench = results_dir / "benchmark" / "table.md"
    if bench.exists():
        fig = results_dir / "benchmark" / "fig_benchmark.png"
        curves = " (no benchmark run has finished: no curves yet)."
        if fig.exists():
            curves = " curves: [benchmark/fig_benchmark.png](benchmark/fig_benchmark.png)."
        out += _section(
            "Standard benchmark: MPE's simple_tag and simple_world_comm",
            "No reading of the paper is in question here: mpe2-exact scenes, PARL's "
            "settings, both methods at their defaults; the paper scenes' protocols beside "
            "them. From [benchmark/table.md](benchmark/table.md) (`reproduce benchmark "
            "report`);" + curves,
            _body(bench),
        )
    out += _rerun_section(results_dir)
    return out


def _rerun_section(results_dir: Path) -> list[str]:
    """One line per ``reruns/*/compare.md`` (``reproduce compare-rerun``): its verdict and
    how many rows differ."""
    lines = []
    for cmp in sorted(results_dir.glob("reruns/*/compare.md")):
        rel = cmp.relative_to(results_dir).as_posix()
        lines.append(f"- [{rel}]({rel}): {headline(cmp.read_text())}")
    if not lines:
        return []
    return _section(
        "Reruns on other CPU kernels against the committed runs",
        "Committed runs retrained elsewhere (or under another CPU's kernels), judged against "
        "the committed seeds of the same config by `reproduce compare-rerun` "
        '(REPRODUCIBILITY.md, "Rerunning on your own machine"):',
        ["", *lines],
    )
