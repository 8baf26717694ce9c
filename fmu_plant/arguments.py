"""Checks of the numbers the command line is given: one line naming the option (exit code 2), not a traceback
from deep inside numpy (``--seed -1``) or a run that never ends."""

from __future__ import annotations

import math
import numbers

from .core.errors import QuadcosimError


class ArgumentValueError(QuadcosimError, ValueError):
    """A command-line number is out of its range."""


def _range(low, high) -> str:
    if low is not None and high is not None:
        return f"from {low:g} to {high:g}"
    return f">= {low:g}" if low is not None else f"<= {high:g}"


def whole_number(option: str, value, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int if it is a whole number in [low, high]; else an :class:`ArgumentValueError`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or \
            (low is not None and value < low) or (high is not None and value > high):
        raise ArgumentValueError(f"{option}: expected a whole number {_range(low, high)}, got {value!r}")
    return int(value)


def real_number(option: str, value, low: float | None = None, high: float | None = None,
                above: bool = False) -> float:
    """``value`` as a float if it is finite and in [low, high] (``above``: strictly above ``low``)."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value) and \
        (low is None or (value > low if above else value >= low)) and (high is None or value <= high)
    if not ok:
        what = f"> {low:g}" if above and high is None else _range(low, high)
        raise ArgumentValueError(f"{option}: expected a finite number {what}, got {value!r}")
    return float(value)


#: numpy's seeds are unsigned; a seed is kept below 2**32 so that every tool (SB3, gymnasium) takes it
SEED_MAX = 2**32 - 1

__all__ = ["SEED_MAX", "ArgumentValueError", "real_number", "whole_number"]
