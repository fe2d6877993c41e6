"""Moved to ``reproduce/run/envelope.py`` (the scripted-policy screen);
``results/calibration/PREREGISTRATION.md`` cites it by this, its path when the
calibration was pre-registered, and is not edited after the fact."""

from .run.envelope import *  # noqa: F403
