"""``reproduce compare-rerun OTHER``: a reviewer's rerun folder against the committed runs
of the same configs, per Table 4 / 5 row and for the prediction rate, with a verdict at
the top whose false-alarm rate is the one it states (REPRODUCIBILITY.md, "Rerunning on
your own machine").

A rerun on another CPU type is not a copy of the committed run (its last bits part from
the first episodes, and training amplifies them), but a new draw from the same
distribution over seeds. So per group (same experiment, method and reading: the folder
that holds the seeds) a two-sample permutation test asks whether its n rerun seeds and m
committed seeds could be one sample, and a max-T test (Westfall and Young's single-step
method) makes one decision over all rows, however many there are and however they
correlate; ``RULES`` (printed with every output) states both. Config hashes decide what is
compared with what: a rerun whose hash no committed run has is refused by name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import combinations
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis import metrics, stats
from ...analysis.writers import md_table
from ...store.runfolder import RunLog, finished_by_hash, is_finished, load_run, read_manifest

ALPHA = 0.05
"""The chance of an overall 'differs' when the rerun is a draw from the committed runs."""
N_SPLITS = 9999
"""Random splits per group where the exact enumeration has more (seeded, so reproducible)."""
RULES = (
    "Verdict rules. Per group (same experiment, method and reading), the n rerun seeds and "
    "the m committed seeds are pooled and split into n and m in every possible way "
    f"(or {N_SPLITS:,} seeded random splits where there are more): a two-sample "
    "permutation test, one split for all rows of the group, since they are measured on "
    "the same runs. Each row's statistic is the distance between the two means in "
    "standard errors (the pooled sd times sqrt(1/n + 1/m)); its family-wise p-value is the "
    "chance, over the splits of every group (independent runs, so their laws multiply), "
    "that the largest statistic of any row is at least as large (max-T). A row "
    f"**differs** when that p-value is at most {ALPHA}; the rerun differs when any row "
    "does, so a rerun drawn from the committed runs' distribution is called 'differs' at "
    f"most {ALPHA:.0%} of the time. 'differs beyond' is the distance at which a row would "
    "be flagged (the critical statistic times the row's standard error). A stable time "
    "that never settled counts as the episode budget, as in Table 5."
)


def pair(
    rerun_root: Path, committed_root: Path, lenient: bool = False
) -> tuple[list[tuple[Path, Path]], list[Path]]:
    """(rerun folder, committed folder) for every finished rerun, matched by config hash,
    and the reruns without a committed twin; ``ValueError`` naming each of those unless
    ``lenient`` (``reproduce-all --against``, where a --quick run has no twin). A rerun
    folder inside the committed one (``results/reruns/...``) is left out of the committed
    side, so no rerun is its own twin, and so is every other ``reruns/`` folder there."""
    reruns = finished_by_hash(rerun_root)
    committed = finished_by_hash(committed_root, skip=rerun_root, skip_reruns=True)
    if not reruns and not lenient:
        raise ValueError(f"no finished run under {rerun_root} (nothing to compare)")
    pairs = [(p, committed[h]) for h, p in reruns.items() if h in committed]
    lonely = [p for h, p in reruns.items() if h not in committed]
    if lonely and not lenient:
        raise ValueError(
            f"no committed run under {committed_root} has the config of: "
            + "; ".join(f"{p} (config_hash {h})" for h, p in reruns.items() if h not in committed)
        )
    return pairs, lonely


def run_values(run: RunLog) -> dict[str, float]:
    """Every compared quantity of one run: ``table4 <curve>`` (D23), ``table5 <curve>``
    (D22, the budget if never stable) and, with an evaluation, ``prediction rate`` (D24
    default definition, the largest scene count)."""
    out = {}
    for curve, m in metrics.run_metrics(run).items():
        out[f"table4 {curve}"] = m["stable_reward"]
        out[f"table5 {curve}"] = float(m["stable_time"] or m["episodes"])
    rates = [
        r for r in metrics.prediction_rate(run.evaluation)
        if r["definition"] == metrics.SUCCESS_DEFINITIONS[0]
    ]  # fmt: skip
    if run.experiment == "prediction" and rates:
        out["prediction rate"] = rates[0]["rate"]
    return out


def _at_least(null: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """The share of ``null`` at least ``t``, ties within rounding counted as equal."""
    t = np.asarray(t, dtype=float)
    return (null[None, :] >= t.reshape(-1, 1) * (1 - 1e-12) - 1e-15).mean(axis=1)


def _splits(n: int, total: int, label: str) -> tuple[np.ndarray, bool]:
    """Which ``n`` of the ``total`` pooled runs play the rerun, split by split: every
    split where there are at most N_SPLITS (the observed one, ``0..n-1``, among them), else
    N_SPLITS seeded random ones; and whether the enumeration is exact."""
    if math.comb(total, n) <= N_SPLITS:
        return np.array(list(combinations(range(total), n))), True
    rng = stats.rng_for(0, "rerun", label)
    return np.argsort(rng.random((N_SPLITS, total)), axis=1)[:, :n], False


def _group_null(
    x: np.ndarray, c: np.ndarray, label: str
) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray]:
    """Observed row distances, the max-over-rows distance under every split (or random
    splits), whether the enumeration was exact, and each row's standard error. ``x``: rows
    x n, ``c``: rows x m. A distance is |mean(a) - mean(b)| in standard errors: the pooled
    sample's sd times sqrt(1/n + 1/m) (0 where all values are equal). That scale is the
    same under every split, so it orders a row's splits as the plain difference of means
    does; it puts the rows, and groups of different n, on one scale for the max.

    The splits are enumerated here rather than by ``scipy.stats.permutation_test``, which
    refuses a sample of one observation, and one rerun seed is a reviewer's usual case."""
    pooled = np.concatenate([x, c], axis=1)
    n, m = x.shape[1], c.shape[1]
    idx, exact = _splits(n, n + m, label)
    picked = pooled[:, idx].sum(axis=-1)  # rows x splits
    diff = np.abs(picked / n - (pooled.sum(axis=1, keepdims=True) - picked) / m)
    se = pooled.std(axis=1, ddof=1) * math.sqrt(1 / n + 1 / m)
    null = np.divide(diff, se[:, None], out=np.zeros_like(diff), where=se[:, None] > 0)
    d = np.abs(x.mean(axis=1) - c.mean(axis=1))
    return np.divide(d, se, out=np.zeros_like(d), where=se > 0), null.max(axis=0), exact, se


