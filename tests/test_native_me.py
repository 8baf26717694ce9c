"""The native FMI 2.0 FMU as a Model Exchange FMU, and its directional derivatives.

References are independent of the generated code: the right-hand side and Jacobians below are
written out by hand from the paper's equations (symbolic.py's docstring), and the ME trajectories
are checked against scipy's solve_ivp on that hand-written right-hand side.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmu_plant import PlantParams
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS

P = PlantParams()
M, G, J = P.m, P.g, P.J
STATES = list(PLANT_OUTPUTS)
DERS = [f"der({n})" for n in STATES]
U2_STEP, T_STEP, T_END = 2e-5, 0.5, 2.0


def rhs(s, u):
    """The paper's planar quadrotor, written out by hand (not the generated code)."""
    x, y, phi, vx, vy, om = s
    u1, u2, fx, fy, tau = u
    return np.array([vx, vy, om, (-u1 * math.sin(phi) + fx) / M, -G + (u1 * math.cos(phi) + fy) / M, (u2 + tau) / J])


def jacobians(s, u):
    """d rhs / d state and d rhs / d inputs, by hand."""
    phi, u1 = s[2], u[0]
    A = np.zeros((6, 6))
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    A[3, 2] = -u1 * math.cos(phi) / M
    A[4, 2] = -u1 * math.sin(phi) / M
    B = np.zeros((6, 5))
    B[3, 0], B[3, 2] = -math.sin(phi) / M, 1.0 / M
    B[4, 0], B[4, 3] = math.cos(phi) / M, 1.0 / M
    B[5, 1] = B[5, 4] = 1.0 / J
    return A, B


def _inputs_at(t):
    return [M * G, U2_STEP if t >= T_STEP else 0.0, 0.0, 0.0, 0.0]


def reference(times):
    """solve_ivp (DOP853, rtol 1e-13) of hover + a moment step at T_STEP, in two pieces around the step."""
    out, s0 = [], np.zeros(6)
    for a, b in ((0.0, T_STEP), (T_STEP, T_END)):
        ts = [t for t in times if a <= t <= b]
        sol = solve_ivp(lambda t, s, a=a: rhs(s, _inputs_at(a)), (a, b), s0, method="DOP853", rtol=1e-13,
                        atol=1e-15, dense_output=True)
        out.append((ts, sol.sol))
        s0 = sol.y[:, -1]
    return lambda t: next(f(t) for ts, f in out if t in ts)


def _fmpy_input():
    """u1 = m g throughout, u2 steps at T_STEP (two rows at the same time: a discontinuity fmpy handles as an event)."""
    dt = np.dtype([("time", np.float64), ("u1", np.float64), ("u2", np.float64)])
    return np.array([(0.0, M * G, 0.0), (T_STEP, M * G, 0.0), (T_STEP, M * G, U2_STEP), (T_END, M * G, U2_STEP)],
                    dtype=dt)


def _simulate_me(fmu, solver, **kw):
    import fmpy

    return fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", solver=solver, stop_time=T_END, validate=False,
                             input=_fmpy_input(), output=STATES,
                             start_values={"m": M, "g": G, "J": J, "L": P.L}, **kw)


