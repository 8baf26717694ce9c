"""The step metrics a sweep computes for every point (cosim.metrics, vectorised: they are part of a point's fixed cost)
give exactly what their written definitions give: the paper's rise time is the last samples where
``round(z, 1)`` equals 0.1 and 0.9 (``numpy.isclose``), the 10-90 % rise time interpolates at the first samples at
or above 10 % and 90 %, on responses built to sit on the rounding boundaries (ties at .05, .15, .85, .95, values
exactly on a tenth) and with NaN and infinities in them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim import metrics

pytestmark = pytest.mark.unit


def _paper_by_definition(t, z):
    zr = np.round(z, 1)
    i1, i9 = np.nonzero(np.isclose(zr, 0.1))[0], np.nonzero(np.isclose(zr, 0.9))[0]
    return None if i1.size == 0 or i9.size == 0 else float(t[i9[-1]] - t[i1[-1]])


def _first_by_definition(t, z, level):
    idx = np.nonzero(z >= level)[0]
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - z[i - 1]) / (z[i] - z[i - 1]) * (t[i] - t[i - 1]))


_edges = st.sampled_from([0.05, 0.15, 0.85, 0.95, 0.1, 0.9, 0.0, 1.0, 0.049999999999999996, 0.15000000000000002,
                          float("nan"), float("inf"), -float("inf"), 1.05, -0.05])
_values = st.lists(st.one_of(_edges, st.floats(-0.5, 1.5, allow_nan=False)), min_size=1, max_size=40)


@settings(max_examples=400, deadline=None, derandomize=True)
@given(_values, st.sampled_from([(0.0, 1.0), (0.0, -1.0), (0.3, 1.3), (-0.2, 0.7)]))
def test_rise_times_match_their_definitions(values, step):
    v0, r = step
    v = v0 + np.asarray(values) * (r - v0)  # the normalised response is `values` (up to rounding of the scaling)
    t = np.arange(len(v)) * 0.01
    z = metrics.normalized(v, v0, r)
    with np.errstate(invalid="ignore"):
        assert metrics.rise_time_paper(t, v, r, v0) == _paper_by_definition(t, z)
        a, b = _first_by_definition(t, z, 0.1), _first_by_definition(t, z, 0.9)
        got = metrics.rise_time_10_90(t, v, r, v0)
    want = None if a is None or b is None else b - a
    assert repr(got) == repr(want)  # (repr: NaN equals NaN)


def test_exact_tenths_and_ties():
    t = np.arange(8) * 0.1
    z = np.array([0.0, 0.05, 0.1, 0.15, 0.85, 0.9, 0.95, 1.0])  # round half to even: 0.05 -> 0.0, 0.15 -> 0.2
    assert metrics.rise_time_paper(t, z, 1.0, 0.0) == _paper_by_definition(t, z)
    assert metrics.rise_time_paper(t, np.array([0.0, 0.5, 1.0]), 1.0, 0.0) is None  # no sample at 0.1 or 0.9
