"""The points of a sweep: generated in the parent process in a fixed order, each with a hash.

The order is the grid in the order the fields are written, then the random draws of
``numpy.random.default_rng(seed)`` (``samples`` per grid combination), so a sweep is the same
set of points on any number of workers. A point's hash covers the base scenario, the values,
the record version and a salt (the plant FMUs' checksums): a journal never serves records of
another plant or base.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping

from .common import RECORD_VERSION, is_number


class Point:
    """One point: its id (its place in the order), its values (path -> value applied to the scenario) and its
    hash. Kept small (a sweep holds 10^5 of them): the paths are one tuple shared by every point that has them,
    the values a tuple; :attr:`values` gives the dict."""

    __slots__ = ("id", "hash", "_paths", "_values")
    _shared: dict = {}

    def __init__(self, id: int, values: Mapping, hash: str):
        paths = tuple(values)
        self._paths = Point._shared.setdefault(paths, paths)
        self._values = tuple(values.values())
        self.id = id
        self.hash = hash

    @property
    def values(self) -> dict:
        return dict(zip(self._paths, self._values))

    def __eq__(self, other):
        return isinstance(other, Point) and (self.id, self.hash, self._paths, self._values) == \
            (other.id, other.hash, other._paths, other._values)

    def __hash__(self):
        return hash((self.id, self.hash))

    def __repr__(self):
        return f"Point(id={self.id!r}, values={self.values!r}, hash={self.hash!r})"


def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True, default=str)


def point_hash(base: Mapping, values: Mapping, salt: str = "") -> str:
    """Hash of one point: the base scenario, the values, the record version and ``salt``."""
    h = hashlib.sha256()
    h.update(canonical_json({"record_version": RECORD_VERSION, "base": base, "values": values,
                             "salt": salt}).encode())
    return h.hexdigest()[:16]


def _draw(f, rng):
    if f.dist == "uniform":
        return float(rng.uniform(*f.args))
    if f.dist == "normal":
        return float(rng.normal(*f.args))
    return f.args[int(rng.integers(len(f.args)))]


def generate_points(sweep, salt: str = "") -> list[Point]:
    """All points of a :class:`~cosim.studies.spec.Sweep`, in a fixed order (independent of how
    they are run); relative fields are multiplied by their base value."""
    import numpy as np

    grid = [f for f in sweep.fields if f.kind == "grid"]
    rand = [f for f in sweep.fields if f.kind == "random"]
    rng = np.random.default_rng(sweep.seed)
    points = []
    combos = itertools.product(*(f.values for f in grid)) if grid else [()]
    for combo in combos:
        for _ in range(sweep.samples if rand else 1):
            values = dict(zip((f.path for f in grid), combo))
            for f in rand:
                values[f.path] = _draw(f, rng)
            applied = {}
            for f in sweep.fields:  # file order
                v = values[f.path]
                applied[f.path] = float(v) * f.base_value if f.relative and is_number(v) else v
            points.append(Point(len(points), applied, point_hash(sweep.base, applied, salt)))
    return points
