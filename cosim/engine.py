"""The fixed-step co-simulation engine (:mod:`cosim.master` is its face: it re-exports everything here and adds
:func:`cosim.master.run_scenario`).

:class:`Master` steps components connected by signal names: :meth:`Master.of_units` any list of
:class:`Unit` (FMUs of any vendor and blocks, in a given order, Gauss-Seidel or Jacobi: every system and the
quadrotor's scenarios, :mod:`cosim.system`), ``Master(plant, blocks)`` the shape of one stepped plant (an FMU
instance or :class:`cosim.plants.LinearPlant`) after blocks (:class:`controllers.base.Block`) in data-flow
order. For that shape:

* the time grid is t = t0 + n h from an integer step counter n = 0..N (never t += h);
* a block with sample period T = k h runs at the steps n with n % k == 0 and its outputs
  are held in between (zero-order hold);
* at every grid point: due blocks run (in data-flow order, from the plant outputs at t),
  the signals are recorded (every ``record_every`` steps), then the plant steps from t to
  t + h with the plant inputs held;
* the name routing is resolved once into integer indices before the loop;
* a non-finite plant input or output, a block error or an FMU error stops the run with a
  :class:`SimulationError` naming the time and the signal; the error carries the result
  recorded up to there (``error.result``, marked incomplete);
* Ctrl-C (SIGINT) never interrupts an FMU call (a KeyboardInterrupt inside the pythonfmu
  FMU's Python code would end in fmi2Fatal): while a run is in progress (:func:`deferred_sigint`)
  SIGINT only sets a flag, the master checks it between steps, stops and raises
  :class:`RunInterrupted` (a KeyboardInterrupt) carrying the partial result (``.result``,
  marked incomplete and ``interrupted``); the previous handler is restored afterwards.

When every component is a native FMU (FMI 2.0 or 3.0) or a block with a C twin, the loop runs compiled
(:mod:`cosim.native_loop`, bit-for-bit the same result, either form of the master; ``loop="python"`` or
``QUADCOSIM_LOOP=python`` keeps the Python loop; SIGINT is then acted on every 1000 steps).
"""

from __future__ import annotations

import math
import re
import stat
import time as _time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from controllers.base import Block
from fmikit.errors import FMUBuildError, SimulationError
from fmu_plant.dynamics import INPUT_NAMES, STATE_NAMES

from .native_loop import LOOPS, compiled_loop
from .result import Result
from .sigint import RunInterrupted, deferred_sigint
from .wiring import Unit, WiringError, _getter, _sample_multiple, data_flow_order

#: preferred column order of results (then every other signal in routing order): the state, then the commands
#: (the schema's STATE_SIGNALS and COMMAND_SIGNALS, from the generated names: the scenario model, pydantic, is imported
#: by run_scenario only, so running an SSP package or a system costs none)
COLUMN_ORDER = (*STATE_NAMES, *INPUT_NAMES[:2])