def _family_p(nulls: Sequence[tuple[np.ndarray, bool]], t: np.ndarray) -> np.ndarray:
    """P(the largest distance of any group >= t) under independent groups' split laws."""
    below = np.ones(np.size(t))
    for null, exact in nulls:
        share = _at_least(null, t)
        if not exact:  # a random subset of splits: the observed one counts once more
            share = (share * null.size + 1) / (null.size + 1)
        below *= 1 - np.minimum(share, 1)
    return 1 - below


def judge(
    groups: Mapping[str, tuple[Sequence[Mapping[str, float]], Sequence[Mapping[str, float]]]],
) -> pd.DataFrame:
    """One row per (group, quantity) from values alone: ``groups`` maps a label to
    (rerun runs' values, committed runs' values), each a list of ``run_values`` dicts."""
    rows, nulls, sizes = [], [], {}
    for label, (mine, ref) in groups.items():
        qs = [q for q in mine[0] if all(q in v for v in mine) and all(q in v for v in ref)]
        x = np.array([[v[q] for v in mine] for q in qs], dtype=float)
        c = np.array([[v[q] for v in ref] for q in qs], dtype=float)
        observed, null, exact, se = _group_null(x, c, label)
        nulls.append((null, exact))
        sizes[label] = (x.shape[1], c.shape[1], null)
        for i, q in enumerate(qs):
            rows.append({"group": label, "quantity": q, "seeds": x.shape[1],
                         "rerun_mean": float(x[i].mean()), "committed_mean": float(c[i].mean()),
                         "committed_seeds": int(c.shape[1]), "distance_se": float(observed[i]),
                         "se": float(se[i])})  # fmt: skip
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    df["p_family"] = _family_p(nulls, df["distance_se"].to_numpy())
    # the critical distance: the smallest value any split reaches whose family-wise p <= ALPHA
    cands = np.unique(np.concatenate([n for n, _ in nulls]))
    ok = cands[_family_p(nulls, cands) <= ALPHA]
    df["critical_se"] = float(ok.min()) if ok.size else math.inf
    df["differs_beyond"] = df["critical_se"] * df["se"]
    df["smallest_p"] = float(_family_p(nulls, cands[-1:])[0])
    # a group can differ only if its own largest split reaches ALPHA family-wise (one
    # rerun seed against ten: p >= 1/11); its rows are not "consistent", they were not
    # tested at all
    untestable = {g: _untestable(n, m) for g, (n, m, null) in sizes.items()
                  if _family_p(nulls, null.max(initial=0.0))[0] > ALPHA}  # fmt: skip
    differs = df["p_family"] <= ALPHA
    df.loc[df["group"].isin(list(untestable)) & ~differs, "differs_beyond"] = math.inf
    df["verdict"] = [
        "differs" if d else untestable.get(g, "consistent")
        for g, d in zip(df["group"], differs, strict=True)
    ]
    return df


