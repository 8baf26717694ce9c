"""What makes the controller benchmark cheap without changing a bit of it: the C twins of the PID, the LQR and the
gust (cosim/native/fixed_step_loop.c, cosim/native_twins.py) and the Python blocks that sample every k >= 2 steps
(MPC, policies) run inside the compiled loop, the plant stepped in C between their samples.

The references are the Python blocks themselves: each twin is stepped alone on random inputs (saturated motors,
the integral radius crossed, non-finite values) against its block, every output and every state bit for bit (the
test that fails on any drift of the law in either language); whole runs against the master's Python loop.
"""

from __future__ import annotations

import ctypes
import math
import os

import numpy as np
import pytest

from controllers.lqr import LQR
from controllers.pd_law import PDLaw
from controllers.pid import CascadedPID
from controllers.sources import Gust
from cosim import native_loop, native_twins
from cosim.master import Master, Unit, run_scenario
from fmikit.errors import SimulationError

VOLATILE = {"wall_time_s", "loop", "loop_reason", "started_utc"}
TIMING_SIGNALS = ("mpc_solve_time", "mpc_solve_cpu_time")  # wall and CPU times: differ on every run


def _lib():
    lib, why = native_loop.library()
    if lib is None:
        pytest.skip(why)
    return lib


def _twin(block, n_in):
    """(step(t, u) -> outputs, state()) of the C twin of ``block`` stepped alone (qc_twin_step)."""
    kind = native_twins.twin(block)
    code, par, istate, dstate = native_twins.twin_values(block, kind)
    par, istate, dstate = np.array(par, float), np.array(istate, dtype=np.dtype(ctypes.c_long)), np.array(dstate)
    ins, outs = np.zeros(max(1, n_in)), np.zeros(len(block.outputs))
    ptr = lambda a: a.ctypes.data  # noqa: E731
    comp = native_loop._Component(code, None, None, None, None, None, None, n_in, None, None, len(outs), 1,
                                  float(block.sample_period or 1e-3), None, ptr(ins), ptr(outs), 0.0, ptr(par),
                                  len(par), ptr(istate), 0, ptr(dstate))
    lib = _lib()

    keep = (par, istate, dstate, ins, outs)  # (the component points into them)

    def step(t, u):
        assert keep
        ins[:n_in] = u
        assert lib.qc_twin_step(ctypes.byref(comp), t) == 0
        return tuple(outs.tolist())

    return step, lambda: (int(istate[0]), tuple(dstate.tolist()))


def _inputs(rng, n, n_in):
    """Random (x_des, y_des, state[, vx_des, vy_des]) samples: near the goal (inside the integral radius) and far,
    large rates (saturated motors), exact zeros, and non-finite values in the last few samples."""
    u = rng.normal(0.0, 1.0, (n, n_in)) * rng.choice([1e-3, 0.05, 0.3, 3.0], (n, 1))
    u[rng.random(n) < 0.05] = 0.0
    u[-4:, rng.integers(0, n_in, 4)] = [np.nan, np.inf, -np.inf, np.nan]
    return u


def _compare(make, n_in, state_of, seed):
    """``make()`` a fresh block; its twin and it on 10 random sequences of 300 samples: outputs and state bit for
    bit."""
    rng = np.random.default_rng(seed)
    for _ in range(10):
        block = make()
        step, state = _twin(block, n_in(block))
        for k, u in enumerate(_inputs(rng, 300, n_in(block))):
            t = k * 1e-3
            want = block.step(t, u.tolist())
            got = step(t, u)
            assert _bits(got) == _bits(want), (k, u, got, want)
            frozen, dstate = state()
            b_frozen, b_dstate = state_of(block)
            assert frozen == b_frozen and _bits(dstate[:len(b_dstate)]) == _bits(b_dstate), k
    return block


def _bits(values):
    """The values' bits (a NaN as "nan": its sign bit is the hardware's choice, and a NaN stops any run)."""
    return ["nan" if math.isnan(v) else np.float64(v).tobytes() for v in values]


PID_CASES = {
    "paper, motor limits": dict(ki_x=0.6, ki_y=6.0, i_max_x=0.5, i_max_y=0.5, motor_limits=(0.0, 1.764, 0.086),
                                integral_radius=0.2),
    "no limits, no bounds": dict(ki_x=0.4, ki_y=3.0),
    "feed-forward, other gains": dict(ki_x=0.6, ki_y=6.0, motor_limits=(0.1, 1.5, 0.086), feed_forward=True,
                                      integral_radius=0.3, law={"kp1": 5.0, "kd2": 0.7, "sample_period": 0.004}),
}