class Master:
    """The fixed-step co-simulation engine: components connected by signal names.

    ``Master(plant, blocks, ...)`` is the quadrotor's shape (one stepped plant after the blocks, Gauss-Seidel);
    :meth:`Master.of_units` takes any list of :class:`Unit` (FMUs and blocks in a given order, the
    :mod:`cosim.system` runner's form). At each grid point t_n = t0 + n h (n = 0..N, an integer counter):

    * every unit due at n (n % k == 0) runs once, in order: a block computes its outputs at t_n, a stepped
      unit steps from t_n to t_n + k h (not at n = N);
    * Gauss-Seidel: a unit reads the signals as they are when it runs (outputs of units before it in the
      order already updated at this grid point); Jacobi: every unit reads the values the signals had when
      the grid point began;
    * the row recorded at t_n (every ``record_every`` steps and at N) holds the signals as they are just
      before the first stepped unit steps, with the outputs of blocks that run after it (so every stepped
      unit's outputs are its values at t_n, and every block's outputs those it computed at t_n).

    Args:
        plant: object with ``input_names``, ``output_names``, ``step(inputs, t, h)``,
            ``outputs()`` (a PlantFMU or LinearPlant, initialised)
        blocks: the blocks; evaluation order follows the data flow (a block runs after the
            blocks whose outputs it reads; plant outputs are always available)
        step: communication step h (s)
        n_steps: number of steps N (the run ends at t0 + N h)
        t0: start time
        record_every: record every this many steps (and always the last point)
        record: signal names to record (default: all, state and u1, u2 first)
        loop: ``"auto"`` (the compiled loop of :mod:`cosim.native_loop` when every component is a native FMI
            2.0 FMU, same result bit for bit) or ``"python"``; the metadata says which ran (``loop``, ``loop_reason``)
    """

    def __init__(self, plant, blocks: Sequence[Block], step: float, n_steps: int, t0: float = 0.0,
                 record_every: int = 1, record: Sequence[str] | None = None, loop: str = "auto"):
        self._check(step, n_steps, record_every, loop, t0)
        self.plant = plant
        self.blocks = self._order(list(blocks))
        h = float(step)
        units = [Unit(b.name, b, False, tuple(b.inputs), tuple(b.outputs), _sample_multiple(b.name, b.sample_period, h),
                      f"block {b.name!r}") for b in self.blocks]
        units.append(Unit("plant", plant, True, tuple(plant.input_names), tuple(plant.output_names), 1, "plant",
                          tuple(plant.input_names), tuple(plant.output_names)))
        names = list(plant.output_names)
        for b in self.blocks:
            names += [s for s in b.outputs if s not in names]
        names += [s for s in plant.input_names if s not in names]  # unconnected inputs: 0
        if record is None:
            record = [n for n in COLUMN_ORDER if n in names] + [n for n in names if n not in COLUMN_ORDER]
        self._setup(units, names, {}, record, "gauss-seidel")

    @classmethod
    def of_units(cls, units: Sequence[Unit], step: float, n_steps: int, t0: float = 0.0, record_every: int = 1,
                 record: Sequence[str] | None = None, exchange: str = "gauss-seidel",
                 initial: dict | None = None, loop: str = "auto") -> Master:
        """The engine for any components: ``units`` in their order (each signal written by one unit),
        ``initial``: the values of signals before anything wrote them (unconnected inputs: their start
        values; default 0.0); ``record``: the signals recorded (default: every signal)."""
        self = cls.__new__(cls)
        self._check(step, n_steps, record_every, loop, t0)
        self.plant, self.blocks = None, [u.obj for u in units if not u.stepped]
        self._writer = {}
        for u in units:
            for s in u.outputs:
                if s in self._writer:
                    raise WiringError(f"signal {s!r} is written by both {self._writer[s]!r} and {u.name!r}")
                self._writer[s] = u.name
        names = [s for u in units for s in u.outputs]
        names += [s for u in units for s in u.inputs if s not in self._writer and s not in names]
        self._setup(list(units), names, dict(initial or {}), names if record is None else record, exchange)
        return self

    def _check(self, step, n_steps, record_every, loop, t0):
        if loop not in LOOPS:
            raise WiringError(f"loop: expected one of {', '.join(LOOPS)}, got {loop!r}")
        self.loop = loop
        if not (step > 0 and math.isfinite(step)):
            raise WiringError(f"communication step: must be a finite number > 0 s, got {step!r}")
        if int(n_steps) != n_steps or n_steps < 1:
            raise WiringError(f"n_steps: expected a positive integer, got {n_steps!r}")
        if int(record_every) != record_every or record_every < 1:
            raise WiringError(f"record_every: expected a positive integer, got {record_every!r}")
        self.h = float(step)
        self.n_steps = int(n_steps)
        self.record_every = int(record_every)
        self.t0 = float(t0)

    # ------------------------------------------------------------- wiring
    def _order(self, blocks):
        ordered, self._writer = data_flow_order(blocks, self.plant.output_names)
        return ordered

    def _setup(self, units, names, initial, record, exchange):
        """Resolve the routing once: signal indices, each unit's getter and output indices, the record."""
        if exchange not in ("gauss-seidel", "jacobi"):
            raise WiringError(f"exchange: expected gauss-seidel or jacobi, got {exchange!r}")
        self.exchange = exchange
        self.units = units
        self.signal_names = tuple(names)
        idx = {n: i for i, n in enumerate(names)}
        self._idx = idx
        self._initial = [float(initial.get(n, 0.0)) if not isinstance(initial.get(n), (bool, int))
                         else initial[n] for n in names]
        self._plan = [(u.stepped, u.obj.step, u.k, _getter([idx[s] for s in u.inputs]),
                       tuple(idx[s] for s in u.outputs), u.k * self.h, pos) for pos, u in enumerate(units)]
        unknown = [n for n in record if n not in idx]
        if unknown:
            raise WiringError(f"record: unknown signal(s) {', '.join(unknown)} (signals: {', '.join(names)})")
        self.record_names = tuple(record)

    # ---------------------------------------------------------------- run
    def run(self, metadata: dict | None = None, table=None) -> Result:
        """Run from t0 to t0 + N h; return the Result (raise SimulationError or RunInterrupted with ``.result``).

        ``table(master)``: the compiled loop for this run, made by the caller (a reused table,
        :func:`cosim.native_rebind.rebind`: :mod:`cosim.system.prepared`), instead of a new one."""
        with deferred_sigint() as intr:
            return self._run(metadata, intr, table)

    def _run(self, metadata, intr, table=None):
        t0 = self.t0
        sig = list(self._initial)
        for u in self.units:
            if u.stepped:
                for i, v in zip((self._idx[s] for s in u.outputs), u.obj.outputs()):
                    sig[i] = v
        for b in self.blocks:
            b.reset(t0)
        metadata = dict(metadata or {})
        compiled, why = compiled_loop(self, self.loop) if table is None else (table(self), None)
        metadata["loop"] = "python" if compiled is None else "compiled"
        if compiled is None:
            metadata["loop_reason"] = why
        wall0 = _time.perf_counter()
        if compiled is None:
            rows, steps_recorded = [], []
            n, t, error, interrupted = self._loop(sig, rows, steps_recorded, intr)
            idx = self._idx
            cols = {name: [row[idx[name]] for row in rows] for name in self.record_names}
        else:
            n, t, error, interrupted, cols, steps_recorded = compiled.run(sig, intr)
        wall = _time.perf_counter() - wall0
        N = self.n_steps
        if interrupted:
            intr.hit = False  # acted on here
            stop = SimulationError(f"interrupted (SIGINT) at t = {t:.6g} s after {n} of {N} steps",
                                   time=t, signal=None)
            result = self._result(cols, steps_recorded, n, wall, stop, metadata)
            result.metadata["interrupted"] = True
            raise RunInterrupted(str(stop), result, t)
        result = self._result(cols, steps_recorded, n, wall, error, metadata)
        if error is not None:
            error.result = result
            raise error
        return result

    def _loop(self, sig, rows, steps_recorded, intr):
        """The Python stepping loop from n = 0; returns (n, t, error or None, interrupted)."""
        h, t0, N, r = self.h, self.t0, self.n_steps, self.record_every
        isfinite = math.isfinite
        plan = self._plan
        jacobi = self.exchange == "jacobi"
        append = rows.append
        rec_n = steps_recorded.append
        n = 0
        t = t0
        stage = "start"
        try:
            while True:
                t = t0 + n * h
                if intr.hit:  # Ctrl-C arrived (deferred_sigint): stop between two steps
                    return n, t, None, True
                rec = n % r == 0 or n == N
                row = None
                src = sig[:] if jacobi else sig
                for stepped, fn, k, gi, oi, hk, pos in plan:
                    if n % k:
                        continue
                    if stepped:
                        if n == N:
                            continue
                        if rec and row is None:  # the row of t_n (blocks after this one still write into it)
                            row = sig[:]
                            append(row)
                            rec_n(n)
                        stage = pos
                        u = gi(src)
                        if not isfinite(sum(u)):
                            self._bad_input(pos, u, t)
                        y = fn(u, t, hk)
                        if not isfinite(sum(y)):
                            self._bad_output(pos, y, t)
                        for j, i in enumerate(oi):
                            sig[i] = y[j]
                    else:
                        stage = fn
                        out = fn(t, gi(src))
                        for j, i in enumerate(oi):
                            sig[i] = out[j]
                        if row is not None:
                            for j, i in enumerate(oi):
                                row[i] = out[j]
                if rec and row is None:
                    append(sig[:])
                    rec_n(n)
                if n == N:
                    return n, t, None, False
                n += 1
        except Exception as e:
            return n, t, self._stopped(e, t, stage), False

    def _unit_of(self, pos):
        return self.units[len(self.units) - 1 if pos == "plant" else pos]

    def _bad_input(self, pos, u, t):
        """Inputs ``u`` of the unit at ``pos`` whose sum is not finite: raise the error of the first one that is
        not (none: the step goes on)."""
        unit = self._unit_of(pos)
        names = unit.variables_in or unit.inputs
        j = next((j for j, v in enumerate(u) if not math.isfinite(v)), None)
        if j is None:
            return
        sig = unit.inputs[j]
        raise SimulationError(f"{unit.label} input {names[j]} = {u[j]!r} is not finite "
                              f"at t = {t:.6g} s (written by {self._writer.get(sig, 'nobody')})",
                              time=t, signal=sig)

    def _bad_output(self, pos, y, t):
        """Outputs ``y`` of the unit at ``pos`` whose sum is not finite: raise the error of the first one that is
        not (none: go on)."""
        unit = self._unit_of(pos)
        names = unit.variables_out or unit.outputs
        j = next((j for j, v in enumerate(y) if not math.isfinite(v)), None)
        if j is None:
            return
        raise SimulationError(f"{unit.label} output {names[j]} is not finite after the step from t = {t:.6g} s",
                              time=t + unit.k * self.h, signal=unit.outputs[j])

    def _stopped(self, e: Exception, t: float, stage) -> SimulationError:
        """The SimulationError a run stops with for the exception ``e`` raised at ``t`` in ``stage``."""
        unit = None
        if isinstance(stage, int) or stage == "plant":
            unit = self._unit_of(stage)
        if isinstance(e, SimulationError):
            if e.time is None:
                e.time = t
            if e.signal is None:
                m = re.search(r"(?:state|input) (\w+)", str(e))
                e.signal = m.group(1) if m else None
            if unit is not None and unit.label != "plant" and not str(e).startswith(unit.label):
                e.args = (f"{unit.label}: {e}", *e.args[1:])
            return e
        if unit is not None and unit.label != "plant":
            who = unit.label
        else:
            who = f"block {getattr(getattr(stage, '__self__', None), 'name', stage)!r}"
        error = SimulationError(f"{who} failed at t = {t:.6g} s: {type(e).__name__}: {e}",
                                time=t, signal=None)
        error.__cause__ = e
        return error

    def _result(self, cols, steps, n_done, wall, error, metadata):
        N, h, t0 = self.n_steps, self.h, self.t0
        times = t0 + np.asarray(steps, dtype=float) * h  # as t0 + k * h for each k (same doubles), vectorised
        meta = dict(metadata or {})
        meta.update({
            "complete": error is None,
            "error": None if error is None else str(error),
            "error_time": None if error is None else error.time,
            "error_signal": None if error is None else error.signal,
            "steps_done": n_done,
            "steps": N,
            "communication_step": h,
            "start_time": t0,
            "wall_time_s": wall,
            "blocks": [{"name": b.name, "type": type(b).__name__, "sample_period": b.sample_period,
                        "inputs": list(b.inputs), "outputs": list(b.outputs)} for b in self.blocks],
        })
        return Result(times, cols, meta)


