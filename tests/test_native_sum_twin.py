"""The C twin of :class:`controllers.sources.Sum` (several disturbance sources on one plant input: a steady wind plus
a 1 - cos gust on ``wind_fx``), which lets the robustness study's runs use the compiled loop.

The reference is the Python block itself: the twin stepped alone (qc_twin_step) on random sums of Constant, Step
and Gust parts (magnitudes from 1e-12 to 1e12, so the order of the additions shows; event edges; nan times) against
``Sum.value`` bit for bit; whole runs of the hover-under-wind scenario (nominal and a perturbed robustness sample)
compiled against the master's Python loop, every signal bit for bit.
"""

from __future__ import annotations

import ctypes
import math
import os

import numpy as np
import pytest
import yaml

from controllers.sources import Constant, Gust, Sine, Step, Sum
from cosim import native_loop, native_twins
from cosim.scenario import load_scenario
from tests.test_controllers_benchmark_twins import _assert_same, _both

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _twin(block):
    """step(t) -> the output of the C twin of ``block`` stepped alone."""
    lib, why = native_loop.library()
    if lib is None:
        pytest.skip(why)
    kind = native_twins.twin(block)
    assert kind == "sum"
    code, par, istate, dstate = native_twins.twin_values(block, kind)
    par, istate, dstate = np.array(par, float), np.array(istate, dtype=np.dtype(ctypes.c_long)), np.array(dstate)
    ins, outs = np.zeros(1), np.zeros(1)
    comp = native_loop._Component(code, None, None, None, None, None, None, 0, None, None, 1, 1, 1e-3, None,
                                  ins.ctypes.data, outs.ctypes.data, 0.0, par.ctypes.data, len(par),
                                  istate.ctypes.data, 0, dstate.ctypes.data)
    keep = (par, istate, dstate, ins, outs)

    def step(t):
        assert keep and lib.qc_twin_step(ctypes.byref(comp), t) == 0
        return float(outs[0])

    return step


def _bits(v: float) -> bytes:
    return np.float64(v).tobytes()


def _random_part(rng):
    v = float(rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-12, 12)) if rng.random() > 0.05 else 0.0
    start = float(rng.integers(0, 3000)) * 1e-3
    kind = rng.integers(0, 4)
    if kind == 0:
        return Constant("wind_fx", v)
    if kind == 1:
        return Step("wind_fx", start, v, before=float(rng.normal()) * 10.0 ** rng.uniform(-6, 6))
    return Gust("wind_fx", start, start + float(rng.integers(1, 1500)) * 1e-3, v,
                shape="rect" if kind == 2 else "one_minus_cosine")


def test_the_sum_twin_equals_the_block_bit_for_bit_on_random_sums():
    rng = np.random.default_rng(20261222)
    times = [n * 1e-3 for n in range(0, 4501, 3)] + [math.nan, -1.0]
    for _ in range(60):
        parts = [_random_part(rng) for _ in range(int(rng.integers(2, 7)))]
        block = Sum("wind_fx", parts)
        step = _twin(block)
        edges = [e - d for p in parts for e in (getattr(p, "start", 0.0), getattr(p, "end", 0.0),
                                                 getattr(p, "time", 0.0)) for d in (0.0, 1e-10, 2e-9)]
        for t in times + edges:
            assert _bits(step(t)) == _bits(block.value(t)), (t, parts)


def test_the_sum_adds_left_to_right_from_zero_in_python_and_in_c():
    """1e16 + 1 rounds to 1e16, so the sum is 0.0 (a compensated sum, Python 3.12's sum(), would give 1.0); and
    0.0 + -0.0 is 0.0."""
    block = Sum("wind_fx", [Constant("wind_fx", 1e16), Constant("wind_fx", 1.0), Constant("wind_fx", -1e16)])
    assert block.value(0.0) == 0.0 and _twin(block)(0.0) == 0.0
    neg = Sum("wind_fx", [Constant("wind_fx", -0.0), Constant("wind_fx", -0.0)])
    assert _bits(neg.value(0.0)) == _bits(0.0) == _bits(_twin(neg)(0.0))


def test_a_sum_with_a_part_without_a_twin_has_none():
    assert native_twins.twin(Sum("wind_fx", [Constant("wind_fx", 0.1), Sine("wind_fx", 0.1, 2.0)])) is None
    assert native_twins.twin(Sum("wind_fx", [Constant("wind_fx", 0.1), Gust("wind_fx", 1.0, 2.0, 0.3)])) == "sum"


@pytest.mark.e2e
@pytest.mark.parametrize("sample", [None, (1.27, 0.74, 0.37)])
def test_the_wind_gust_hover_runs_compiled_and_bit_identical_to_the_python_loop(sample):
    """The robustness study's scenario (scenarios/sweeps/robustness.yaml's base and settings): nominal, and one
    sample (mass and inertia relative to nominal, the x gust's amplitude)."""
    with open(os.path.join(ROOT, "scenarios", "wind_gust_hover.yaml")) as f:
        doc = yaml.safe_load(f)
    doc["plant"]["fmu"] = "native"
    doc["controller"]["model"] = {"m": 0.18, "g": 9.8}
    if sample is not None:
        doc["plant"]["params"] = {"m": 0.18 * sample[0], "J": 0.00025 * sample[1]}
        doc["disturbances"][1]["value"] = sample[2]
    (ea, fast), (eb, slow) = _both(load_scenario(doc))  # (the controller benchmark's comparison)
    assert ea is None and eb is None
    assert fast.metadata["loop"] == "compiled", fast.metadata.get("loop_reason")
    assert slow.metadata["loop"] == "python"
    assert "wind_fx" in fast.names
    _assert_same(fast, slow)
    wind = np.asarray(fast["wind_fx"])
    assert wind.max() > 0.02 and wind[0] == 0.02  # the steady wind and the gust on top of it