UNTESTABLE = "not testable"


def _untestable(n: int, m: int) -> str:
    """The verdict of a group that cannot differ, naming the side too small to tell."""
    return f"{UNTESTABLE} with {n} seed(s)" if n <= m else (
        f"{UNTESTABLE} with {m} committed seed(s)")  # fmt: skip


def compare(
    rerun_root: Path, committed_root: Path, pairs: list[tuple[Path, Path]] | None = None
) -> pd.DataFrame:
    """One row per (group, quantity); ``pairs``: those of ``pair`` where already found."""
    pairs = pair(rerun_root, committed_root)[0] if pairs is None else pairs
    members: dict[Path, list[tuple[Path, Path]]] = {}
    for rerun, committed in pairs:
        members.setdefault(committed.parent, []).append((rerun, committed))
    groups, extra = {}, {}
    for group, ms in sorted(members.items()):
        seeds_all = sorted(
            p.parent for p in group.glob("seed*/manifest.json") if is_finished(p.parent)
        )
        label = str(group.relative_to(committed_root))
        reruns = [load_run(r) for r, _ in ms]
        ref = {f: run_values(load_run(f)) for f in seeds_all}
        groups[label] = ([run_values(r) for r in reruns], list(ref.values()))
        same = [ref[c] if c in ref else run_values(load_run(c)) for _, c in ms]
        extra[label] = (",".join(str(r.seed) for r in reruns), same)
    df = judge(groups)
    if df.empty:
        return df
    df.insert(3, "rerun_seeds", [extra[g][0] for g in df["group"]])
    keys = zip(df["group"], df["quantity"], strict=True)
    same = [float(np.mean([v[q] for v in extra[g][1]])) for g, q in keys]
    df.insert(5, "committed_same_seeds_mean", same)
    return df


def overall(df: pd.DataFrame) -> tuple[str, int, float]:
    """The verdict over all rows (``differs``, ``consistent`` only where some group could
    have differed, else ``not testable with N seed(s)``), the rows that differ, and the
    family-wise p-value (the smallest row's)."""
    n = int((df["verdict"] == "differs").sum())
    if n:
        return "differs", n, float(df["p_family"].min())
    groups = untestable(df)
    if len(groups) < df["group"].nunique():
        return "consistent", 0, float(df["p_family"].min())
    kinds = sorted(set(groups.values()))
    verdict = kinds[0] if len(kinds) == 1 else f"{UNTESTABLE} (" + "; ".join(kinds) + ")"
    return verdict, 0, float(df["p_family"].min())


def untestable(df: pd.DataFrame) -> dict[str, str]:
    """Group -> its verdict, for each group that cannot differ."""
    sel = df[df["verdict"].str.startswith(UNTESTABLE)]
    return dict(zip(sel["group"], sel["verdict"], strict=True))


def verdict_line(df: pd.DataFrame) -> str:
    """The overall verdict, and the groups it does not cover where some were tested."""
    verdict = overall(df)[0]
    groups = untestable(df)
    if not groups or verdict.startswith(UNTESTABLE):
        return f"**{verdict}**"
    named = ", ".join(f"{g} ({v.removeprefix(UNTESTABLE + ' ')})" for g, v in groups.items())
    return f"**{verdict}**; not testable: {named}"


