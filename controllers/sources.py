"""Signal sources: open-loop inputs, setpoint schedules and disturbances.

Every source is a :class:`~controllers.base.Block`. A :class:`Source` has no inputs and
one output whose value is a function of time, ``value(t)``; sources for the same signal
are added with :class:`Sum`. :class:`SetpointSteps` and :class:`Waypoints` write the
setpoint pair ``x_des, y_des``.

Event times are compared with a small tolerance (1e-9 s relative) so that an event at
0.5 s fires at the grid point t = 500 * 1e-3 s although that product is not exactly 0.5.
"""

from __future__ import annotations

import csv
import io
import math
from bisect import bisect_right
from collections.abc import Sequence
from pathlib import Path

from fmu_plant.core.errors import ScenarioError

from .base import Block

#: the largest CSV table read (bytes); ``/dev/zero`` or a huge file is refused, not read into memory
MAX_TABLE_BYTES = 64 * 1024 * 1024


def table_file(base_dir, file: str, key: str = "table") -> Path:
    """The table ``file`` of a scenario whose folder is ``base_dir``, resolved and kept inside it.

    A relative path is taken from the scenario's folder; the result (links resolved) must lie in
    that folder or a sub-folder, so a scenario cannot read (and echo parts of) ``/etc/passwd``
    or ``../../secret.csv``. Anything else is a :class:`ScenarioError` naming ``key.file``.
    """
    base = Path(base_dir).resolve()
    p = Path(file)
    resolved = (p if p.is_absolute() else base / p).resolve()
    if base != resolved and base not in resolved.parents:
        raise ScenarioError([f"{key}.file: {file!r} is outside the scenario's folder {str(base)!r}; tables are "
                             "read only from the scenario's folder and its sub-folders"])
    return resolved


