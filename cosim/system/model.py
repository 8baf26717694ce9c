"""The resolved system: what a system scenario file, an SSP package or a preset becomes before it runs.

Contract (stable; other layers build on it: the SSP converters of :mod:`cosim.interop`, the compiled loop,
the sweeps):

* Everything here is plain, frozen data (dataclasses of str, int, float, bool, tuples and dicts of
  those, :class:`pathlib.Path`). A :class:`System` never holds an open FMU, a block object or a file
  handle; building one never runs anything; it pickles (Dask ships it to workers). Treat the dicts as
  read-only.
* Names: a component name is unique in its system and matches ``[A-Za-z_][A-Za-z0-9_]*``; a signal is
  ``"component.variable"`` (:func:`signal_name`); variable names are the modelDescription's (FMU) or the
  block type's (block: see :mod:`cosim.system.blocks`) and may contain dots or brackets (``der(x)``,
  ``a.b[1]``): the component name is everything before the first dot.
* Time: the run's grid is ``t_n = start_time + n * step`` for the integer ``n = 0 .. n_steps`` (never
  ``t += h``); a component runs at the steps ``n`` with ``n % step_multiple == 0`` and takes
  ``step_multiple * step`` seconds each time; its outputs are held in between.
* ``order`` always lists every component once: the Gauss-Seidel order (given in the file, or derived
  from the connections when the file gives none; see :mod:`cosim.system.graph`); under ``"jacobi"``
  every component reads the values of the previous grid point and the order only fixes who is called
  first.
* ``connections``: at most one source per input (fan-out allowed); the loader checks the names, the
  causalities, the types and the units, so a :class:`System` from :func:`cosim.system.load_system` is
  valid; one built by hand is checked again by the engine (:func:`cosim.system.run_system`).
* ``record``: the signals recorded, in column order (the loader fills in every output when the file
  gives none); ``record_every``: record every this many base steps (and always the last point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

#: the exchange orders: Gauss-Seidel (in ``order``) or Jacobi (everyone from the previous grid point)
EXCHANGES = ("gauss-seidel", "jacobi")
#: component kinds: a co-simulation FMU (FMI 2.0 or 3.0) or one of the project's blocks
KINDS = ("fmu", "block")
#: the variable types exchanged (FMI 3.0 Float64 is "Real", Int32 "Integer")
TYPES = ("Real", "Integer", "Boolean", "String")

Value = Any  # float | int | bool | str


def signal_name(component: str, variable: str) -> str:
    """``"component.variable"``: the name of a signal (and of its result column)."""
    return f"{component}.{variable}"


def split_signal(signal: str) -> tuple[str, str]:
    """``"plant.x"`` -> ("plant", "x"); the component is everything before the first dot."""
    comp, dot, var = signal.partition(".")
    if not dot or not comp or not var:
        raise ValueError(f"{signal!r}: expected 'component.variable'")
    return comp, var


@dataclass(frozen=True)
class Component:
    """One component of a system.

    Attributes:
        name: unique in the system
        kind: ``"fmu"`` or ``"block"``
        fmu: the ``.fmu`` file (absolute, or relative to the current folder), kind fmu
        fmi: the FMU's FMI major version (2 or 3), kind fmu
        block: the block type (a key of :data:`cosim.system.blocks.BLOCK_TYPES`), kind block
        config: the block's configuration (plain data, validated by its type's model), kind block
        parameters: values set before initialisation by variable name (FMU parameters; for a block its
            ``config`` holds everything and this stays empty)
        start: start values of other variables (inputs, states) set before initialisation
        step_multiple: the component runs every ``step_multiple`` base steps (k >= 1)
    """

    name: str
    kind: str
    fmu: Path | None = None
    fmi: int | None = None
    block: str | None = None
    config: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    start: dict = field(default_factory=dict)
    step_multiple: int = 1

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"component {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind == "fmu" and self.fmu is None:
            raise ValueError(f"component {self.name!r}: an FMU component needs its fmu path")
        if self.kind == "block" and not self.block:
            raise ValueError(f"component {self.name!r}: a block component needs its block type")
        if int(self.step_multiple) != self.step_multiple or self.step_multiple < 1:
            raise ValueError(f"component {self.name!r}: step_multiple must be an integer >= 1, "
                             f"got {self.step_multiple!r}")

    def start_values(self) -> dict:
        """Everything set before initialisation: parameters, then the other start values."""
        return {**self.parameters, **self.start}


@dataclass(frozen=True)
class Connection:
    """``src.src_var -> dst.dst_var``: the output ``src_var`` of ``src`` feeds the input ``dst_var`` of ``dst``."""

    src: str
    src_var: str
    dst: str
    dst_var: str

    @property
    def source(self) -> str:
        return signal_name(self.src, self.src_var)

    @property
    def target(self) -> str:
        return signal_name(self.dst, self.dst_var)

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"


@dataclass(frozen=True)
class MetricSpec:
    """Step metrics (:data:`cosim.metrics.STEP_METRICS`) of one recorded signal.

    ``reference``: the value the response steps to, a number or another recorded signal (its final
    value, the step taken from its last change, as the quadrotor's ``x`` against ``x_des``); None: the
    signal's own final value. ``wanted``: the metric names (None: every step metric).
    """

    signal: str
    reference: float | str | None = None
    wanted: tuple[str, ...] | None = None


@dataclass(frozen=True)
class System:
    """A resolved, runnable system (see the module docstring for the contract).

    Attributes:
        name: the system's name (a result folder is named after it)
        components: every component, in the order the file lists them
        connections: every connection (one source per input)
        step: the base communication step h (s)
        stop_time: the run ends at ``stop_time`` (a multiple of ``step`` after ``start_time``)
        start_time: t0
        exchange: ``"gauss-seidel"`` or ``"jacobi"``
        order: every component name once, the order components are called in at each grid point
        record: signals (``"component.variable"``) recorded, in column order
        record_every: record every this many base steps (and the last point)
        metrics: step metrics asked for
        source: the file it was read from (None: built in code)
        description: free text
    """

    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    step: float
    stop_time: float
    start_time: float = 0.0
    exchange: str = "gauss-seidel"
    order: tuple[str, ...] = ()
    record: tuple[str, ...] = ()
    record_every: int = 1
    metrics: tuple[MetricSpec, ...] = ()
    source: str | None = None
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "components", tuple(self.components))
        object.__setattr__(self, "connections", tuple(self.connections))
        object.__setattr__(self, "record", tuple(self.record))
        object.__setattr__(self, "metrics", tuple(self.metrics))
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"system {self.name!r}: component names must be unique, repeated: {', '.join(dup)}")
        order = tuple(self.order) or tuple(names)
        if sorted(order) != sorted(names):
            raise ValueError(f"system {self.name!r}: order {list(order)} must list every component once "
                             f"({', '.join(names)})")
        object.__setattr__(self, "order", order)
        if self.exchange not in EXCHANGES:
            raise ValueError(f"system {self.name!r}: exchange must be one of {EXCHANGES}, got {self.exchange!r}")
        if not (self.step > 0 and math.isfinite(self.step)):
            raise ValueError(f"system {self.name!r}: step must be a finite number > 0, got {self.step!r}")
        if not (math.isfinite(self.start_time) and math.isfinite(self.stop_time)
                and self.stop_time > self.start_time):
            raise ValueError(f"system {self.name!r}: stop_time {self.stop_time!r} must be after start_time "
                             f"{self.start_time!r}")

    # ------------------------------------------------------------ lookups
    @property
    def n_steps(self) -> int:
        """The number N of base steps: the run ends at ``start_time + N * step``."""
        return max(1, int(round((self.stop_time - self.start_time) / self.step)))

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(f"system {self.name!r} has no component {name!r} (has: "
                       f"{', '.join(c.name for c in self.components)})")

    def source_of(self, component: str, variable: str) -> Connection | None:
        """The connection feeding the input ``component.variable`` (None: unconnected)."""
        for c in self.connections:
            if c.dst == component and c.dst_var == variable:
                return c
        return None

    def replace(self, **changes) -> System:
        """A copy with some attributes replaced (``dataclasses.replace``)."""
        return replace(self, **changes)

    def with_component(self, component: Component) -> System:
        """A copy with the component of the same name replaced."""
        return replace(self, components=tuple(component if c.name == component.name else c
                                              for c in self.components))


__all__ = ["EXCHANGES", "KINDS", "TYPES", "Component", "Connection", "MetricSpec", "System", "signal_name",
           "split_signal"]