def test_a_pid_with_the_analytic_phidot_has_no_twin():
    """math.sin(inf) raises where C's sin gives nan: that PID keeps its Python block."""
    assert native_twins.twin(CascadedPID(PDLaw(phidot_des="analytic"))) is None
    assert native_twins.twin(CascadedPID(PDLaw())) == "pid"


@pytest.mark.parametrize("case", PID_CASES)
def test_the_pid_twin_equals_the_block_on_random_inputs(case):
    kw = dict(PID_CASES[case])
    law = kw.pop("law", {})
    block = _compare(lambda: CascadedPID(PDLaw(**law), **kw), lambda b: len(b.inputs),
                     lambda b: (b.frozen, (b.ix, b.iy, b.law.prev_phi_des)), 11)
    # the anti-windup or the radius held an integral, when there is either
    assert (block.frozen > 0) == (block.motor_limits is not None or block.integral_radius < math.inf)


@pytest.mark.parametrize("integral, feed_forward", [(True, False), (False, False), (True, True)])
def test_the_lqr_twin_equals_the_block_on_random_inputs(integral, feed_forward):
    _compare(lambda: LQR(integral=integral, feed_forward=feed_forward, integral_radius=0.2 if integral else None),
             lambda b: len(b.inputs), lambda b: (0, (b.ix, b.iy)), 12)


def test_the_lqr_sums_left_to_right_on_every_python():
    """The block's products added in order from 0.0 (what the C twin does; sum() of floats compensates on 3.12+)."""
    block = LQR(integral=True)
    u = [0.3, -0.2, 1e8, -1e-8, 0.1, 1e8, -1e8, 3.0]
    z = [u[2] - u[0], u[3] - u[1], u[4], u[5], u[6], u[7], 0.0, 0.0]
    s = 0.0
    for a, b in zip(block._k[0], z):
        s += a * b
    assert block.step(0.0, u)[0] == block.u_hover[0] - s


@pytest.mark.parametrize("shape", Gust.SHAPES)
def test_the_gust_twin_equals_the_block_on_its_window_edges(shape):
    block = Gust("wind_fx", 1.0, 2.0, -0.27, shape=shape)
    step, _ = _twin(block, 0)
    times = [n * 1e-3 for n in range(0, 3001)] + [1.0 - 1e-9, 1.0 - 2e-9, 2.0 - 2e-9, 2.0 - 1e-10, math.nan]
    for t in times:
        assert _bits(step(t, [])) == _bits([block.value(t)]), t


# ------------------------------------------------------------------ whole runs: the compiled loop vs the Python loop
def _both(sc):
    """(compiled, Python) results of the scenario mapping ``sc`` (errors: their partial results)."""
    out = []
    for loop in ("auto", "python"):
        os.environ.pop(native_loop.LOOP_ENV, None)
        if loop == "python":
            os.environ[native_loop.LOOP_ENV] = "python"
        try:
            out.append((None, run_scenario(sc)))
        except SimulationError as e:
            out.append((e, e.result))
        finally:
            os.environ.pop(native_loop.LOOP_ENV, None)
    return out


def _assert_same(a, b):
    assert a.names == b.names
    assert a.time.tobytes() == b.time.tobytes()
    for name in a.names:
        if name not in TIMING_SIGNALS:
            assert a[name].tobytes() == b[name].tobytes(), name
    assert {k: v for k, v in a.metadata.items() if k not in VOLATILE} == \
        {k: v for k, v in b.metadata.items() if k not in VOLATILE}


@pytest.mark.e2e
@pytest.mark.parametrize("controller", ["PID", "LQR", "MPC", "PPO", "PPO-track"])
def test_benchmark_runs_are_compiled_and_bit_identical_to_the_python_loop(controller):
    from cosim.studies import controllers_benchmark as cb

    eps = cb.episodes(n=1)
    scs = [cb.random_scenarios(s, controller, eps)[0] for s in cb.RANDOM_SETS] + [cb.step_scenario(controller)]
    for sc in scs:
        (ea, fast), (eb, slow) = _both(sc)
        assert ea is None and eb is None
        assert fast.metadata["loop"] == "compiled", fast.metadata.get("loop_reason")
        assert slow.metadata["loop"] == "python"
        _assert_same(fast, slow)


