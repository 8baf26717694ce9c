"""The metrics' array passes in C (``cosim/native/point_metrics.c``), for the sweep points' metrics.

:func:`kernels` gives the loaded library's functions (or None: no C compiler, an untrusted build folder, a
platform without it); :func:`cosim.metrics.compute_metrics` takes them (``kernels=``) and then runs, for each
response, one loop over its samples instead of about fifteen numpy passes, with the same doubles: each kernel
returns what the numpy expressions of :mod:`cosim.metrics` compute (indices, maxima with numpy's NaN rule), and
the rest (interpolations, integrals) stays in Python and numpy (tests/test_sweep_metrics_native.py). The file is
compiled on first use beside the compiled loop (``<build dir>/native-loop/``, its own source-digest stamp), with
the compiled loop's compiler and flags.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import threading
from pathlib import Path

import numpy as np

from fmikit.errors import FMUBuildError

from .native_library import _SUFFIX, FLAGS, _compile

SOURCE = Path(__file__).resolve().parent / "native" / "point_metrics.c"
_LOCK = threading.Lock()
_LOADED: dict = {}  # (build folder's variables) -> Kernels or None
_D = ctypes.POINTER(ctypes.c_double)


class Kernels:
    """The C functions over float64 arrays (contiguous; any other array is copied first)."""

    def __init__(self, lib):
        lib.qm_last_change.restype = ctypes.c_long
        lib.qm_last_change.argtypes = [ctypes.c_void_p, ctypes.c_long]
        lib.qm_step.restype = None
        lib.qm_step.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]
        lib.qm_outside.restype = ctypes.c_long
        lib.qm_outside.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_long, ctypes.c_double, ctypes.c_double,
                                                           ctypes.c_double]
        lib.qm_max_abs.restype = ctypes.c_double
        lib.qm_max_abs.argtypes = [ctypes.c_void_p, ctypes.c_long]
        lib.qm_trapezoid_terms.restype = None
        lib.qm_trapezoid_terms.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long, ctypes.c_double,
                                           ctypes.c_void_p]
        self._terms = np.empty(0)
        self._lib = lib
        self._out = np.empty(1)
        self._idx = np.empty(5, dtype=np.dtype(ctypes.c_long))
        self._p_out = self._out.__array_interface__["data"][0]
        self._p_idx = self._idx.__array_interface__["data"][0]

    @staticmethod
    def _arr(v):
        a = v if type(v) is np.ndarray and v.dtype == np.float64 and v.flags.c_contiguous else \
            np.ascontiguousarray(v, dtype=float)
        return a, a.__array_interface__["data"][0]

    def last_change(self, sp) -> int:
        a, p = self._arr(sp)
        return int(self._lib.qm_last_change(p, a.size))

    def step(self, v, v0: float, r: float, band: float):
        """(z.max(), first k of z >= 0.1, of z >= 0.9, last k of rint(10 z) == 1, == 9, last k of |v - r| > band),
        z = (v - v0) / (r - v0); -1 for none."""
        a, p = self._arr(v)
        self._lib.qm_step(p, a.size, v0, r - v0, r, band, self._p_out, self._p_idx)
        return (float(self._out[0]), *(int(i) for i in self._idx))

    def outside(self, x, xd, y, yd, phi, tols) -> int:
        """The last k where |x - xd|, |y - yd| or |phi| is above its tolerance (xd, yd: arrays or 0.0); -1: none."""
        arrays = [self._arr(x), self._arr(y), self._arr(phi)]

        def setpoint(v, like):
            if np.isscalar(v) and v == 0.0:
                return None
            return self._arr(v if np.shape(v) == np.shape(like) else np.broadcast_to(v, np.shape(like)))

        xd_a, yd_a = setpoint(xd, x), setpoint(yd, y)
        return int(self._lib.qm_outside(arrays[0][1], None if xd_a is None else xd_a[1], arrays[1][1],
                                        None if yd_a is None else yd_a[1], arrays[2][1], arrays[0][0].size,
                                        *(float(t) for t in tols)))

    def integral_square(self, t, u, offset: float) -> float:
        """:func:`cosim.metrics.integral_square` (at least 2 samples): its terms in C, summed by numpy as
        ``np.trapezoid`` sums them."""
        (_t, pt), (ua, pu) = self._arr(t), self._arr(u)  # (_t alive over the call)
        n = ua.size
        if self._terms.size < n - 1:
            self._terms = np.empty(n - 1)
        terms = self._terms[:n - 1]
        self._lib.qm_trapezoid_terms(pt, pu, n, float(offset), terms.__array_interface__["data"][0])
        return float(terms.sum())

    def max_abs(self, v) -> float:
        a, p = self._arr(v)
        return float(self._lib.qm_max_abs(p, a.size))


def kernels():
    """The :class:`Kernels` of this process (built once), or None where they cannot be built or loaded."""
    key = (os.environ.get("QUADCOSIM_BUILD_DIR"), os.environ.get("XDG_CACHE_HOME"), os.environ.get("CC"))
    if key in _LOADED:
        return _LOADED[key]
    with _LOCK:
        if key not in _LOADED:
            _LOADED[key] = _load()
        return _LOADED[key]


def _load():
    from fmikit.locations import default_build_dir
    from fmikit.stamp import ensure_built

    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        return None
    try:
        target = ensure_built(default_build_dir() / "native-loop" / f"point_metrics{_SUFFIX}", [SOURCE],
                              lambda t: _compile(t, cc, SOURCE), {"cc": cc, "flags": list(FLAGS)}, executable=True,
                              what="compiled metrics")
        return Kernels(ctypes.CDLL(str(target)))
    except (FMUBuildError, OSError):  # (an untrusted folder too): numpy computes the metrics as ever
        return None


__all__ = ["Kernels", "SOURCE", "kernels"]