def fmt_value(x: float) -> str:
    return "NA" if not math.isfinite(x) else (f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.3f}")


def machines(pairs: Sequence[tuple[Path, Path]]) -> list[str]:
    """One line per side of ``pair``'s pairs: the CPU models and torch CPU capabilities its
    runs record."""
    out = []
    for side, folders in (("rerun", [r for r, _ in pairs]), ("committed", [c for _, c in pairs])):
        hws = [read_manifest(Path(f)).get("hardware", {}) for f in folders]
        cpus = sorted({str(h.get("processor") or "?") for h in hws})
        caps = sorted(
            {str(h.get("cpu_capability") or "not recorded (older manifest)") for h in hws}
        )
        out.append(f"- {side}: {'; '.join(cpus)}; torch CPU capability {', '.join(caps)}")
    return out


TITLE = "# Rerun against the committed runs: "
FOLDER = " Rerun folder: "


def headline(text: str) -> str:
    """The verdict and the count of differing rows, from a ``markdown`` output (what
    ``results/README.md`` lists per rerun folder)."""
    lines = text.splitlines()
    if not lines or not lines[0].startswith(TITLE):
        raise ValueError("not a compare-rerun output: its first line is not the verdict")
    counts = next((t for t in lines[1:] if t.strip()), "").split(FOLDER)[0]
    return f"{lines[0][len(TITLE) :]}; {counts}"


def power_line(df: pd.DataFrame) -> str:
    """What this comparison could have seen, for its n: the critical distance in standard
    errors, or that no split can reach ALPHA (one rerun seed against ten: p >= 1/11)."""
    crit, smallest = float(df["critical_se"].iloc[0]), float(df["smallest_p"].iloc[0])
    seeds = ", ".join(sorted({str(s) for s in df["seeds"]}))
    if (df["se"] == 0).all():
        return ("Every run gives every row the same value, so no split tells the rerun from "
                "the committed runs: there is nothing to flag.")  # fmt: skip
    if not math.isfinite(crit):
        return (f"With {seeds} rerun seed(s) per group this comparison cannot flag any "
                f"shift: the smallest family-wise p-value any split reaches is "
                f"{smallest:.3f} > {ALPHA}. Rerun 3 or more seeds per group for a test "
                "that can.")  # fmt: skip
    return (f"With {seeds} rerun seed(s) per group a row is flagged once its rerun mean "
            f"lies about {crit:.2f} standard errors or more from the committed mean ('differs "
            "beyond' gives it in the row's units); smaller shifts go unseen"
            + ("; a group marked 'not testable' has too few seeds to be flagged at all."
               if untestable(df) else "."))  # fmt: skip


def markdown(df: pd.DataFrame, rerun_root: Path, machines: Sequence[str] = ()) -> str:
    _, n, p = overall(df)
    head = [
        f"{TITLE}{verdict_line(df)}",
        "",
        f"{n} of {len(df)} rows differ (family-wise p = {p:.3f}; a row differs at p <= "
        f"{ALPHA}).{FOLDER}`{rerun_root}`.",
        *(["", *machines] if machines else []),
        "",
        RULES,
        "",
        power_line(df),
        "",
        "",
    ]
    header = ["group", "quantity", "rerun seeds", "rerun mean", "committed, same seeds"]
    header += ["committed, all seeds", "distance (SE)", "family-wise p"]
    header += ["differs beyond", "verdict"]
    rows = [
        [r["group"], r["quantity"], r["rerun_seeds"], fmt_value(r["rerun_mean"]),
         fmt_value(r["committed_same_seeds_mean"]),
         f"{fmt_value(r['committed_mean'])} ({r['committed_seeds']} seeds)",
         f"{r['distance_se']:.2f}", f"{r['p_family']:.3f}",
         fmt_value(r["differs_beyond"]) if math.isfinite(r["differs_beyond"]) else "never",
         f"**{r['verdict']}**"]
        for _, r in df.iterrows()
    ]  # fmt: skip
    return "\n".join(head) + md_table(header, rows)