class _Failing:
    """A sample-and-hold Python block that raises at its sample of ``t_fail`` (and reads the plant's x)."""

    inputs, outputs = ("x",), ("u2",)

    def __init__(self, t_fail, sample_period=0.02):
        self.name, self.sample_period, self.t_fail = "failing", sample_period, t_fail

    def reset(self, t0=0.0):
        self.calls = 0

    def step(self, t, u):
        self.calls += 1
        if t >= self.t_fail:
            raise ZeroDivisionError("the block's own failure")
        return (1e-4 * u[0],)


def _plant(native_fmu):
    from fmu_plant.plant_fmu import PlantFMU

    return PlantFMU(native_fmu, x0=[0.1, 1.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("exchange", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("where", ["before", "after"])
@pytest.mark.parametrize("record_every", [1, 7])
def test_a_python_block_in_the_compiled_loop_fails_as_in_the_python_loop(native_fmu, exchange, where, record_every):
    """A raising Python block before or after the plant: the same error (message, time) and partial result,
    Gauss-Seidel and Jacobi, whatever the recording interval."""
    from controllers.sources import Constant

    got = []
    for loop in ("auto", "python"):
        plant = _plant(native_fmu)
        try:
            block, u1 = _Failing(0.3), Constant("u1", 1.764)
            pu = Unit("plant", plant, True, tuple(plant.input_names), tuple(plant.output_names), 1, "plant")
            bu = Unit(block.name, block, False, block.inputs, block.outputs, 20, "block 'failing'")
            cu = Unit(u1.name, u1, False, (), ("u1",), 1, "block 'u1'")
            units = [cu, bu, pu] if where == "before" else [cu, pu, bu]
            m = Master.of_units(units, 1e-3, 1000, exchange=exchange, record_every=record_every, loop=loop)
            with pytest.raises(SimulationError) as e:
                m.run()
            got.append((e.value, block.calls))
        finally:
            plant.close()
    (ea, ca), (eb, cb_) = got
    assert ea.result.metadata["loop"] == "compiled" and eb.result.metadata["loop"] == "python"
    assert str(ea) == str(eb) and ea.time == eb.time and ca == cb_ == 16
    assert "the block's own failure" in str(ea)
    _assert_same(ea.result, eb.result)


@pytest.mark.parametrize("exchange", ["gauss-seidel", "jacobi"])
def test_python_blocks_of_different_periods_around_the_plant_run_compiled_bit_identical(native_fmu, exchange):
    from controllers.sources import Constant

    results = []
    for loop in ("auto", "python"):
        plant = _plant(native_fmu)
        try:
            a, b = _Failing(9.0, 0.005), _Failing(9.0, 0.003)
            b.name, b.outputs = "second", ("torque_dist",)
            units = [Unit("u1", Constant("u1", 1.8), False, (), ("u1",), 1, "block 'u1'"),
                     Unit(a.name, a, False, a.inputs, a.outputs, 5, "block 'failing'"),
                     Unit("plant", plant, True, tuple(plant.input_names), tuple(plant.output_names), 1, "plant"),
                     Unit(b.name, b, False, b.inputs, b.outputs, 3, "block 'second'")]
            m = Master.of_units(units, 1e-3, 997, exchange=exchange, record_every=4, loop=loop)
            results.append(m.run())
        finally:
            plant.close()
    fast, slow = results
    assert fast.metadata["loop"] == "compiled" and slow.metadata["loop"] == "python"
    _assert_same(fast, slow)


def test_a_python_block_of_every_step_keeps_the_python_loop_and_says_why(native_fmu):
    from controllers.sources import Constant

    plant = _plant(native_fmu)
    try:
        blk = _Failing(9.0, 1e-3)
        units = [Unit("u1", Constant("u1", 1.8), False, (), ("u1",), 1, "block 'u1'"),
                 Unit(blk.name, blk, False, blk.inputs, blk.outputs, 1, "block 'failing'"),
                 Unit("plant", plant, True, tuple(plant.input_names), tuple(plant.output_names), 1, "plant")]
        r = Master.of_units(units, 1e-3, 10).run()
    finally:
        plant.close()
    assert r.metadata["loop"] == "python"
    assert "nor a block sampling every 2 or more steps" in r.metadata["loop_reason"]
