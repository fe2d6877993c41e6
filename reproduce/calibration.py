"""Moved to ``reproduce/run/calibration.py`` (the candidates, loss, tolerance and selection
rule); ``results/calibration/PREREGISTRATION.md`` cites it by this, its path when the
calibration was pre-registered, and is not edited after the fact."""

from .run.calibration import *  # noqa: F403
