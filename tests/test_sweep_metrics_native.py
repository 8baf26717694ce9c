"""The metrics' C passes (cosim/native/point_metrics.c, what a sweep point's metrics use) give the numbers of
the numpy definitions in cosim/metrics.py, bit for bit: on random responses, steps, NaN and infinite samples,
constant and one-sample series, and through compute_metrics on recorded results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import metrics as M
from cosim.native_metrics import kernels
from cosim.result import Result

K = kernels()
pytestmark = pytest.mark.skipif(K is None, reason="no C compiler: the metrics stay numpy's")


def _same(a, b):
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return type(a) is type(b) and a == b


def _series(rng, n):
    """A step-like response with noise, sometimes with NaN, infinities, plateaus or a wild scale."""
    t = np.cumsum(rng.uniform(1e-4, 2e-3, n))
    v = 1.0 - np.exp(-t / rng.uniform(0.05, 2.0)) * np.cos(t * rng.uniform(0, 30))
    v = v * rng.choice([1.0, -3.0, 1e-6, 1e6]) + rng.normal(0, rng.choice([0, 1e-3, 0.2]), n)
    kind = rng.integers(6)
    if kind == 1 and n > 2:
        v[rng.integers(n)] = np.nan
    elif kind == 2 and n > 2:
        v[rng.integers(n)] = rng.choice([np.inf, -np.inf])
    elif kind == 3:
        v = np.round(v * 10) / 10  # plateaus at the tenths the paper's rise time looks for
    elif kind == 4:
        v[:] = v[0]
    return t, v


@pytest.mark.parametrize("seed", range(6))
def test_step_metrics_equal_numpys(seed):
    rng = np.random.default_rng(seed)
    for _ in range(150):
        n = int(rng.choice([1, 2, 3, 17, 500, 3001]))
        t, v = _series(rng, n)
        r = float(rng.choice([1.0, -2.0, v[-1], v[0] + 1e-13, 0.0]))
        v0 = float(v[0])
        t0 = float(t[0])
        with np.errstate(all="ignore"):
            ref = M.step_metrics(t, v, r, v0, t0)
            got = M.step_metrics(t, v, r, v0, t0, kernels=K)
        assert _same(ref, got), (n, r, v0, ref, got)


def test_the_raw_passes_equal_their_numpy_expressions():
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.choice([1, 2, 5, 1000]))
        t, x = _series(rng, n)
        _, y = _series(rng, n)
        _, phi = _series(rng, n)
        sp = np.repeat(rng.normal(size=4), -(-n // 4))[:n]
        assert K.last_change(sp) == M._last_change(t, sp)
        with np.errstate(all="ignore"):
            ref = float(np.max(np.abs(phi)))
        assert _same(K.max_abs(phi), ref)
        xd = rng.choice([0.0, 1.0]) if rng.random() < 0.5 else sp
        tols = [float(rng.choice([0.02, 0.5])), 0.02, float(rng.choice([0.02, 1e9]))]
        last = K.outside(x, xd, y, 0.0, phi, tols)
        ref = M.staying_within(t, [x - xd, y - 0.0, phi], tols)
        got = float(t[0]) if last < 0 else None if last == n - 1 else float(t[last + 1])
        assert _same(got, ref)


@pytest.mark.parametrize("seed", range(3))
def test_compute_metrics_of_results_equal_numpys(seed):
    rng = np.random.default_rng(100 + seed)
    for _ in range(40):
        n = int(rng.choice([1, 2, 400, 2001]))
        t, x = _series(rng, n)
        cols = {"x": x}
        for name in ("y", "phi", "vx", "vy", "omega", "u1", "u2"):
            cols[name] = _series(rng, n)[1]
        step = rng.integers(n)
        cols["x_des"] = np.where(np.arange(n) >= step, 1.0, 0.0)
        cols["y_des"] = np.full(n, float(rng.choice([0.0, 1.0])))
        res = Result(t, cols, {"hover_thrust": 1.764})
        with np.errstate(all="ignore"):
            assert _same(M.compute_metrics(res, kernels=K), M.compute_metrics(res))


def test_the_paper_rise_times_tenths_at_their_ties():
    """rint's ties go to even (0.5 -> 0, 1.5 -> 2, 8.5 -> 8, 9.5 -> 10): the C pass's bounds on 10 z."""
    z = np.array([0.05, 0.0500001, 0.15, 0.1499999, 0.85, 0.8500001, 0.95, 0.9499999, np.nextafter(0.05, 1), 1.0])
    for order in (z, z[::-1], np.roll(z, 3)):
        v = order.copy()
        _, _, _, i1, i9, _ = K.step(v, 0.0, 1.0, 0.02)
        tenths = np.rint(v * 10.0)
        assert i1 == (M._last_true(tenths == 1.0) if (tenths == 1.0).any() else -1)
        assert i9 == (M._last_true(tenths == 9.0) if (tenths == 9.0).any() else -1)


def test_the_effort_integrals_equal_numpys_trapezoid():
    rng = np.random.default_rng(11)
    for n in [2, 3, 7, 8, 9, 15, 16, 17, 127, 128, 129, 130, 255, 256, 257, 1000, 8191, 8192, 8193, 10001, 20001]:
        for _ in range(4):
            t = np.cumsum(rng.uniform(1e-4, 2e-3, n))
            u = rng.normal(size=n) * rng.choice([1.0, 1e3, 1e-3, 1e160])
            off = float(rng.normal())
            if rng.random() < 0.2:
                u[rng.integers(n)] = rng.choice([np.nan, np.inf])
            with np.errstate(all="ignore"):
                ref = float(np.trapezoid((u - off) * (u - off), t))
                got = K.integral_square(t, u, off)
            assert _same(got, ref) and _same(M.integral_square(t, u, off), ref), (n, got, ref)
