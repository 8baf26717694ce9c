"""Checks of the numbers the command line is given: one line naming the option (exit code 2), not a traceback
from deep inside numpy (``--seed -1``) or a run that never ends."""

from __future__ import annotations

import math
import numbers

from .errors import QuadcosimError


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


#: the largest whole number a count option takes unless it says otherwise (C int: what numpy and SB3 accept)
COUNT_MAX = 2**31 - 1


def _bound(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def whole(low: int | None = 0, high: int | None = COUNT_MAX):
    """An argparse ``type=`` for a whole-number option in [low, high]: a bad value (``-1``, ``abc``, ``1e300``,
    ``1.5``) is argparse's one error line naming the option, exit code 2."""
    import argparse

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except (TypeError, ValueError):
            value = None
        if value is None or (low is not None and value < low) or (high is not None and value > high):
            what = (f"from {_bound(low)} to {_bound(high)}" if low is not None and high is not None
                    else f">= {_bound(low)}" if low is not None else f"<= {_bound(high)}" if high is not None
                    else "")
            raise argparse.ArgumentTypeError(f"expected a whole number{' ' + what if what else ''}, got {text!r}")
        return value

    parse.__name__ = "whole number"
    return parse


def real(low: float | None = None, high: float | None = None, above: bool = False):
    """An argparse ``type=`` for a finite real option in [low, high] (``above``: strictly above ``low``): ``nan``,
    ``inf``, ``1e400``, ``abc`` or a value out of range is one error line naming the option, exit code 2."""
    import argparse

    def parse(text: str) -> float:
        try:
            return real_number("", float(text), low, high, above)
        except (TypeError, ValueError):
            if low is None and high is None:
                what = "finite number"
            else:
                lo = "" if low is None else (f"> {_bound(low)}" if above else f">= {_bound(low)}")
                hi = "" if high is None else f"<= {_bound(high)}"
                what = f"finite number {lo}{' and ' if lo and hi else ''}{hi}"
            raise argparse.ArgumentTypeError(f"expected a {what}, got {text!r}") from None

    parse.__name__ = "number"
    return parse


def one_line_parser_class():
    """An :class:`argparse.ArgumentParser` whose errors are one line (``PROG: error: MESSAGE (see PROG --help)``,
    exit code 2) instead of the usage block and the message; its subparsers are of the same class."""
    import argparse

    class OneLineErrorParser(argparse.ArgumentParser):
        def error(self, message):
            self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    return OneLineErrorParser


#: numpy's seeds are unsigned; a seed is kept below 2**32 so that every tool (SB3, gymnasium) takes it
SEED_MAX = 2**32 - 1

__all__ = ["COUNT_MAX", "SEED_MAX", "ArgumentValueError", "one_line_parser_class", "real", "real_number", "whole",
           "whole_number"]
