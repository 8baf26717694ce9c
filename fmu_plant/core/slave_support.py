"""What every pythonfmu slave of this project shares: nothing a host does can crash it.

pythonfmu 0.7's C wrapper (``libpythonfmu-export.so``) has four traps, each handled here:

* **A Python exception leaving a callback** makes the wrapper report fmi2Fatal and release
  the instance's Python objects without forgetting them: the next exception, ``fmi2Terminate``
  or ``fmi2FreeInstance`` releases them again (a double free: a segfault or glibc's "corrupted
  double-linked list"). So every callback the wrapper calls is guarded (:class:`GuardedSlave`
  wraps them when a slave class is defined): an exception, ``KeyboardInterrupt`` included, becomes
  an ERROR log message and a failed instance (a signal handled at the very first instruction of
  a callback, before the guard, remains the host's to defer: fmu_plant/runtime.py does), and the next ``fmi2DoStep`` returns a non-OK
  status (pythonfmu maps a failed step to fmi2Discard) repeating the message, until
  ``fmi2Reset`` or ``fmi2SetFMUstate``. A bad value is refused the same way.
* **FMU state bytes** from the host are validated before anything touches the instance: a
  magic word, the slave's kind, the payload length and a CRC-32 (:func:`state_to_bytes`,
  :func:`state_from_bytes`), then every key, type and value of the state (a crafted state
  with m = -1 is refused like ``fmi2SetReal`` refuses it). pythonfmu gives
  ``fmi2DeSerializeFMUstate`` no way to fail without fmi2Fatal, so bad bytes deserialize
  to a *refused state*: setting it logs the reason and fails the instance.
* **Every fmi2Instantiate re-executes the model script** (to find the slave class) in the
  cached module's namespace, keeps a list holding the new class forever (~30 KB per instance)
  and drops one reference to the module's ``__dict__`` that it never took. The slave classes'
  metaclass (:class:`OncePerProcess`) returns the class already defined instead of a new one
  and gives the module dict back the reference the wrapper takes away.
* **Each instantiation inserts the resources folder into sys.path** again: the duplicates are
  removed when the instance is created (one entry per extraction folder remains).
* **Log messages reach the host only when it turned logging on**: with fmpy's defaults a refused
  value would go unseen, so the first error of an instance is also written to stderr, unless
  the host instantiated it with ``QUADCOSIM_FMU_STDERR=0`` in the environment (it reads the log
  itself, as the project's runtime does).

Standard library only: this module travels inside each FMU (in the plant's
``quadcosim_plantcore`` and in the controller's ``quadcosim_pdcore``), beside pythonfmu's
runtime, which the slave classes import themselves.
"""

import abc
import functools
import json
import math
import operator
import os
import struct
import sys
import zlib

#: A serialized state: MAGIC, the payload length and its CRC-32 (little-endian uint32 each), then the
#: payload, UTF-8 JSON {"kind": slave class name, "state": {...}}.
STATE_MAGIC = b"QCPYST01"
_HEADER = struct.Struct("<8sII")
#: Set to "0" in the environment while a host instantiates an FMU whose log it forwards itself:
#: that instance then does not also write its errors to stderr (see :meth:`GuardedSlave._echo`).
STDERR_ENV = "QUADCOSIM_FMU_STDERR"
#: The key of a refused state (what fmi2DeSerializeFMUstate returns for bad bytes).
REFUSED = "__quadcosim_refused__"
#: The default experiment of every FMU of the project (start, stop, step in s): the plant, the PD controller
#: and the policy FMUs agree (5 s shows a step response settle; the native FMUs copy the pythonfmu ones)
DEFAULT_EXPERIMENT = (0.0, 5.0, 1e-3)


def state_to_bytes(kind, state) -> bytes:
    payload = json.dumps({"kind": kind, "state": state}, allow_nan=False, separators=(",", ":")).encode("utf-8")
    return _HEADER.pack(STATE_MAGIC, len(payload), zlib.crc32(payload)) + payload