def _md(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


# ------------------------------------------------------------------- description
def test_both_interfaces_directional_derivatives_and_derivative_structure(native_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(native_fmu)) == []
    root = _md(native_fmu)
    for tag in ("ModelExchange", "CoSimulation"):
        assert root.find(tag).get("providesDirectionalDerivative") == "true"
        assert root.find(tag).get("modelIdentifier") == "PlanarQuadrotorNative"
    svs = list(root.find("ModelVariables"))
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    names = {i: n for n, i in index.items()}
    deps = {names[int(u.get("index"))]: {names[int(d)] for d in u.get("dependencies").split()}
            for u in root.find("ModelStructure/Derivatives")}
    # the nonzero pattern of the hand-written Jacobians at a generic point
    A, B = jacobians([0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [1.0, 0.1, 0.2, 0.3, 0.4])
    expected = {d: {STATES[j] for j in range(6) if A[i, j]} | {PLANT_INPUTS[j] for j in range(5) if B[i, j]}
                for i, d in enumerate(DERS)}
    assert deps == expected
    for i, d in enumerate(DERS):  # derivative= points at the state
        assert svs[index[d] - 1].find("Real").get("derivative") == str(index[STATES[i]])


# ------------------------------------------------------------- Model Exchange
def test_me_cvode_matches_solve_ivp_to_1e7_m(native_fmu):
    res = _simulate_me(native_fmu, "CVode", relative_tolerance=1e-10, output_interval=0.01)
    ref = reference(list(res["time"]))
    err = max(np.max(np.abs(np.array([res[n][k] for n in ("x", "y")]) - ref(t)[:2]))
              for k, t in enumerate(res["time"]) if t != T_STEP)
    assert abs(res["phi"][-1] - 0.5 * U2_STEP / J * (T_END - T_STEP) ** 2) < 1e-9  # the step did happen
    assert abs(res["x"][-1]) > 1e-3  # and tilted the thrust: x moved
    assert err < 1e-7, err


def test_me_euler_is_first_order(native_fmu):
    errors = []
    for h in (2e-3, 1e-3, 5e-4):
        res = _simulate_me(native_fmu, "Euler", step_size=h, output_interval=h)  # fmpy: one Euler step per interval
        exact = reference([T_END])(T_END)
        errors.append(max(abs(res[n][-1] - exact[i]) for i, n in enumerate(STATES)))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.8 < r < 2.2 for r in ratios), (errors, ratios)  # halve the step, the error halves


# ------------------------------------------------------- directional derivatives
def _model(fmu, kind="ModelExchange"):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model, FMU2Slave

    md = read_model_description(str(fmu))
    cls = FMU2Model if kind == "ModelExchange" else FMU2Slave
    inst = cls(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="PlanarQuadrotorNative",
               instanceName="dd")
    inst.instantiate()
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    return inst, {v.name: v.valueReference for v in md.modelVariables}


def _doubles(values):
    import ctypes

    return (ctypes.c_double * len(values))(*values)


def _set_states(inst, s):
    inst.setContinuousStates(_doubles(list(s)), len(s))


def _derivatives(inst, n=6):
    out = _doubles([0.0] * n)
    inst.getDerivatives(out, n)
    return np.array(out[:])


def _full_jacobian(inst, vr, unknowns, knowns):
    return np.array([inst.getDirectionalDerivative([vr[u] for u in unknowns], [vr[k]], [1.0])
                     for k in knowns]).T


def test_directional_derivatives_equal_the_analytic_jacobians(native_fmu):
    from fmu_plant.core import _generated

    rng = np.random.default_rng(16)
    inst, vr = _model(native_fmu)
    try:
        for _ in range(20):
            s = rng.uniform(-3, 3, 6)
            u = np.concatenate([rng.uniform(0, 5, 1), rng.uniform(-1, 1, 4)])
            _set_states(inst, s)
            inst.setReal([vr[n] for n in PLANT_INPUTS], list(u))
            A, B = jacobians(s, u)
            assert np.max(np.abs(_full_jacobian(inst, vr, DERS, STATES) - A)) <= 1e-12
            assert np.max(np.abs(_full_jacobian(inst, vr, DERS, PLANT_INPUTS) - B)) <= 1e-12
            # the generated Python Jacobians (fmu_plant.core) agree as well
            args = (*s, *u, P.m, P.g, P.L, P.J)
            assert np.max(np.abs(np.array(_generated.jac_state(*args)) - A)) <= 1e-12
            # outputs are the states: d x / d x = 1, d x / d u = 0
            assert np.array_equal(_full_jacobian(inst, vr, STATES, STATES), np.eye(6))
            assert not _full_jacobian(inst, vr, STATES, PLANT_INPUTS).any()
            # a combined seed is the matrix product
            seed = rng.normal(size=11)
            dd = inst.getDirectionalDerivative([vr[d] for d in DERS], [vr[k] for k in STATES + list(PLANT_INPUTS)],
                                               list(seed))
            assert np.max(np.abs(np.array(dd) - np.hstack([A, B]) @ seed)) <= 1e-12
            # and the derivatives themselves are the hand-written right-hand side
            assert np.max(np.abs(_derivatives(inst) - rhs(s, u))) <= 1e-12
    finally:
        inst.terminate()
        inst.freeInstance()


def test_directional_derivatives_equal_central_differences_of_the_cs_fmu(native_fmu):
    """The CS FMU's der(.) at a point set through x0.. and the inputs; central differences, step 1e-6."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(native_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(native_fmu)),
                     modelIdentifier="PlanarQuadrotorNative", instanceName="fd")
    inst.instantiate()
    rng = np.random.default_rng(3)

    def ders(s, u):
        inst.reset()
        inst.setupExperiment(startTime=0.0)
        inst.setReal([vr[n + "0"] for n in STATES], list(s))
        inst.enterInitializationMode()
        inst.exitInitializationMode()
        inst.setReal([vr[n] for n in PLANT_INPUTS], list(u))
        return np.array(inst.getReal([vr[d] for d in DERS]))

    try:
        for _ in range(5):
            s = rng.uniform(-3, 3, 6)
            u = np.concatenate([rng.uniform(0, 5, 1), rng.uniform(-1, 1, 4)])
            ders(s, u)
            exact = _full_jacobian(inst, vr, DERS, STATES + list(PLANT_INPUTS))  # CS directional derivatives
            fd, eps = np.zeros((6, 11)), 1e-6
            for k in range(11):
                sp, sm, up, um = s.copy(), s.copy(), u.copy(), u.copy()
                if k < 6:
                    sp[k] += eps
                    sm[k] -= eps
                else:
                    up[k - 6] += eps
                    um[k - 6] -= eps
                fd[:, k] = (ders(sp, up) - ders(sm, um)) / (2 * eps)
            assert np.max(np.abs(fd - exact)) < 1e-6, np.max(np.abs(fd - exact))
    finally:
        inst.freeInstance()


# -------------------------------------------------------------------- errors
def test_model_exchange_misuse_is_an_error_naming_the_problem(native_fmu):
    """ME calls refused with a message in the style of the CS functions; a failed instance stays failed."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Model, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md = read_model_description(str(native_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = FMU2Model(guid=md.guid, unzipDirectory=extract(str(native_fmu)), modelIdentifier="PlanarQuadrotorNative",
                     instanceName="log")
    got = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message: got.append(message.decode()))
    inst.instantiate(callbacks=cb)

    def init():
        inst.reset()
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
        inst.exitInitializationMode()

    def refused(call, *args, message):
        with pytest.raises(FMICallException):
            call(*args)
        assert message in got[-1], got[-1]

    try:
        init()
        refused(_set_states, inst, [0.0, float("nan"), 0, 0, 0, 0],
                message="fmi2SetContinuousStates: state y = nan is not finite; the states are unchanged")
        refused(_derivatives, inst, message="stays failed until fmi2Reset")
        init()
        import ctypes

        do_step = inst.dll.fmi2DoStep  # not offered by fmpy's ME class: call the binary's export
        do_step.argtypes, do_step.restype = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int], ctypes.c_int
        assert do_step(inst.component, 0.0, 1e-3, 0) == 3
        assert "fmi2DoStep: the instance was instantiated for Model Exchange" in got[-1]
        init()
        refused(_derivatives, inst, 5, message="has 6 continuous states, not 5")
        init()
        refused(inst.getDirectionalDerivative, [vr["u1"]], [vr["x"]], [1.0],
                message="value reference 6 (u1) is not a derivative or output of PlanarQuadrotorNative")
        init()
        refused(inst.getDirectionalDerivative, [vr["der(vx)"]], [vr["x0"]], [1.0],
                message="(x0) is not a state, input or physical parameter")
        init()
        refused(inst.setReal, [vr["der(x)"]], [1.0], message="derivative der(x) cannot be set (value 1.0 refused)")
        init()
        # reset recovers: at rest with the start thrust u1 = m g (hover), then free fall without thrust
        assert list(_derivatives(inst)) == pytest.approx([0.0] * 6, abs=1e-12)
        inst.setReal([vr["u1"]], [0.0])
        assert list(_derivatives(inst)) == [0.0, 0.0, 0.0, 0.0, -G, 0.0]
    finally:
        inst.freeInstance()


