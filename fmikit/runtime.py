"""Run an FMI 2.0 or FMI 3.0 co-simulation FMU through fmpy, fast and safely.

:class:`FMUInstance` wraps ``fmpy.fmi2.FMU2Slave`` (an FMI 3.0 FMU: ``fmpy.fmi3.FMU3Slave`` behind
:mod:`fmikit.fmi3_slave`, which offers the FMI 2.0 method names the wrapper calls): the FMU is extracted once, value
references are resolved once, the real-valued inputs/outputs exchanged every step use
pre-allocated ctypes buffers, log messages are captured per instance, and every non-OK
FMI status becomes a :class:`SimulationError` naming the call, the time and the FMU's own
log message. Nothing here knows a model: the planar quadrotor's names are :mod:`fmu_plant.plant_fmu`'s.

Lifecycle (as fmpy's ``simulate_fmu``): instantiate -> setupExperiment ->
enter/exitInitializationMode -> doStep... -> terminate -> freeInstance, with ``close()``
(or the context manager) always freeing the instance.

Exit: every instance still open is terminated and freed by an atexit hook, while the
interpreter is whole, and a pythonfmu FMU's binary is never unloaded; Ctrl-C is deferred
during FMU calls (both in :mod:`fmikit.runtime_guard`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import sys
import threading
from pathlib import Path
from typing import NamedTuple

from .errors import SimulationError
from .fmi3_slave import fmu3_slave_class
from .fmu_loading import _open_fmu, binary_problem
from .runtime_guard import LIVE_INSTANCES, PYTHONFMU_LIBS, SIGINT_GUARD

STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
#: set to "0" while an instance is created: the project's pythonfmu slaves then leave their errors to the host's
#: log (their side, fmu_plant/core/slave_support.py, travels inside the FMUs with the standard library only, so it
#: holds the same name; tests/test_fmikit_layout.py checks that the two agree)
STDERR_ENV = "QUADCOSIM_FMU_STDERR"
_ECHO_LOCK = threading.Lock()


@contextlib.contextmanager
def _log_read_here(active: bool):
    """While an instance is created (fmi2Instantiate, fmi2Reset), tell this project's pythonfmu slaves
    that the host reads their log, so they do not also write their errors to stderr
    (:data:`STDERR_ENV`); other FMUs ignore the variable."""
    if not active:
        yield
        return
    with _ECHO_LOCK:
        old = os.environ.get(STDERR_ENV)
        os.environ[STDERR_ENV] = "0"
        try:
            yield
        finally:
            if old is None:
                os.environ.pop(STDERR_ENV, None)
            else:
                os.environ[STDERR_ENV] = old




class NativeCalls(NamedTuple):
    """What :meth:`FMUInstance.native_calls` hands a compiled loop: the FMU's fmi2SetReal, fmi2GetReal and
    fmi2DoStep addresses (fmi3SetFloat64, fmi3GetFloat64, fmi3DoStep when ``fmi3``), its fmi2Component, and
    the exchanged inputs' and outputs' value-reference arrays (addresses of fmi2ValueReference arrays, in
    ``input_names`` / ``output_names`` order)."""

    set_real: int
    get_real: int
    do_step: int
    component: int
    in_vr: int
    n_in: int
    out_vr: int
    n_out: int
    fmi3: bool = False


class FMUInstance:
    """One instance of a co-simulation FMU.

    Args:
        path: the .fmu file, or an already extracted folder
        instance_name: FMI instance name
        inputs / outputs: names of the Real variables exchanged every step (fast path)
        parameters: start values to set before initialization ({name: value})
        start_time: the experiment's start time
        unzip_dir: reuse an extracted folder (the caller owns it)
    """

    def __init__(self, path, instance_name="instance", inputs=(), outputs=(), parameters=None,
                 start_time=0.0, unzip_dir=None, logging_on=True):
        from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        path = Path(path)
        self.path = path
        self._own_dir = None
        self._instantiated = False
        self.unzip_dir, self._own_dir, self.md = _open_fmu(path, unzip_dir)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.log = []  # (status name, category, message)
        self.instance_name = instance_name

        def _logger(component, name, status, category, message):
            try:
                text = message.decode("utf-8", "replace") if message else ""
                cat = category.decode("utf-8", "replace") if category else ""
                self.log.append((STATUS[status] if 0 <= status < len(STATUS) else str(status), cat, text))
            except Exception:  # never let a Python error cross the C boundary
                pass

        self._logger_cb = fmi2CallbackLoggerTYPE(_logger)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._logger_cb
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory

        #: pythonfmu binaries are never unloaded (see the module docstring)
        self._keep_library = (self.md.generationTool or "").startswith("PythonFMU") or \
            (Path(self.unzip_dir) / "resources" / "slavemodule.txt").exists()
        #: FMI 3.0 FMUs run through fmpy's FMU3Slave (Float64 for Real, the same interface here)
        self.fmi3 = self.md.fmiVersion.startswith("3.")
        cwd = os.getcwd()
        try:
            self.slave = (fmu3_slave_class() if self.fmi3 else FMU2Slave)(
                guid=self.md.guid, unzipDirectory=self.unzip_dir,
                modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        except Exception as e:  # fmpy's bare Exception/OSError/AttributeError: one message, not a traceback
            os.chdir(cwd)  # fmpy changes into the binary's folder to load it and stays there when that fails
            self.close()
            raise SimulationError(binary_problem(path, self.unzip_dir, self.md, e)) from None
        if self.fmi3:
            self.slave.py_logger = _logger
        if self._keep_library:
            PYTHONFMU_LIBS.setdefault(self.slave.dll._name, self.slave.dll)
            SIGINT_GUARD.install()
        LIVE_INSTANCES.add(self)
        self.time = float(start_time)
        self._t0 = float(start_time)
        try:
            self._logging_on = bool(logging_on)
            with SIGINT_GUARD.call(), _log_read_here(self._logging_on):
                self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
            self._instantiated = True
            self._set_inout(inputs, outputs)
            self.initialize(parameters or {}, start_time)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ internals
    def vr(self, name):
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise SimulationError(
                f"{self.path.name}: no variable named {name!r} (has: {', '.join(self.variables)})"
            ) from None

    def _set_inout(self, inputs, outputs):
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        ni, no = len(self.input_names), len(self.output_names)
        self._in_vr = (ctypes.c_uint * ni)(*[self.vr(n) for n in self.input_names])
        self._in_buf = (ctypes.c_double * ni)()
        self._out_vr = (ctypes.c_uint * no)(*[self.vr(n) for n in self.output_names])
        self._out_buf = (ctypes.c_double * no)()
        self._n_in, self._n_out = ni, no
        if self.fmi3:
            self._set_inout_fmi3()
            return
        self._names = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
        self._fmi2SetReal = self.slave.dll.fmi2SetReal
        self._fmi2GetReal = self.slave.dll.fmi2GetReal
        self._fmi2DoStep = self.slave.dll.fmi2DoStep
        self._fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        self._fmi2DoStep.restype = ctypes.c_int
        for f in (self._fmi2SetReal, self._fmi2GetReal):
            f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
            f.restype = ctypes.c_int

    # ------------------------------------------------ for a compiled host loop
    @property
    def python_inside(self) -> bool:
        """True for a pythonfmu FMU (its calls need this process's Python interpreter)."""
        return self._keep_library

    def native_calls(self) -> NativeCalls | None:
        """The addresses a compiled loop needs to step this instance as :meth:`step` does, or None when
        it cannot (a pythonfmu FMU, an instance not (or no longer) instantiated). For an FMI 3.0 FMU they are
        fmi3SetFloat64, fmi3GetFloat64 and fmi3DoStep (``fmi3`` is then True: their signatures differ)."""
        if self._keep_library or not self._instantiated or self.slave.component is None:
            return None
        dll = self.slave.dll

        def addr(name):
            return ctypes.cast(getattr(dll, name), ctypes.c_void_p).value

        names = ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep") if self.fmi3 else \
            ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")
        return NativeCalls(*(addr(n) for n in names), self.slave.component, ctypes.addressof(self._in_vr),
                           self._n_in, ctypes.addressof(self._out_vr), self._n_out, self.fmi3)

    def raise_step_failure(self, call: int, status: int):
        """Raise the :class:`SimulationError` :meth:`step` raises when its ``call`` (0 set inputs,
        1 do step, 2 get outputs) returned ``status`` at :attr:`time`."""
        name = self._names[call] + (f"({', '.join(self.input_names)})" if call == 0 else "")
        self._fail(name, status)

    def _set_inout_fmi3(self):
        """The per-step calls of an FMI 3.0 FMU behind the FMI 2.0-shaped fast path of :meth:`step`."""
        dll = self.slave.dll
        set64, get64, do_step = dll.fmi3SetFloat64, dll.fmi3GetFloat64, dll.fmi3DoStep
        for f in (set64, get64):
            f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t]
            f.restype = ctypes.c_int
        do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool, ctypes.c_void_p,
                            ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        do_step.restype = ctypes.c_int
        flags, last = (ctypes.c_bool * 3)(), ctypes.c_double()
        p_event, p_term, p_early = (ctypes.byref(flags, i * ctypes.sizeof(ctypes.c_bool)) for i in range(3))
        p_last = ctypes.byref(last)
        self._names = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")
        self._fmi2SetReal = lambda c, vr, n, buf: set64(c, vr, n, buf, n)
        self._fmi2GetReal = lambda c, vr, n, buf: get64(c, vr, n, buf, n)
        self._fmi2DoStep = lambda c, t, h, no_set: do_step(c, t, h, no_set, p_event, p_term, p_early, p_last)

    def last_message(self):
        for status, _, msg in reversed(self.log):
            if status != "OK":
                return msg
        return self.log[-1][2] if self.log else "(the FMU logged no message)"

    def _fail(self, call, status, signal=None):
        raise SimulationError(
            f"{self.path.name}: {call} returned {STATUS[status] if 0 <= status < 6 else status} "
            f"at t = {self.time:.6g} s: {self.last_message()}",
            time=self.time, signal=signal,
        )

    def _call(self, call, fn, *args, signal=None):
        from fmpy.fmi1 import FMICallException

        try:
            with SIGINT_GUARD.call():
                return fn(*args)
        except FMICallException as e:
            self._fail(call, e.status, signal)

    # ----------------------------------------------------------- lifecycle
    def set(self, values: dict):
        """Set variables by name (Real, Integer, Boolean or String)."""
        by_type = {}
        for name, value in values.items():
            v = self.variables.get(name)
            if v is None:
                self.vr(name)
            by_type.setdefault(v.type, ([], []))
            by_type[v.type][0].append(v.valueReference)
            by_type[v.type][1].append(value)
        setters = {"Real": self.slave.setReal, "Float64": self.slave.setReal, "Integer": self.slave.setInteger,
                   "Boolean": self.slave.setBoolean, "String": self.slave.setString}
        for typ, (vrs, vals) in by_type.items():
            if typ in ("Real", "Float64"):
                vals = [float(x) for x in vals]
            setter = setters.get(typ) or getattr(self.slave, f"set{typ}")  # FMI 3.0: setInt32, setFloat32, ...
            self._call(f"fmi{3 if self.fmi3 else 2}Set{typ}({', '.join(values)})", setter, vrs, vals)

    def get(self, names):
        """Get Real variables by name as a list of floats."""
        return self._call("fmi2GetReal", self.slave.getReal, [self.vr(n) for n in names])

    def get_string(self, name):
        return self._call("fmi2GetString", self.slave.getString, [self.vr(name)])[0]

    def initialize(self, parameters, start_time=0.0):
        self.time = self._t0 = float(start_time)
        self._call("fmi2SetupExperiment", self.slave.setupExperiment, None, self._t0)
        if parameters:
            self.set(parameters)
        self._call("fmi2EnterInitializationMode", self.slave.enterInitializationMode)
        self._call("fmi2ExitInitializationMode", self.slave.exitInitializationMode)

    def reset(self, parameters=None, start_time=None):
        """fmi2Reset and initialise again with new start values (no re-instantiation)."""
        with _log_read_here(self._logging_on):
            self._call("fmi2Reset", self.slave.reset)
        self.initialize(parameters or {}, self._t0 if start_time is None else start_time)

    # ------------------------------------------------------------- stepping
    def step(self, inputs, t, h):
        """Set the exchanged inputs, do one step from ``t`` of size ``h``; return outputs.

        ``inputs`` is a sequence in ``self.input_names`` order; the returned list is in
        ``self.output_names`` order.
        """
        buf = self._in_buf
        for i in range(self._n_in):
            buf[i] = inputs[i]
        comp = self.slave.component
        guard = SIGINT_GUARD  # (inline SigintGuard.call: this is the per-step path)
        guard.depth += 1
        try:
            if self._n_in:
                st = self._fmi2SetReal(comp, self._in_vr, self._n_in, buf)
                if st > 1:
                    self._fail(f"{self._names[0]}({', '.join(self.input_names)})", st)
            self.time = t
            st = self._fmi2DoStep(comp, t, h, 1)
            if st > 1:
                self._fail(self._names[1], st)
            self.time = t + h
            st = self._fmi2GetReal(comp, self._out_vr, self._n_out, self._out_buf)
            if st > 1:
                self._fail(self._names[2], st)
            return self._out_buf[:]
        finally:
            guard.depth -= 1
            if guard.pending and not guard.depth:
                guard.fire()

    def outputs(self):
        with SIGINT_GUARD.call():
            st = self._fmi2GetReal(self.slave.component, self._out_vr, self._n_out, self._out_buf)
        if st > 1:
            self._fail(self._names[2], st)
        return self._out_buf[:]

    # ------------------------------------------------------------ FMU state
    def get_state(self):
        return self._call("fmi2GetFMUstate", self.slave.getFMUstate)

    def set_state(self, state, time=None):
        self._call("fmi2SetFMUstate", self.slave.setFMUstate, state)
        if time is not None:
            self.time = time

    def free_state(self, state):
        self._call("fmi2FreeFMUstate", self.slave.freeFMUstate, state)

    def serialize_state(self, state) -> bytes:
        return self._call("fmi2SerializeFMUstate", self.slave.serializeFMUstate, state)

    def deserialize_state(self, data: bytes):
        return self._call("fmi2DeSerializeFMUstate", self.slave.deSerializeFMUstate, data)

    # --------------------------------------------------------------- closing
    def close(self):
        """Terminate and free the instance (idempotent); remove an own extraction folder."""
        slave = getattr(self, "slave", None)
        if slave is not None and self._instantiated:
            self._instantiated = False
            with SIGINT_GUARD.call():
                try:
                    slave.terminate()
                except Exception:
                    pass
                try:
                    slave.fmi2FreeInstance(slave.component)
                except Exception:
                    pass
                slave.component = None
            if not self._keep_library:
                try:
                    slave.freeLibrary()
                except Exception:
                    pass
        if self._own_dir:
            shutil.rmtree(self._own_dir, ignore_errors=True)
            self._own_dir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        if sys.is_finalizing():  # too late to call into the FMU safely: the OS reclaims it
            return
        try:
            self.close()
        except Exception:
            pass
