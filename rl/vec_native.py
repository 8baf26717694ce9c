"""The compiled vector step of :class:`rl.vec_env.FMUVecEnv`: the FMUs of N envs stepped by one call of
``rl/native/vec_step.c`` (built on first use by :func:`fmu_plant.c_library.load_c_library`), through the FMUs'
own binaries (the function pointers and instance handles of fmpy's loaded libraries), for native FMI 2.0 / 3.0
FMUs.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from .config import EnvConfigError

VEC_SOURCE = Path(__file__).resolve().parent / "native" / "vec_step.c"


_CALLS = ("set inputs", "do step", "get outputs")


class _FMU(ctypes.Structure):
    _fields_ = [("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("component", ctypes.c_void_p), ("in_vr", ctypes.c_void_p), ("out_vr", ctypes.c_void_p)]


class _PlainArgs(ctypes.Structure):
    """The fixed arguments of ``qv_plain`` (vec_step.c's qv_plain_args), set once per vector env."""
    _fields_ = [("fmus", ctypes.c_void_p), *((f, ctypes.c_long) for f in ("n_envs", "fmi3", "n_act", "n_out", "k",
                                                                          "max_actions")),
                ("t0", ctypes.c_double), ("h", ctypes.c_double),
                *((f, ctypes.c_void_p) for f in ("actions", "lo", "hi", "norm", "inputs", "outputs", "obs", "steps",
                                                 "actions_taken", "rewards", "term", "trunc", "times", "call",
                                                 "status"))]


def vec_library():
    """(the compiled vector step, None) or (None, why it is not available)."""
    from fmu_plant.c_library import load_c_library

    lib, why = load_c_library(VEC_SOURCE, "vec-env")
    if lib is not None and not getattr(lib, "_qv_typed", False):
        lp, d, vp = ctypes.c_long, ctypes.c_double, ctypes.c_void_p
        lib.qv_step.restype = lp
        lib.qv_step.argtypes = [vp, lp, lp, lp, lp, lp, vp, vp, vp, d, d, vp, vp, vp, vp]
        lib.qv_loop.restype = lp
        lib.qv_loop.argtypes = [vp, lp, lp, lp, lp, lp, vp, lp, vp, vp, d, d, lp, vp, vp, vp]
        lib.qv_plain.restype = lp
        lib.qv_plain.argtypes = [vp, vp]
        lib._qv_typed = True
    return lib, why


def native_fmu_calls(fmu):
    """(an :class:`_FMU` row for ``fmu``, FMI 3.0 or not) or (None, why the compiled step cannot take it)."""
    from fmikit.runtime import FMUInstance

    if not isinstance(fmu, FMUInstance) or type(fmu).step is not FMUInstance.step:
        return None, f"{type(fmu).__name__} is not an FMUInstance"
    if fmu.python_inside:
        return None, f"{fmu.path.name} is a pythonfmu FMU (its calls need Python)"
    if fmu.slave is None or fmu.slave.component is None:
        return None, f"{fmu.path.name} is not instantiated"
    c = fmu.native_calls()
    fmi3 = bool(fmu.fmi3)
    if c is not None:
        return _FMU(c.set_real, c.get_real, c.do_step, c.component, c.in_vr, c.out_vr), fmi3
    if not fmi3:
        return None, f"{fmu.path.name}: no native calls"
    dll = fmu.slave.dll

    def addr(name):
        return ctypes.cast(getattr(dll, name), ctypes.c_void_p).value

    # an FMI 3.0 FMU: fmi3SetFloat64 / fmi3DoStep / fmi3GetFloat64 and the instance's value-reference arrays
    return _FMU(addr("fmi3SetFloat64"), addr("fmi3GetFloat64"), addr("fmi3DoStep"), fmu.slave.component,
                ctypes.addressof(fmu._in_vr), ctypes.addressof(fmu._out_vr)), True


class _CompiledStepper:
    """The FMUs of N envs stepped by one call of ``qv_step`` (rows refreshed when an env re-instantiates)."""

    def __init__(self, envs, lib):
        self.envs, self.lib = envs, lib
        self.n = len(envs)
        self.rows = (_FMU * self.n)()
        self.fmus = [None] * self.n
        self.fmi3 = None
        self.n_in, self.n_out = len(envs[0].input_names), len(envs[0].observation_names)
        self.inputs = np.zeros((self.n, self.n_in))
        self.outputs = np.zeros((self.n, self.n_out))
        self.steps = np.zeros(self.n, dtype=np.dtype(ctypes.c_long))
        self.times = np.zeros(self.n)
        self.mask = np.zeros(self.n, dtype=np.uint8)
        self._call, self._status = ctypes.c_long(0), ctypes.c_long(0)
        # the arrays stay in place (written with [:] / np.copyto): their addresses, once, not per call
        self._p_in, self._p_out, self._p_steps = (a.ctypes.data for a in (self.inputs, self.outputs, self.steps))
        self._p_mask, self._p_times = self.mask.ctypes.data, self.times.ctypes.data
        self._p_call, self._p_status = ctypes.addressof(self._call), ctypes.addressof(self._status)
        for i in range(self.n):
            why = self.refresh(i)
            if why is not None:
                raise ValueError(why)

    def refresh(self, i) -> str | None:
        """Take env i's current FMU instance (after a re-instantiation); why not, if it cannot."""
        fmu = self.envs[i].plant.fmu
        if fmu is self.fmus[i]:
            return None
        row, fmi3 = native_fmu_calls(fmu)
        if row is None:
            return fmi3
        if self.fmi3 is not None and fmi3 != self.fmi3:
            return "the envs mix FMI 2.0 and 3.0 FMUs"
        self.fmi3, self.rows[i], self.fmus[i] = fmi3, row, fmu
        return None

    def after_reset(self, i):
        """Env i was reset: take its FMU instance if it is a new one (a re-instantiation)."""
        if self.envs[i].plant.fmu is not self.fmus[i]:
            why = self.refresh(i)
            if why is not None:
                raise EnvConfigError(f"env {i}: its FMU cannot be stepped by the compiled vector step: {why}")

    def step(self, active: np.ndarray | None, k: int, t0: float, h: float):
        """Step the active envs (None: all; ``self.inputs`` set, ``self.steps`` their step counts); outputs in
        ``self.outputs``. The instances' ``time`` (read by their error messages) is set for the failed one only."""
        if active is not None:
            np.copyto(self.mask, active, casting="unsafe")
        failed = self.lib.qv_step(self.rows, self.n, int(self.fmi3), self.n_in, self.n_out, k, self._p_in,
                                  self._p_out, self._p_steps, t0, h, None if active is None else self._p_mask,
                                  self._p_times, self._p_call, self._p_status)
        if failed >= 0:
            fmu = self.fmus[failed]
            fmu.time = float(self.times[failed])
            fmu.raise_step_failure(int(self._call.value), int(self._status.value))

    def loop(self, k: int, t0: float, h: float, vector_steps: int, inputs=None) -> None:
        """``vector_steps`` vector steps of every env, all in C (the benchmark's plain C loop): vector step s
        with ``inputs[s % len(inputs)]`` (an array of shape (m, N, n_in)), or ``self.inputs`` throughout."""
        steps = self.steps.copy()
        seq = np.ascontiguousarray(self.inputs if inputs is None else inputs, dtype=np.float64)
        seq = seq.reshape(-1, self.n, self.n_in)
        failed = self.lib.qv_loop(self.rows, self.n, int(self.fmi3), self.n_in, self.n_out, k, seq.ctypes.data,
                                  len(seq), self.outputs.ctypes.data, steps.ctypes.data, t0, h,
                                  vector_steps, self.times.ctypes.data, ctypes.byref(self._call),
                                  ctypes.byref(self._status))
        for i, fmu in enumerate(self.fmus):
            fmu.time = float(self.times[i])
        if failed >= 0:
            self.fmus[failed].raise_step_failure(int(self._call.value), int(self._status.value))

    def plain_args(self, venv) -> _PlainArgs:
        """``qv_plain``'s arguments over the buffers of ``venv`` (a plain :class:`rl.vec_env.FMUVecEnv`: its
        actions, observations, FMU outputs, counters, rewards, ends and times, which stay in place)."""
        e0 = venv.envs[0]
        self._plain_keep = lo, hi, norm = (np.ascontiguousarray(e0._act_low, dtype=np.float64),
                                           np.ascontiguousarray(e0._act_high, dtype=np.float64),
                                           np.ascontiguousarray(e0._act_norm, dtype=np.uint8))
        arrays = dict(actions=venv._act_buf, lo=lo, hi=hi, norm=norm, inputs=self.inputs, outputs=venv._values,
                      obs=venv._obs, steps=venv._steps, actions_taken=venv._actions, rewards=venv._rewards,
                      term=venv._term, trunc=venv._trunc, times=self.times)
        for name, arr in arrays.items():  # the C side reads and writes them as plain C arrays
            assert arr.flags.c_contiguous and arr.dtype.itemsize == ctypes.sizeof(_C_TYPES[name]), name
        return _PlainArgs(ctypes.addressof(self.rows), self.n, int(self.fmi3), len(e0.action_names), self.n_out,
                          venv._k, -1 if e0.max_actions is None else e0.max_actions, venv._t0, venv._h,
                          *(arrays[f].ctypes.data for f in ("actions", "lo", "hi", "norm", "inputs", "outputs",
                                                            "obs", "steps", "actions_taken", "rewards", "term",
                                                            "trunc", "times")),
                          self._p_call, self._p_status)

    def plain(self, args: _PlainArgs, active: np.ndarray | None) -> int:
        """One ``qv_plain`` vector step (``active``: a mask, None: every env); raises the FMU's step failure.
        Returns -1, or -2 - i when env i's action is not finite (nothing stepped)."""
        if active is not None:
            np.copyto(self.mask, active, casting="unsafe")
        got = self.lib.qv_plain(ctypes.addressof(args), None if active is None else self._p_mask)
        if got >= 0:
            fmu = self.fmus[got]
            fmu.time = float(self.times[got])
            fmu.raise_step_failure(int(self._call.value), int(self._status.value))
        return got


_C_TYPES = {"actions": ctypes.c_double, "lo": ctypes.c_double, "hi": ctypes.c_double, "norm": ctypes.c_ubyte,
            "inputs": ctypes.c_double, "outputs": ctypes.c_double, "obs": ctypes.c_float, "steps": ctypes.c_long,
            "actions_taken": ctypes.c_long, "rewards": ctypes.c_double, "term": ctypes.c_ubyte,
            "trunc": ctypes.c_ubyte, "times": ctypes.c_double}
