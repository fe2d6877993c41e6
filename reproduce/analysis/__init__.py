"""Analysing finished runs: metrics, statistics, Tables 4 / 5, figures, verdicts and the
README writer (nothing here trains, and nothing here knows a study: ``reproduce/studies``)."""
