"""Analysing finished runs: metrics, statistics, tables, figures, verdicts and the README
(nothing here trains; ``reproduce/run`` writes what these read)."""
