"""Errors of the analysis package (rooted in the project's hierarchy and in ValueError)."""

from fmikit.errors import QuadcosimError


class AnalysisError(QuadcosimError, ValueError):
    """An analysis cannot be done as asked (unknown signal, bad step, nonlinear law, ...)."""


class ComparisonError(AnalysisError):
    """Signals cannot be compared (non-uniform time grid, missing input, wrong lengths)."""
