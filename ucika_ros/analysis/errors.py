"""Errors of the analysis layer. All are ``ValueError``s whose message names the culprit."""

from __future__ import annotations

__all__ = ["AnalysisError", "TankDataError", "MetricsError"]


class AnalysisError(ValueError):
    """Base class: input the analysis cannot use."""


class TankDataError(AnalysisError):
    """A tank-trial file is unusable; the message names the file and the line or column."""


class MetricsError(AnalysisError):
    """A metric cannot be computed from this record (too short, no oscillation, ...)."""