# ------------------------------------------------- the third linearisation (analysis)
def test_directional_linearisation_equals_the_other_two(native_fmu):
    from analysis.linearize import analytic_linearization, directional_linearization, fmu_linearization

    a, d = analytic_linearization(outputs="state"), directional_linearization(native_fmu, outputs="state")
    for X in "ABCD":
        assert np.max(np.abs(getattr(d, X) - getattr(a, X))) <= 1e-12, X
    assert d.B[4, 2] == -1.0 and d.B[4, 0] == pytest.approx(1 / M)  # d(vy')/dg = -1, d(vy')/du1 = 1/m
    f = fmu_linearization(native_fmu)  # the black box, paper outputs (x, y)
    d2 = directional_linearization(native_fmu)
    assert max(np.max(np.abs(getattr(d2, X) - getattr(f, X))) for X in "ABCD") < 1e-5
    s, u = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [2.0, 0.01]  # away from hover: A, B still exact
    A, B = jacobians(s, [*u, 0, 0, 0])
    away = directional_linearization(native_fmu, x0=s, u0=u, outputs="state")
    assert np.max(np.abs(away.A - A)) <= 1e-12 and np.max(np.abs(away.B[:, :2] - B[:, :2])) <= 1e-12


def test_directional_linearisation_refuses_an_fmu_without_them(plant_fmu):
    from analysis.errors import AnalysisError
    from analysis.linearize import directional_linearization

    with pytest.raises(AnalysisError, match="provides no directional derivatives"):
        directional_linearization(plant_fmu)
