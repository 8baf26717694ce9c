"""Linearisation of the plant about hover, three ways, for the analysis.

The one implementation is :mod:`cosim.linearize` (in the co-simulation layer, so that the LQR and
MPC blocks can design on the plant FMU too); these are its functions with their errors raised as
:class:`~analysis.errors.AnalysisError`:

* :func:`analytic_linearization`: the Jacobians generated from the one sympy definition;
* :func:`fmu_linearization`: the plant FMU as a black box (central differences over one
  communication step, then the matrix logarithm);
* :func:`directional_linearization`: the native FMU's directional derivatives (exact).

All three return a :class:`LinearModel` with the paper's inputs (u1, u2, g) and, by default,
the paper's outputs (x, y); ``outputs="state"`` gives the full state instead.
"""

from __future__ import annotations

import functools

from cosim import linearize as _impl
from cosim.linearize import LinearizationError, LinearModel

from .errors import AnalysisError


def _analysis_errors(fn):
    """``fn`` with a LinearizationError raised as an AnalysisError (same message)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except LinearizationError as e:
            raise AnalysisError(str(e)) from None

    return wrapper


analytic_linearization = _analysis_errors(_impl.analytic_linearization)
fmu_linearization = _analysis_errors(_impl.fmu_linearization)
directional_linearization = _analysis_errors(_impl.directional_linearization)

__all__ = ["LinearModel", "analytic_linearization", "directional_linearization", "fmu_linearization"]