# ---------------------------------------------------------------- scenarios
_SHA_CACHE: dict[tuple, str] = {}


def fmu_sha256(path: Path) -> str:
    from fmu_plant.build import sha256

    try:
        st = path.stat()
    except OSError as e:  # --fmu MISSING: the run's message, not a traceback
        raise SimulationError(f"{path}: no such FMU ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):  # a folder, a FIFO, a device: no file to hash
        raise SimulationError(f"{path}: not an FMU file (an FMU is a zip archive)")
    # the file itself (device, inode, size, modification time), not its name: no path resolution per run
    key = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _SHA_CACHE:
        _SHA_CACHE[key] = sha256(path)
    return _SHA_CACHE[key]


def default_build_dir() -> Path:
    """Where FMUs are built: :func:`fmikit.locations.default_build_dir` ($QUADCOSIM_BUILD_DIR, the
    checkout's build/, or a per-user cache for an installed wheel)."""
    from fmikit.locations import default_build_dir as build_dir

    return build_dir()


def plant_fmu_path(kind: str = "python") -> Path:
    """The up-to-date plant FMU of ``kind`` (built on first use)."""
    from fmu_plant.build import ensure_fmu

    try:
        return ensure_fmu(kind, default_build_dir())
    except ImportError as e:
        raise FMUBuildError(f"plant.fmu: {kind!r} needs fmu_plant/native_build.py, which is not available ({e})") \
            from None


__all__ = ["COLUMN_ORDER", "Master", "RunInterrupted", "Unit", "WiringError", "data_flow_order", "default_build_dir",
           "deferred_sigint", "fmu_sha256", "plant_fmu_path"]