def _clip(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[:n] + "..."


def _reached(t: float, event: float) -> bool:
    return t >= event - 1e-9 * max(1.0, abs(event))


class Source(Block):
    """A time function with one output signal."""

    inputs = ()

    def __init__(self, output: str, name: str | None = None):
        self.outputs = (output,)
        self.name = name or f"{type(self).__name__.lower()}_{output}"

    def value(self, t: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, t, u):
        return (self.value(t),)


class Constant(Source):
    def __init__(self, output: str, value: float, name: str | None = None):
        super().__init__(output, name)
        self.v = float(value)

    def value(self, t):
        return self.v


class Step(Source):
    """``before`` until ``time``, then ``value``."""

    def __init__(self, output: str, time: float, value: float, before: float = 0.0, name: str | None = None):
        super().__init__(output, name)
        self.time, self.v, self.before = float(time), float(value), float(before)

    def value(self, t):
        return self.v if _reached(t, self.time) else self.before


class Sine(Source):
    """offset + amplitude sin(2 pi frequency (t - start) + phase) from ``start`` on (offset before)."""

    def __init__(self, output: str, amplitude: float, frequency: float, offset: float = 0.0,
                 phase: float = 0.0, start: float = 0.0, name: str | None = None):
        super().__init__(output, name)
        self.amplitude, self.frequency = float(amplitude), float(frequency)
        self.offset, self.phase, self.start = float(offset), float(phase), float(start)

    def value(self, t):
        if not _reached(t, self.start):
            return self.offset
        return self.offset + self.amplitude * math.sin(
            2.0 * math.pi * self.frequency * (t - self.start) + self.phase)


class Gust(Source):
    """A gust window: ``value`` between ``start`` and ``end`` (0 outside).

    ``shape="rect"`` is a rectangular window; ``"one_minus_cosine"`` the standard
    1 - cos gust rising smoothly to ``value`` in the middle of the window and back to 0.
    """

    SHAPES = ("rect", "one_minus_cosine")

    def __init__(self, output: str, start: float, end: float, value: float, shape: str = "rect",
                 name: str | None = None):
        super().__init__(output, name)
        if shape not in self.SHAPES:
            raise ValueError(f"shape: expected one of {', '.join(self.SHAPES)}, got {shape!r}")
        if not end > start:
            raise ValueError(f"gust window: end ({end!r}) must be after start ({start!r})")
        self.start, self.end, self.v, self.shape = float(start), float(end), float(value), shape

    def value(self, t):
        if not _reached(t, self.start) or _reached(t, self.end):
            return 0.0
        if self.shape == "rect":
            return self.v
        return 0.5 * self.v * (1.0 - math.cos(2.0 * math.pi * (t - self.start) / (self.end - self.start)))


class Table(Source):
    """Values from a table of (time, value) rows, linearly interpolated or held ('previous').

    Before the first time the first value holds, after the last time the last value.
    """

    INTERPOLATIONS = ("linear", "previous")

    def __init__(self, output: str, times: Sequence[float], values: Sequence[float],
                 interpolation: str = "linear", name: str | None = None):
        super().__init__(output, name)
        if interpolation not in self.INTERPOLATIONS:
            raise ValueError(f"interpolation: expected one of {', '.join(self.INTERPOLATIONS)}, "
                             f"got {interpolation!r}")
        self.times = [float(v) for v in times]
        self.values = [float(v) for v in values]
        if len(self.times) != len(self.values) or not self.times:
            raise ValueError("table: times and values must be non-empty and of equal length")
        if any(b <= a for a, b in zip(self.times, self.times[1:])):
            raise ValueError("table: times must be strictly increasing")
        self.interpolation = interpolation

    @classmethod
    def from_csv(cls, path, column: str, output: str | None = None, time_column: str = "time",
                 interpolation: str = "linear", key: str = "table"):
        """Read ``time_column`` and ``column`` of a CSV file with a header row.

        Every problem (missing file or column, non-numeric cell, times not increasing) is
        reported as a :class:`ScenarioError` naming the file, row and column.
        """
        path = Path(path)
        try:
            with path.open("rb") as f:
                data = f.read(MAX_TABLE_BYTES + 1)
        except OSError as e:
            raise ScenarioError([f"{key}.file: cannot read {str(path)!r}: {e.strerror}"]) from None
        if len(data) > MAX_TABLE_BYTES:
            raise ScenarioError([f"{key}.file: {str(path)!r} is larger than {MAX_TABLE_BYTES // 2**20} MiB "
                                 "(the limit for a table)"])
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            line = data.count(b"\n", 0, e.start) + 1
            raise ScenarioError([f"{key}.file: {str(path)!r} line {line}: not UTF-8 text (byte "
                                 f"0x{data[e.start]:02x}); save the table as UTF-8"]) from None
        try:
            rows = list(csv.reader(io.StringIO(text, newline="")))
        except csv.Error as e:
            raise ScenarioError([f"{key}.file: {str(path)!r}: not a CSV table ({e})"]) from None
        problems = []
        if not rows:
            raise ScenarioError([f"{key}.file: {str(path)!r} is empty"])
        header = [h.strip() for h in rows[0]]
        for col in (time_column, column):
            if col not in header:
                shown = ", ".join(_clip(h) for h in header[:20]) + (", ..." if len(header) > 20 else "")
                problems.append(f"{key}: {path.name} has no column {col!r} (has: {shown})")
        if problems:
            raise ScenarioError(problems)
        it, iv = header.index(time_column), header.index(column)
        times, values = [], []
        for lineno, row in enumerate(rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            pair = []
            for idx, col in ((it, time_column), (iv, column)):
                cell = row[idx].strip() if idx < len(row) else ""
                try:
                    v = float(cell)
                    if not math.isfinite(v):
                        raise ValueError
                    pair.append(v)
                except ValueError:
                    problems.append(f"{key}: {path.name} line {lineno}, column {col!r}: "
                                    f"expected a finite number, got {_clip(cell)!r}")
            if len(pair) == 2:
                if times and pair[0] <= times[-1]:
                    problems.append(f"{key}: {path.name} line {lineno}: time {pair[0]!r} is not after "
                                    f"the previous time {times[-1]!r}")
                times.append(pair[0])
                values.append(pair[1])
        if not times and not problems:
            problems.append(f"{key}: {path.name} has no data rows")
        if problems:
            raise ScenarioError(problems)
        return cls(output or column, times, values, interpolation)

    def value(self, t):
        ts = self.times
        i = bisect_right(ts, t + 1e-9 * max(1.0, abs(t)))
        if i == 0:
            return self.values[0]
        if i == len(ts) or self.interpolation == "previous":
            return self.values[i - 1]
        t0, t1 = ts[i - 1], ts[i]
        v0, v1 = self.values[i - 1], self.values[i]
        return v0 + (v1 - v0) * (t - t0) / (t1 - t0)


class Sum(Source):
    """The sum of several sources of the same signal (e.g. a constant wind plus a gust)."""

    def __init__(self, output: str, parts: Sequence[Source], name: str | None = None):
        super().__init__(output, name)
        self.parts = list(parts)

    def reset(self, t0: float = 0.0) -> None:
        for p in self.parts:
            p.reset(t0)

    def value(self, t):
        return sum(p.value(t) for p in self.parts)


class SetpointSteps(Block):
    """Piecewise-constant setpoints: (x_des, y_des) = ``initial`` until the first step time.

    Args:
        steps: (time, x_des, y_des) rows with increasing times
        initial: the setpoint before the first step (usually the initial position)
    """

    inputs = ()
    outputs = ("x_des", "y_des")

    def __init__(self, steps: Sequence[tuple[float, float, float]], initial=(0.0, 0.0), name="setpoint"):
        self.name = name
        self.steps = [(float(t), float(x), float(y)) for t, x, y in steps]
        if any(b[0] <= a[0] for a, b in zip(self.steps, self.steps[1:])):
            raise ValueError("setpoint steps: times must be strictly increasing")
        self.initial = (float(initial[0]), float(initial[1]))
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        self._i = 0
        self._current = self.initial

    def step(self, t, u):
        steps = self.steps
        while self._i < len(steps) and _reached(t, steps[self._i][0]):
            self._current = steps[self._i][1:]
            self._i += 1
        return self._current


class Waypoints(Block):
    """Fly through waypoints: the setpoint moves on once the position is within ``tolerance``
    of the current waypoint for ``hold`` seconds (the last waypoint stays)."""

    inputs = ("x", "y")
    outputs = ("x_des", "y_des")

    def __init__(self, points: Sequence[tuple[float, float]], tolerance: float = 0.05, hold: float = 0.0,
                 name="waypoints"):
        if not points:
            raise ValueError("waypoints: need at least one point")
        if not tolerance > 0.0:
            raise ValueError(f"waypoints.tolerance: must be > 0 m, got {tolerance!r}")
        self.name = name
        self.points = [(float(x), float(y)) for x, y in points]
        self.tolerance, self.hold = float(tolerance), float(hold)
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        self._i = 0
        self._since = None
        self.reached_times: list[float] = []

    def step(self, t, u):
        x, y = u
        px, py = self.points[self._i]
        if math.hypot(x - px, y - py) > self.tolerance:
            self._since = None
            return self.points[self._i]
        if self._since is None:
            self._since = t
        if t - self._since >= self.hold - 1e-12:
            if len(self.reached_times) == self._i:
                self.reached_times.append(t)
            if self._i + 1 < len(self.points):
                self._i += 1
                self._since = None
        return self.points[self._i]
