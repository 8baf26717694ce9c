"""Signal sources: open-loop inputs, setpoint schedules and disturbances.

Every source is a :class:`~controllers.base.Block`. A :class:`Source` has no inputs and
one output whose value is a function of time, ``value(t)``; sources for the same signal
are added with :class:`Sum`. :class:`SetpointSteps` and :class:`Waypoints` write the
setpoint pair ``x_des, y_des``.

Event times are compared with a small tolerance (1e-9 s relative) so that an event at
0.5 s fires at the grid point t = 500 * 1e-3 s although that product is not exactly 0.5.
"""

from __future__ import annotations

import codecs
import csv
import functools
import io
import itertools
import math
import os
from array import array
from bisect import bisect_right
from collections.abc import Sequence
from pathlib import Path

from fmikit.errors import ScenarioError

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
        self.times = times if isinstance(times, array) and times.typecode == "d" else array("d", map(float, times))
        self.values = values if isinstance(values, array) and values.typecode == "d" else array("d", map(float, values))
        if len(self.times) != len(self.values) or not self.times:
            raise ValueError("table: times and values must be non-empty and of equal length")
        if any(b <= a for a, b in zip(self.times, itertools.islice(self.times, 1, None))):
            raise ValueError("table: times must be strictly increasing")
        self.interpolation = interpolation

    @classmethod
    def from_csv(cls, path, column: str, output: str | None = None, time_column: str = "time",
                 interpolation: str = "linear", key: str = "table"):
        """Read ``time_column`` and ``column`` of a CSV file with a header row.

        Every problem (missing file or column, non-numeric cell, times not increasing) is
        reported as a :class:`ScenarioError` naming the file, row and column. The work is bounded: a
        file is read once per process while it is unchanged (however many sources and checks use it),
        its rows are streamed (two columns kept, as arrays of float64), and a parsed column pair is reused.
        """
        times, values = _table_columns(Path(path), time_column, column, key)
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
        # added left to right from 0.0 (what sum() does up to Python 3.11; 3.12's sum() compensates its
        # rounding): the law the C twin repeats (cosim/native/fixed_step_loop.c, qc_sum)
        s = 0.0
        for p in self.parts:
            s += p.value(t)
        return s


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


@functools.lru_cache(maxsize=4)
def _table_bytes(path: str, stamp: tuple, key: str) -> bytes:
    """The bytes of a table file, checked to be UTF-8 (``stamp``: its device, inode, size and mtime: a changed
    file is read again); at most :data:`MAX_TABLE_BYTES` are read, without allocating the limit."""
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size  # 0 for /dev/zero, pipes: read in chunks then
            data = f.read(min(size, MAX_TABLE_BYTES) + 1) if size else b""
            if len(data) == size + 1 or not size:
                parts = [data]
                total = len(data)
                while total <= MAX_TABLE_BYTES:
                    chunk = f.read(min(1 << 20, MAX_TABLE_BYTES + 1 - total))
                    if not chunk:
                        break
                    parts.append(chunk)
                    total += len(chunk)
                data = b"".join(parts)
    except OSError as e:
        raise ScenarioError([f"{key}.file: cannot read {path!r}: {e.strerror}"]) from None
    if len(data) > MAX_TABLE_BYTES:
        raise ScenarioError([f"{key}.file: {path!r} is larger than {MAX_TABLE_BYTES // 2**20} MiB "
                             "(the limit for a table)"])
    decoder = codecs.getincrementaldecoder("utf-8")()
    step = 1 << 20
    for i in range(0, len(data) + 1, step):  # checked in slices: no second copy of the whole file as text
        try:
            decoder.decode(data[i:i + step], final=i + step >= len(data))
        except UnicodeDecodeError as e:
            at = i + e.start
            line = data.count(b"\n", 0, at) + 1
            raise ScenarioError([f"{key}.file: {path!r} line {line}: not UTF-8 text (byte "
                                 f"0x{data[at]:02x}); save the table as UTF-8"]) from None
    return data


#: problems listed per table at most (a broken 60 MB file gives a readable message, not millions of lines)
MAX_TABLE_PROBLEMS = 20


def _table_columns(path: Path, time_column: str, column: str, key: str) -> tuple[array, array]:
    try:
        st = os.stat(path)
    except OSError as e:
        raise ScenarioError([f"{key}.file: cannot read {str(path)!r}: {e.strerror}"]) from None
    return _parse_columns(str(path), (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns), time_column, column, key)


@functools.lru_cache(maxsize=16)
def _parse_columns(path: str, stamp: tuple, time_column: str, column: str, key: str) -> tuple[array, array]:
    data = _table_bytes(path, stamp, key)
    name = os.path.basename(path)
    reader = csv.reader(io.TextIOWrapper(io.BytesIO(data), encoding="utf-8-sig", newline=""))  # streamed
    try:
        header = next(reader, None)
        if header is None:
            raise ScenarioError([f"{key}.file: {path!r} is empty"])
        header = [h.strip() for h in header]
        problems = []
        for col in (time_column, column):
            if col not in header:
                shown = ", ".join(_clip(h) for h in header[:20]) + (", ..." if len(header) > 20 else "")
                problems.append(f"{key}: {name} has no column {col!r} (has: {shown})")
        if problems:
            raise ScenarioError(problems)
        it, iv = header.index(time_column), header.index(column)
        times, values = array("d"), array("d")
        for lineno, row in enumerate(reader, start=2):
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
                    problems.append(f"{key}: {name} line {lineno}, column {col!r}: "
                                    f"expected a finite number, got {_clip(cell)!r}")
            if len(pair) == 2:
                if times and pair[0] <= times[-1]:
                    problems.append(f"{key}: {name} line {lineno}: time {pair[0]!r} is not after "
                                    f"the previous time {times[-1]!r}")
                times.append(pair[0])
                values.append(pair[1])
            if len(problems) >= MAX_TABLE_PROBLEMS:
                problems.append(f"{key}: {name}: more problems after line {lineno} not listed")
                break
    except csv.Error as e:
        raise ScenarioError([f"{key}.file: {path!r}: not a CSV table ({e})"]) from None
    if not times and not problems:
        problems.append(f"{key}: {name} has no data rows")
    if problems:
        raise ScenarioError(problems)
    return times, values