def state_from_bytes(kind, data) -> dict:
    """The state dict of ``kind`` in ``data``; ValueError naming the problem otherwise."""
    data = bytes(data)
    if len(data) < _HEADER.size:
        raise ValueError(f"{len(data)} bytes is too short for a serialized {kind} state")
    magic, length, crc = _HEADER.unpack_from(data)
    if magic != STATE_MAGIC:
        raise ValueError(f"the bytes are not a serialized {kind} state (magic {magic!r})")
    payload = data[_HEADER.size:]
    if len(payload) != length:
        raise ValueError(f"the state holds {len(payload)} payload bytes, its header says {length}")
    if zlib.crc32(payload) != crc:
        raise ValueError("checksum mismatch, the state bytes were altered")
    try:
        doc = json.loads(payload.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise ValueError(f"the state payload is not JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("kind") != kind or not isinstance(doc.get("state"), dict):
        raise ValueError(f"the bytes are not a state of {kind}")
    return doc["state"]


def _no_constant(name):
    raise ValueError(f"{name} in the state")


# --------------------------------------------------------- the class re-execution
def _give_back_reference(namespace) -> bool:
    """Py_IncRef the module dict once (see the module docstring); False if not possible."""
    try:
        import ctypes

        ctypes.pythonapi.Py_IncRef(ctypes.py_object(namespace))
        return True
    except Exception:
        return False


class OncePerProcess(abc.ABCMeta):
    """Metaclass of the slave classes: one class per process, however often pythonfmu re-runs the script.

    pythonfmu 0.7 runs the model script again at every ``fmi2Instantiate`` with the cached module's
    dict as globals and a fresh dict as locals (a normal import runs it with locals = globals). Then
    the class statement returns the class defined by the import (the wrapper looks the class up on
    the module by name anyway), and the module dict gets the reference back that the wrapper
    decrements; without this the wrapper's leaked list keeps every new class (and the module dict
    alive by accident).
    """

    def __new__(mcls, name, bases, namespace, **kw):
        try:
            frame = sys._getframe(1)  # the module body executing the class statement
            glob = frame.f_globals
            reexecuted = frame.f_locals is not glob and frame.f_code.co_name == "<module>"
        except (AttributeError, ValueError):
            reexecuted, glob = False, None
        if reexecuted:
            old = glob.get(name)
            if isinstance(old, mcls) and old.__qualname__ == namespace.get("__qualname__") \
                    and _give_back_reference(glob):
                cell = namespace.get("__classcell__")  # the discarded body's super() cell
                if cell is not None:
                    cell.cell_contents = old
                return old
        return super().__new__(mcls, name, bases, namespace, **kw)


# ------------------------------------------------------------------ the guard
def _fallback_values(default):
    return lambda args: [default] * len(args[0]) if args else []


#: The callbacks pythonfmu's wrapper calls on an instance, and what a guarded one returns on failure.
_CALLBACKS = {
    "setup_experiment": lambda args: None,
    "enter_initialization_mode": lambda args: None,
    "exit_initialization_mode": lambda args: None,
    "terminate": lambda args: None,
    "do_step": lambda args: False,
    "set_real": lambda args: None,
    "set_integer": lambda args: None,
    "set_boolean": lambda args: None,
    "set_string": lambda args: None,
    "get_real": _fallback_values(float("nan")),
    "get_integer": _fallback_values(0),
    "get_boolean": _fallback_values(False),
    "get_string": _fallback_values(""),
    "_get_fmu_state": None,  # returns a refused state, filled in by _guard
    "_set_fmu_state": lambda args: None,
}


def _guard(name, fn):
    @functools.wraps(fn)
    def guarded(self, *args):
        try:
            return fn(self, *args)
        except BaseException as e:  # noqa: B036 - nothing may reach the C wrapper, not even Ctrl-C
            return callback_failed(self, name, e, args)

    guarded._quadcosim_guarded = True
    return guarded


def callback_failed(slave, name, error, args):
    """What the guarded callback ``name`` returns when ``error`` left it (called with ``args``): the error is
    logged and fails the instance, and the callback gives its fallback (:data:`_CALLBACKS`)."""
    msg = f"{name} failed: {type(error).__name__}: {error}"
    try:
        slave._error(msg)
    except BaseException:  # noqa: B036
        pass
    fallback = _CALLBACKS[name]
    if fallback is None:
        return {REFUSED: msg}
    return fallback(args)


def guards_itself(fn):
    """Mark a callback whose whole body is one ``try`` ending in ``except BaseException as e: return
    callback_failed(self, NAME, e, ARGS)``: the guard :class:`GuardedSlave` would wrap around it, written in
    the callback itself (the per-step set_real, do_step and get_real: one Python call less per FMI call;
    tests/test_fmu_guard.py raises inside each)."""
    fn._quadcosim_guarded = True
    return fn


class GuardedSlave(metaclass=OncePerProcess):
    """Mixin placed before ``Fmi2Slave`` in a slave's bases.

    The slave sets ``LOG_ERROR`` (pythonfmu's ``Fmi2Status.error``), calls
    :meth:`_init_guard` in ``__init__``, calls :meth:`_fast_exchange` with its inputs (and
    outputs) after registering its variables and may add checks of restored state values to
    ``_state_checks`` ({name: function(value) -> problem text or None}). A slave whose state
    holds more than its variables extends ``_get_fmu_state`` and ``_apply_fmu_state`` (called
    with a state that passed every check).
    """

    LOG_ERROR = None

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        exit_init = cls.__dict__.get("exit_initialization_mode")
        if exit_init is not None and not getattr(exit_init, "_quadcosim_guarded", False):
            @functools.wraps(exit_init)
            def exit_initialization_mode(self, _exit=exit_init):
                out = _exit(self)
                self._initialized = True  # from here on, fixed parameters cannot be set (FMI 2.0, 4.2.4)
                return out
            cls.exit_initialization_mode = exit_initialization_mode
        for name in _CALLBACKS:
            fn = getattr(cls, name, None)
            if fn is not None and not getattr(fn, "_quadcosim_guarded", False):
                setattr(cls, name, _guard(name, fn))

    def _init_guard(self):
        self._initialized = False
        self._failed = False
        self._fail_msg = ""
        self._fast_exchange((), ())
        self._state_checks = {}
        self._echo_errors = os.environ.get(STDERR_ENV, "1") != "0"
        _dedupe_sys_path(getattr(self, "resources", None))

    def _fast_exchange(self, inputs, outputs):
        """The per-step exchange: the Real inputs (finite values only) and outputs by name, in the order a
        host exchanging all of them in one call gives them (registration order): set and got without
        pythonfmu's per-variable setter and getter calls; any other call takes the general path."""
        by_name = {v.name: vr for vr, v in getattr(self, "vars", {}).items()}
        self._fast_inputs = {by_name[n]: n for n in inputs}
        self._input_vrs = [by_name[n] for n in inputs]  # (a list: the wrapper passes lists, and [..] != (..))
        self._input_names = tuple(inputs)
        self._fast_outputs = {by_name[n]: n for n in outputs}
        self._output_vrs = [by_name[n] for n in outputs]
        self._get_outputs = operator.attrgetter(*outputs) if len(outputs) > 1 else None

    def _error(self, msg):
        """Refuse a value: log it and fail every later step (the first such message also on stderr)."""
        self.log(msg, self.LOG_ERROR)
        if not self._failed:
            self._failed = True
            self._fail_msg = msg
            self._echo(msg)

    def _echo(self, msg):
        """Write an error to stderr unless the host that instantiated this instance said it reads the log.

        pythonfmu 0.7's wrapper hands log messages to the host's logger only when the host turned
        logging on, so in ``fmpy.simulate_fmu(...)`` with its defaults a refused parameter would
        otherwise go unseen (the run just ends after the failed step). A host that forwards the FMI
        log itself sets ``QUADCOSIM_FMU_STDERR=0`` while it instantiates (the project's runtime does).
        """
        if not self._echo_errors:
            return
        try:
            sys.stderr.write(f"{self.instance_name} [error]: {msg}\n")
            sys.stderr.flush()
        except Exception:  # no usable stderr in this host: the FMI log still has the message
            pass

    def _input_setter(self, name, kind="input"):
        """Setter of a Real that must be finite (``kind`` names it in the message)."""
        def setter(value):
            v = float(value)
            if not math.isfinite(v):
                self._error(f"{kind} {name} = {v!r} is not finite; value refused")
                return
            setattr(self, name, v)
        return setter

    def _refuse_step(self, current_time, step_size):
        """True (after logging why) when the step from ``current_time`` must fail."""
        if self._failed:
            self.log(f"step refused at t = {current_time!r}: {self._fail_msg} "
                     "(the instance stays failed until fmi2Reset or fmi2SetFMUstate)", self.LOG_ERROR)
            return True
        if not (step_size > 0.0 and math.isfinite(step_size)):
            msg = f"communication step size = {step_size!r} must be finite and > 0"
            self.log(msg, self.LOG_ERROR)
            self._echo(msg)
            return True
        return False

    def _settable(self, vr) -> bool:
        """False (after refusing it: an error logged, the next step fails) if the variable ``vr`` cannot be set
        now: an output, a calculated parameter or the independent variable never; a fixed (or constant)
        variable not after fmi2ExitInitializationMode (FMI 2.0 co-simulation: tunable parameters and inputs
        only)."""
        var = getattr(self, "vars", {}).get(vr)
        if var is None:
            return True  # pythonfmu says it has no such variable
        causality = getattr(getattr(var, "causality", None), "name", None)
        variability = getattr(getattr(var, "variability", None), "name", None)
        if causality in ("output", "calculatedParameter", "independent"):
            self._error(f"{causality} {var.name} cannot be set (value refused)")
            return False
        if variability in ("fixed", "constant") and getattr(self, "_initialized", False):
            self._error(f"{var.name} is {variability}: it can be set only before fmi2ExitInitializationMode "
                        "(value refused)")
            return False
        return True

    def set_integer(self, vrs, values):
        for vr, value in zip(vrs, values):
            if self._settable(vr):
                super().set_integer([vr], [value])

    def set_boolean(self, vrs, values):
        for vr, value in zip(vrs, values):
            if self._settable(vr):
                super().set_boolean([vr], [value])

    def set_string(self, vrs, values):
        for vr, value in zip(vrs, values):
            if self._settable(vr):
                super().set_string([vr], [value])

    # The per-step exchange (same semantics as Fmi2Slave.set_real/get_real, with the checks above).
    @guards_itself
    def set_real(self, vrs, values):
        try:
            if vrs == self._input_vrs:  # every input at once, in order: the per-step call
                total = sum(values)
                if total - total == 0.0:  # every value finite (else one by one: the bad one is named)
                    self.__dict__.update(zip(self._input_names, values))
                    return
            fast = self._fast_inputs
            for vr, value in zip(vrs, values):
                name = fast.get(vr)
                if name is None:
                    if self._settable(vr):
                        super().set_real([vr], [value])
                elif value - value == 0.0:  # finite
                    setattr(self, name, value)
                else:
                    self._error(f"input {name} = {value!r} is not finite; value refused")
        except BaseException as e:  # noqa: B036 - the guard (see guards_itself)
            return callback_failed(self, "set_real", e, (vrs, values))

    @guards_itself
    def get_real(self, vrs):
        try:
            if vrs == self._output_vrs and self._get_outputs is not None:  # every output, in order
                return list(self._get_outputs(self))
            names = self._fast_outputs
            try:
                return [getattr(self, names[vr]) for vr in vrs]
            except KeyError:
                return super().get_real(vrs)
        except BaseException as e:  # noqa: B036 - the guard (see guards_itself)
            return callback_failed(self, "get_real", e, (vrs,))

    # ------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_failed"] = self._failed
        state["_fail_msg"] = self._fail_msg
        return state

    def _set_fmu_state(self, state):
        """Restore a state only if every key, type and value in it is valid; otherwise refuse it whole."""
        problem = self._state_problem(state)
        if problem is not None:
            self._error(f"fmi2SetFMUstate: {problem}; state refused, the instance is unchanged")
            return
        self._apply_fmu_state(state)

    def _apply_fmu_state(self, state):
        """Set a validated state (a slave with extra state entries extends this)."""
        super()._set_fmu_state(state)

    def _state_problem(self, state):
        if not isinstance(state, dict):
            return f"expected a state dict, got {type(state).__name__}"
        if REFUSED in state:
            return str(state[REFUSED])
        current = self._get_fmu_state()
        missing = [k for k in current if k not in state]
        unknown = [str(k) for k in state if k not in current]
        if missing or unknown:
            return (f"the state does not fit this FMU (missing: {', '.join(missing) or '-'}; "
                    f"unknown: {', '.join(unknown) or '-'})")
        for key, value in state.items():
            problem = _type_problem(current[key], value)
            if problem is None:
                check = self._state_checks.get(key)
                problem = check(value) if check is not None else None
            if problem is not None:
                return f"the state holds {key} = {value!r}: {problem}"
        return None

    @classmethod
    def _fmu_state_to_bytes(cls, state):
        try:
            return state_to_bytes(cls.__name__, state)
        except BaseException as e:  # noqa: B036 - a refused state cannot be serialized: empty bytes
            return state_to_bytes(cls.__name__, {REFUSED: f"fmi2SerializeFMUstate failed: {e}"})

    @classmethod
    def _fmu_state_from_bytes(cls, data):
        try:
            state = state_from_bytes(cls.__name__, data)
            if REFUSED in state:
                return {REFUSED: str(state[REFUSED])}
            return state
        except BaseException as e:  # noqa: B036 - never raise into the C wrapper
            return {REFUSED: f"fmi2DeSerializeFMUstate: {e}"}


def _type_problem(current, value):
    """None when ``value`` may replace ``current`` in a state (same kind; a Real must be finite)."""
    if current is None:  # an entry not set yet: None, a flag or a finite number
        if value is None or isinstance(value, bool) or (isinstance(value, (int, float)) and math.isfinite(value)):
            return None
        return "expected nothing, a flag or a finite number"
    if isinstance(current, bool):
        return None if isinstance(value, bool) else "expected true or false"
    if isinstance(current, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return "expected a number"
        if isinstance(current, int) and not isinstance(value, int):
            return "expected an integer"
        if not math.isfinite(value):
            return "not finite"
        return None
    if isinstance(current, str):
        return None if isinstance(value, str) else "expected a string"
    return None if type(value) is type(current) else f"expected {type(current).__name__}"


def _dedupe_sys_path(folder):
    """Keep one sys.path entry for ``folder`` (pythonfmu inserts it again at every instantiation)."""
    if not folder or sys.path.count(folder) < 2:
        return
    first = sys.path.index(folder)
    sys.path[:] = [p for i, p in enumerate(sys.path) if p != folder or i == first]
