"""The master's compiled stepping loop (``cosim/native/fixed_step_loop.c``) for runs whose every component
is a native co-simulation FMU (FMI 2.0 or 3.0) or a block with a C twin.

:func:`compiled_loop` decides, for one :class:`cosim.master.Master` run (either form: ``Master(plant, blocks)``
or :meth:`~cosim.master.Master.of_units`, any number of units in any order, Gauss-Seidel or Jacobi), whether the
compiled loop can step it: every stepped unit is a :class:`~fmikit.runtime.FMUInstance` of a native FMU (not
a pythonfmu one; a system's FMU component when it exchanges Float64 variables only, :func:`stepped_instance`),
and every block is an :class:`~cosim.engine_blocks.FMUBlock` of such an FMU (or a
:class:`~cosim.engine_blocks.OneStepDelay` of one: the Jacobi exchange) or one of the blocks of :data:`TWINS`:

* :class:`~controllers.sources.SetpointSteps`, :class:`~controllers.actuator.MotorLimits` and the sources
  :class:`~controllers.sources.Constant` and :class:`~controllers.sources.Step`: their laws repeated in the C
  file, operation for operation;
* :class:`~controllers.pd.CascadedPD`: the native PD controller FMU (``controllers/native/pd_controller.c``,
  the same law, bit-equal to the block: tests/test_native_loop.py), an instance from the process's
  instance pool (:mod:`fmikit.instance_pool`) started with the block's parameters.

Anything else (a Python block, a pythonfmu FMU, a linear plant), ``loop="python"``,
``QUADCOSIM_LOOP=python`` or a machine without a C compiler keeps the Python loop, and the reason goes into
the result's metadata (``loop``, ``loop_reason``); the run never fails for it.

The C file is compiled on first use with the system C compiler (``$CC`` or ``cc``) into
``<build dir>/native-loop/`` beside a source-digest stamp (:func:`fmikit.stamp.ensure_built`) and
loaded with ctypes. It takes the FMUs' own set/do-step/get pointers and instance handles from fmpy's
loaded libraries (:meth:`~fmikit.runtime.FMUInstance.native_calls`), the connections as integer
signal indices resolved once (nothing in it knows a variable's name), the sample periods and the
recording buffers, and steps exactly as the Python loop does (same calls, same order, same time grid
t0 + n h, same checks), so the two give bit-for-bit the same result. It runs :data:`CHUNK` steps per
call: Ctrl-C (the master's deferred SIGINT flag) is acted on between chunks. A failed FMI call or a
non-finite input or output of a stepped unit stops it at once; the error is then raised by the same Python code the Python
loop raises it with (:meth:`FMUInstance.raise_step_failure`, the master's checks), with the same time,
message and partial result.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np

from fmikit.errors import FMUBuildError, SimulationError
from fmikit.runtime import FMUInstance

from .native_library import _LIBRARY, _SUFFIX, FLAGS, LOOP_SOURCE, library  # noqa: F401  (their home)
from .native_twins import (
    PYTHON,
    TWINS,
    VALUE_KINDS,
    pd_fmu_parameters,
    pd_twin_fmu,
    source_values,
    stepped_instance,
    twin,
    twin_values,
    why_not,
    write_back,
)

#: ``QUADCOSIM_LOOP=python`` makes every run use the Python loop
LOOP_ENV = "QUADCOSIM_LOOP"
#: the ``loop`` argument of the master: ``auto`` (the compiled loop when it can) or ``python``
LOOPS = ("auto", "python")
#: steps per call into the compiled loop (SIGINT is acted on between calls)
CHUNK = 1000


#: component kinds of the C file (QC_FMI2 .. QC_STEP)
FMI2, FMI3, STEPS, LIMITS, CONSTANT, STEP = range(6)


class _Component(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_long), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("component", ctypes.c_void_p), ("in_vr", ctypes.c_void_p), ("in_sig", ctypes.c_void_p),
                ("n_in", ctypes.c_long), ("out_vr", ctypes.c_void_p), ("out_sig", ctypes.c_void_p),
                ("n_out", ctypes.c_long), ("period", ctypes.c_long), ("step", ctypes.c_double),
                ("held", ctypes.c_void_p), ("in_buf", ctypes.c_void_p), ("out_buf", ctypes.c_void_p),
                ("time", ctypes.c_double), ("par", ctypes.c_void_p), ("n_par", ctypes.c_long),
                ("istate", ctypes.c_void_p), ("stepped", ctypes.c_long), ("dstate", ctypes.c_void_p)]


class _Stop(ctypes.Structure):
    _fields_ = [("n", ctypes.c_long), ("component", ctypes.c_long), ("what", ctypes.c_long),
                ("status", ctypes.c_long)]


#: what the C file's qc_layout returns for the structures above (their sizes and the offset of the last field)
LAYOUT = ctypes.sizeof(_Component) * 1000000 + _Component.dstate.offset * 1000 + ctypes.sizeof(_Stop)


def compiled_loop(master, loop: str = "auto", reusable: bool = False):
    """(a :class:`CompiledLoop` for this run of ``master``, None) or (None, why the Python loop runs it);
    ``reusable``: the table keeps its twins' FMU instances for later runs of the same structure
    (:func:`cosim.native_rebind.rebind`) until :meth:`CompiledLoop.release`."""
    if loop == "python" or os.environ.get(LOOP_ENV) == "python":
        return None, f"the Python loop was asked for (loop={loop!r}, {LOOP_ENV}={os.environ.get(LOOP_ENV)!r})"
    why = why_not(master)
    if why is not None:
        return None, why
    lib, why = library()
    if lib is None:
        return None, why
    if lib.qc_layout() != LAYOUT:  # a library of other sources than this module's (e.g. a tree changed mid-run)
        return None, (f"the compiled loop's library lays out its structures as {lib.qc_layout()}, this "
                      f"cosim/native_loop.py as {LAYOUT}: they come from different versions")
    try:
        return CompiledLoop(master, lib, reusable), None
    except (FMUBuildError, SimulationError, ImportError, OSError) as e:  # the PD twin's FMU: not built here
        return None, f"a C twin is not available: {e}"


#: the C file's ``long`` (``np.dtype(ctypes.c_long)`` costs ~15 us a call: made once)
_LONG = np.dtype(ctypes.c_long)
_INDICES: dict[tuple, tuple] = {}  # signal indices -> (read-only array of them, its address)


def _array(values, dtype):
    return np.ascontiguousarray(values, dtype=dtype)


def _ptr(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def _indices(values) -> tuple[np.ndarray, int]:
    """(a read-only ``long`` array of the signal indices ``values``, its address), made once per process for
    each tuple of indices: the C loop only reads them (``const long *``), so every run of the same system,
    in any thread, shares them."""
    key = tuple(values)
    got = _INDICES.get(key)
    if got is None:
        if len(_INDICES) >= 4096:  # (bounded: a process running ever new systems)
            _INDICES.clear()
        a = _array(key, _LONG)
        a.flags.writeable = False
        got = _INDICES[key] = (a, _ptr(a))
    return got


def _twin_values(block, kind, n_out):
    """(the C file's kind, its parameters, its first outputs, its integer state) of a twin without an FMU:
    SetpointSteps (``steps``), MotorLimits (``limits``), Constant (``constant``) or Step (``step``)."""
    from controllers.sources import _reached  # noqa: F401  (the rule the thresholds below repeat)

    out = np.zeros(n_out)
    if kind == "steps":
        # _reached(t, event): t >= event - 1e-9 * max(1.0, abs(event)); the threshold is computed here
        par = [v for ev, x, y in block.steps for v in (ev - 1e-9 * max(1.0, abs(ev)), x, y)]
        out[:] = block._current
        code = STEPS
    elif kind in ("constant", "step"):  # (the same threshold rule)
        code, par = source_values(block, kind)
    else:
        par = [block.L, block.f_min, block.f_max]
        code = LIMITS
    istate = np.zeros(1, dtype=_LONG)
    if kind == "steps":
        istate[0] = block._i
    return code, _array(par or [0.0], float), out, istate


class CompiledLoop:
    """One run of a master's components in the compiled loop (build it after the blocks' reset)."""

    def __init__(self, master, lib, reusable: bool = False):
        from .engine_blocks import OneStepDelay

        self.master, self.lib, self.reusable = master, lib, reusable
        idx = master._idx
        self.fmus, self.delays, self._keep, self._twins, self._released = [], [], [], [], False
        self._python = False
        comps = []
        try:
            for u in master.units:
                out_sig = [idx[s] for s in u.outputs]
                in_sig = [idx[s] for s in u.inputs]
                if u.stepped:
                    comps.append(self._component(stepped_instance(u.obj), in_sig, out_sig, u.k, u.k * master.h,
                                                 None, stepped=True))
                    continue
                b = u.obj
                inner = b.block if type(b) is OneStepDelay else b
                if not hasattr(inner, "fmu") and twin(inner) is None:  # a Python block (native_twins.python_block)
                    comps.append(self._python_block(b, in_sig, out_sig, u.k))
                    continue
                held = _array(b._held, float) if type(b) is OneStepDelay else None
                if held is not None:
                    self.delays.append((b, held))
                kind = twin(inner) if not hasattr(inner, "fmu") else None
                if kind in ("steps", "limits", "constant", "step") or kind in VALUE_KINDS:
                    comps.append(self._simple_twin(inner, kind, in_sig, out_sig, u.k, held))
                    continue
                fmu = self._pd_twin(inner) if kind == "pd" else inner.fmu
                comps.append(self._component(fmu, in_sig, out_sig, u.k, inner.sample_period, held))
        except BaseException:
            self.release()
            raise
        self.comps = (_Component * len(comps))(*comps)
        self.rec_sig, self._rec_sig_ptr = _indices([idx[s] for s in master.record_names])
        n_sig = len(master.signal_names)
        self.row = np.empty(max(1, n_sig))
        self.src = np.empty(max(1, n_sig)) if master.exchange == "jacobi" else None
        N, r = master.n_steps, master.record_every
        self.cap = N // r + 1 + (1 if N % r else 0)
        # not zeroed: the loop writes every row it hands back (rows < n_rows), and a 10 s run's 1 MB memset is
        # a noticeable part of a reused run's fixed cost
        self.rec = np.empty((len(self.rec_sig), self.cap))
        self.rec_steps = np.empty(self.cap, dtype=_LONG)

    def _pd_twin(self, block):
        """An instance of the native PD FMU that behaves as ``block`` (from the instance pool)."""
        from controllers.native_build import PD_OUTPUTS
        from controllers.pd import PD_INPUTS
        from fmikit.instance_pool import POOL

        params = pd_fmu_parameters(block)
        path = pd_twin_fmu()
        fmu, release = POOL.acquire(
            path, ("pd-twin", PD_INPUTS),
            lambda: FMUInstance(path, instance_name="pd", inputs=PD_INPUTS, outputs=PD_OUTPUTS,
                                parameters=params),
            lambda f: f.reset(params, 0.0))
        self._twins.append((fmu, release))
        fmu.time = 0.0
        return fmu

    def _simple_twin(self, block, kind, in_sig, out_sig, period, held):
        """A C twin without an FMU: SetpointSteps (``steps``), MotorLimits (``limits``), Constant (``constant``)
        or Step (``step``)."""
        dstate = None
        if kind in VALUE_KINDS:  # the laws of native_twins.twin_values (with a floating-point state)
            code, par, istate, dstate = twin_values(block, kind)
            par, out, istate, dstate = _array(par, float), np.zeros(len(out_sig)), _array(istate, _LONG), \
                _array(dstate, float)
        else:
            code, par, out, istate = _twin_values(block, kind, len(out_sig))
        (ins, p_in), (outs, p_out) = _indices(in_sig), _indices(out_sig)
        arrays = [ins, outs, np.zeros(max(1, len(in_sig))), out, par, istate, dstate]
        self._keep.append(arrays)
        self.fmus.append(block)
        return _Component(code, None, None, None, None, None, p_in, len(in_sig), None, p_out,
                          len(out_sig), int(period), float(block.sample_period or self.master.h),
                          None if held is None else _ptr(held), _ptr(arrays[2]), _ptr(out), 0.0, _ptr(par),
                          len(block.steps) * 3 if kind == "steps" else len(par), _ptr(istate), 0,
                          None if dstate is None else _ptr(dstate))

    def _python_block(self, b, in_sig, out_sig, period):
        """A Python block in the loop (its step, or its one-step delay's, run by :meth:`_python_step` when due)."""
        self.fmus.append(b)
        self._keep.append([])
        return _Component(PYTHON, None, None, None, None, None, None, len(in_sig), None, None, len(out_sig),
                          int(period), 0.0, None, None, None, 0.0, None, 0, None, 0, None)

    def _component(self, fmu, in_sig, out_sig, period, step, held, stepped=False):
        self.fmus.append(fmu)
        c = fmu.native_calls()
        (ins, p_in), (outs, p_out) = _indices(in_sig), _indices(out_sig)
        arrays = [ins, outs, np.zeros(max(1, c.n_in)), np.zeros(max(1, c.n_out))]
        self._keep.append(arrays)
        return _Component(FMI3 if fmu.fmi3 else FMI2, c.set_real, c.get_real, c.do_step, c.component, c.in_vr,
                          p_in, c.n_in, c.out_vr, p_out, c.n_out, int(period), float(step),
                          None if held is None else _ptr(held), _ptr(arrays[2]), _ptr(arrays[3]), fmu.time,
                          None, 0, None, int(stepped))

    def release(self, ok: bool = True):
        """Give the twins' FMU instances back to the pool (once)."""
        if self._released:
            return
        self._released = True
        for fmu, state, _ in getattr(self, "restore", {}).values():  # (cosim.native_rebind's saved states)
            fmu.free_state(state)
        for fmu, release in self._twins:
            release(fmu, ok)

    def run(self, sig: list, intr):
        """Step the run from n = 0; return (n, t, error or None, interrupted, columns, recorded steps)."""
        m = self.master
        N, h, t0 = m.n_steps, m.h, m.t0
        signals = _array(sig, float)
        n_rows, stop = ctypes.c_long(0), _Stop()
        n, error, interrupted = 0, None, False
        # a PD twin may refuse what its Python block computes: the run is then done again in the Python loop
        snapshot = [(f, f.get_state()) for f, c in zip(self.fmus, self.comps) if c.stepped] if self._twins else None
        src = None if self.src is None else _ptr(self.src)
        # the arrays' addresses and sizes, taken once per run (not per chunk)
        qc_run, comps, n_comps, n_sig, every = self.lib.qc_run_at, self.comps, len(self.comps), len(signals), m.record_every
        p_sig, p_row, p_rec_sig, n_rec = _ptr(signals), _ptr(self.row), self._rec_sig_ptr, len(self.rec_sig)
        p_rec, p_steps, cap, p_rows, p_stop = _ptr(self.rec), _ptr(self.rec_steps), self.cap, ctypes.byref(n_rows), \
            ctypes.byref(stop)
        b_next = taken = 0  # where a step is resumed after a Python block
        try:
            while True:
                if intr.hit and not b_next:  # Ctrl-C arrived (deferred_sigint): stop between two chunks
                    interrupted = True
                    break
                end = min(n + CHUNK, N + 1)
                rc = qc_run(comps, n_comps, p_sig, src, p_row, n_sig, n, b_next, taken, end, N, t0, h, every,
                            p_rec_sig, n_rec, p_rec, p_steps, cap, p_rows, p_stop)
                b_next = 0
                if rc == 3:  # a Python block is due
                    n, pos, taken = stop.n, stop.component, stop.status
                    error = self._python_step(pos, n, taken, signals, n_rows)
                    if error is not None:
                        break
                    b_next = pos + 1
                    continue
                if rc == 2:
                    raise AssertionError("the compiled loop ran out of recording rows")
                if rc == 1:
                    if any(self.fmus[stop.component] is f for f, _ in self._twins):
                        self._write_back()
                        self._python = True
                        return self._python_instead(sig, snapshot, intr)
                    n = stop.n
                    error = self._error(stop, signals, t0 + n * h)
                    break
                if end > N:
                    n = N
                    break
                n = end
        finally:
            self._write_back()
            for fmu, state in snapshot or ():
                fmu.free_state(state)
            if not self.reusable or error is not None or interrupted:
                self.release(error is None and not interrupted)
        rows = n_rows.value
        # views of this run's own recording rows (never written again: a CompiledLoop steps one run)
        cols = {name: self.rec[j, :rows] for j, name in enumerate(m.record_names)}
        return n, t0 + n * h, error, interrupted, cols, self.rec_steps[:rows]

    def _python_step(self, pos, n, taken, signals, n_rows):
        """The Python block ``pos`` at step ``n``, as the Python loop runs it: its inputs read from the signals (the
        step's Jacobi copy), its outputs written into them and, once the row of ``n`` is ``taken``, into it; an
        exception is the error the Python loop stops with (with the row of ``n`` when it was taken)."""
        m = self.master
        fn, gi, oi = m._plan[pos][1], m._plan[pos][3], m._plan[pos][4]
        t = m.t0 + n * m.h
        try:
            out = fn(t, gi((signals if self.src is None else self.src).tolist()))
            row = self.row
            for j, i in enumerate(oi):
                signals[i] = out[j]
                if taken:
                    row[i] = out[j]
        except Exception as e:
            if taken:  # the row of t_n is part of the partial result, as in the Python loop
                r = n_rows.value
                self.rec[:, r] = self.row[self.rec_sig]
                self.rec_steps[r] = n
                n_rows.value = r + 1
            return m._stopped(e, t, fn)
        return None

    def _python_instead(self, sig, snapshot, intr):
        """The run again in the Python loop from its start (the stepped FMUs restored from ``snapshot``, the
        blocks reset): a PD twin refused what the Python block computes (a non-finite input or output), and the
        Python loop says what becomes of that (an error at the plant's input, or a value clipped by the
        motor limits)."""
        m = self.master
        for fmu, state in snapshot:
            fmu.set_state(state, time=m.t0)
        for b in m.blocks:
            b.reset(m.t0)
        rows, steps = [], []
        n, t, error, interrupted = m._loop(list(sig), rows, steps, intr)
        idx = m._idx
        cols = {name: [row[idx[name]] for row in rows] for name in m.record_names}
        return n, t, error, interrupted, cols, steps

    def _write_back(self):
        """The FMUs' times, the Jacobi blocks' held outputs and the twins' state as the Python loop leaves them."""
        from controllers.sources import SetpointSteps

        if self._python:  # the Python loop ran the run again (_python_instead): its state stands
            return
        for fmu, comp, arrays in zip(self.fmus, self.comps, self._keep):
            if isinstance(fmu, FMUInstance):
                fmu.time = comp.time
            elif comp.dstate:  # the PID and LQR twins (native_twins.write_back)
                write_back(fmu, twin(fmu), arrays[5], arrays[6])
            elif type(fmu) is SetpointSteps:
                fmu._i = int(arrays[5][0])
                fmu._current = tuple(arrays[3].tolist())
        for b, held in self.delays:
            if held is not None:
                b._held = tuple(held.tolist())

    def _error(self, stop: _Stop, signals: np.ndarray, t: float):
        """The error the Python loop raises where the compiled loop stopped (with the master's handling)."""
        m = self.master
        pos = int(stop.component)
        unit, fmu, arrays = m.units[pos], self.fmus[pos], self._keep[pos]
        stage = pos if unit.stepped else unit.obj.step
        self._write_back()
        try:
            if stop.what == 3:  # the inputs as the unit read them (in_buf)
                m._bad_input(pos, arrays[2][:len(unit.inputs)].tolist(), t)
            elif stop.what == 4:
                m._bad_output(pos, arrays[3][:len(unit.outputs)].tolist(), t)
            else:
                fmu.raise_step_failure(int(stop.what), int(stop.status))
            raise AssertionError(f"the compiled loop stopped at step {stop.n} for no reason")
        except Exception as e:
            return m._stopped(e, t, stage)


__all__ = ["CHUNK", "LOOPS", "LOOP_ENV", "LOOP_SOURCE", "TWINS", "CompiledLoop", "compiled_loop", "library",
           "pd_fmu_parameters", "pd_twin_fmu", "stepped_instance"]
