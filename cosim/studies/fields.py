"""One varied field of a sweep file (a ``vary`` entry): its spec parsed into a :class:`Field`.

Grids (``values``, ``linspace``, ``range``) and random fields (``uniform``, ``normal``,
``choice``), each number finite; a grid's size is checked against the limit before its values
are generated. :mod:`cosim.studies.spec` reads the rest of the sweep file.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass
from functools import reduce

from fmikit.validation import short_repr

from .common import is_number

GRID_KINDS = ("values", "linspace", "range")
RANDOM_KINDS = ("uniform", "normal", "choice")
FIELD_KEYS = (*GRID_KINDS, *RANDOM_KINDS, "relative")


@dataclass(frozen=True)
class Field:
    """One varied scenario field.

    ``kind`` is 'grid' (``values`` holds the grid) or 'random' (``dist`` in
    'uniform' / 'normal' / 'choice' with ``args``). With ``relative`` the values are factors
    of the base scenario's value ``base_value``.
    """

    path: str
    kind: str
    values: tuple = ()
    dist: str = ""
    args: tuple = ()
    relative: bool = False
    base_value: float | None = None


def count_points(fields_, samples: int) -> int:
    """Points of a sweep with these fields: the product of the grid sizes, times ``samples`` if a field is random."""
    grid = reduce(operator.mul, (len(f.values) for f in fields_ if f.kind == "grid"), 1)
    return grid * (samples if any(f.kind == "random" for f in fields_) else 1)


def _grid_range(kind, arg, w, problems, max_values):
    """The values of a ``linspace`` or ``range`` grid (None after a problem); the number of
    values is checked against ``max_values`` before they are generated."""
    if isinstance(arg, Mapping):
        keys = ("start", "stop", "num") if kind == "linspace" else ("start", "stop", "step")
        extra = sorted(set(arg) - set(keys))
        if extra:
            problems.append(f"{w}: unknown key(s) {', '.join(map(repr, extra))} (allowed: {', '.join(keys)})")
        arg = [arg.get(k) for k in keys]
    if not _finite_numbers(arg, 3, "[start, stop, count]" if kind == "linspace" else "[start, stop, step]", w,
                           problems):
        return None
    start, stop, third = arg
    if kind == "linspace":
        if not (isinstance(third, int) and third >= 1):
            problems.append(f"{w}: count must be an integer >= 1, got {short_repr(third)}")
            return None
        if third > max_values:
            problems.append(f"{w}: count {third} is above the limit of {max_values} points (--max-points)")
            return None
        if third == 1:
            return (float(start),)
        return tuple(float(start + (stop - start) * i / (third - 1)) for i in range(third))
    if third <= 0 or stop < start:
        problems.append(f"{w}: need step > 0 and stop >= start, got {short_repr(arg)}")
        return None
    n = (stop - start) / third + 1e-9 + 1  # a float: 1e300 / 1e-300 is inf, not an OverflowError
    if not n <= max_values:
        problems.append(f"{w}: {n:.3g} values, above the limit of {max_values} points (--max-points)")
        return None
    n = int(math.floor(n))
    return tuple(round(start + i * third, 12) for i in range(n))


def _finite_numbers(arg, n: int, form: str, w: str, problems: list) -> bool:
    """True if ``arg`` is a list of ``n`` finite numbers; else the problem is appended (naming ``form``)."""
    if not (isinstance(arg, list) and len(arg) == n and all(is_number(a) for a in arg)):
        problems.append(f"{w}: expected {form} numbers, got {short_repr(arg)}")
        return False
    bad = [i for i, a in enumerate(arg) if not math.isfinite(a)]
    if bad:
        problems.append(f"{w}[{bad[0]}]: must be a finite number, got {short_repr(arg[bad[0]])}")
        return False
    return True


def _random_field(path, kind, arg, relative, w, problems):
    if kind == "choice":
        if not isinstance(arg, list) or not arg:
            problems.append(f"{w}: expected a non-empty list, got {short_repr(arg)}")
            return None
        if _non_finite(arg, w, problems):
            return None
        return Field(path, "random", dist="choice", args=tuple(arg), relative=relative)
    if not _finite_numbers(arg, 2, "[low, high]" if kind == "uniform" else "[mean, std]", w, problems):
        return None
    a, b = float(arg[0]), float(arg[1])
    if kind == "uniform" and not b > a:
        problems.append(f"{w}: need high > low, got {short_repr(arg)}")
        return None
    if kind == "normal" and not b >= 0:
        problems.append(f"{w}: std must be >= 0, got {short_repr(arg)}")
        return None
    return Field(path, "random", dist=kind, args=(a, b), relative=relative)


def _non_finite(values, w, problems) -> bool:
    """True (and a problem naming the item) if a number of ``values`` is NaN or inf."""
    bad = next((i for i, v in enumerate(values) if is_number(v) and not math.isfinite(v)), None)
    if bad is not None:
        problems.append(f"{w}[{bad}]: must be a finite number, got {values[bad]!r}")
    return bad is not None


def parse_field(path, spec, problems, where, max_values):
    """The :class:`Field` of one ``vary`` entry (None after a problem, appended to ``problems``);
    a grid of more than ``max_values`` values is refused before it is generated."""
    if not isinstance(spec, Mapping):
        problems.append(f"{where}: expected a mapping with one of {', '.join(GRID_KINDS + RANDOM_KINDS)}, "
                        f"got {short_repr(spec)}")
        return None
    unknown = sorted(set(spec) - set(FIELD_KEYS))
    if unknown:
        problems.append(f"{where}: unknown key(s) {', '.join(map(repr, unknown))} "
                        f"(allowed: {', '.join(FIELD_KEYS)})")
    kinds = [k for k in (*GRID_KINDS, *RANDOM_KINDS) if k in spec]
    if len(kinds) != 1:
        problems.append(f"{where}: give exactly one of {', '.join(GRID_KINDS + RANDOM_KINDS)}, got "
                        f"{', '.join(kinds) or 'none'}")
        return None
    kind = kinds[0]
    arg = spec[kind]
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        problems.append(f"{where}.relative: expected true or false, got {short_repr(relative)}")
        relative = False
    w = f"{where}.{kind}"
    if kind in RANDOM_KINDS:
        return _random_field(path, kind, arg, relative, w, problems)
    if kind == "values":
        if not isinstance(arg, list) or not arg:
            problems.append(f"{w}: expected a non-empty list, got {short_repr(arg)}")
            return None
        if _non_finite(arg, w, problems):
            return None
        vals = tuple(arg)
    else:
        vals = _grid_range(kind, arg, w, problems, max_values)
        if vals is None:
            return None
    return Field(path, "grid", values=vals, relative=relative)


def representative(f: Field):
    """A value of the field's kind (the first grid value or choice, the middle or mean), to check its path."""
    if f.kind == "grid":
        return f.values[0]
    if f.dist == "choice":
        return f.args[0]
    if f.dist == "uniform":
        return 0.5 * (f.args[0] + f.args[1])
    return f.args[0]
