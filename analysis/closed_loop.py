"""The cascaded PD loop closed around the linear plant (python-control feedback).

The plant is the linear model (from the generated Jacobians or from the FMU) with two
output groups: its state and its state derivative (C = [I; A], D = [0; B]), so that the
PD law can use the acceleration ax = d vx / dt that d/dt phi_des needs. The controller
is a static gain matrix obtained by probing :class:`controllers.pd_law.PDLaw` itself
(its ``analytic`` phidot_des mode, with the acceleration supplied): no second copy of the
law. Three variants of phidot_des:

* ``"derivative"``: phidot_des = d/dt phi_des exactly, including the derivative of the
  setpoint (a step in x_des is an impulse in d x_des/dt: the continuous-time limit of the
  paper code's one-sample finite-difference kick, ERRATA item 5). The closed loop has the
  extra input ``x_des_dot``; the step response from x_des is that of
  T(s) = T_xdes(s) + s T_xdesdot(s).
* ``"analytic"``: d/dt phi_des for a constant setpoint (no kick), same poles.
* ``"zero"``: phidot_des = 0 (unstable with the paper's gains).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from controllers.pd_law import PAPER_GAINS, PDLaw
from fmu_plant.dynamics import STATE_NAMES

from .errors import AnalysisError
from .linearize import analytic_linearization
from .lti import clean_poly, stability

PHIDOT_VARIANTS = ("derivative", "analytic", "zero")
#: the paper's design specification
SPEC_MAX_OVERSHOOT = 16.0  # %
SPEC_MIN_WN = 5.0  # rad/s

#: signals the law reads, in PDLaw.__call__ order (ax supplied explicitly)
LAW_INPUTS = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega", "ax")


def _jacobian(fn, n, point=None, h=1.0):
    """Central-difference Jacobian of a function that must be affine (checked)."""
    p0 = np.zeros(n) if point is None else np.asarray(point, float)
    f0 = np.atleast_1d(np.asarray(fn(p0), float))
    J = np.zeros((f0.size, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        J[:, i] = (np.atleast_1d(fn(p0 + e)) - np.atleast_1d(fn(p0 - e))) / (2 * h)
    rng = np.random.default_rng(0)
    for _ in range(3):
        v = rng.normal(size=n) * 0.1
        if not np.allclose(np.atleast_1d(fn(p0 + v)), f0 + J @ v, rtol=1e-9, atol=1e-9):
            raise AnalysisError("the PD law is not affine in its inputs: no static linear gain exists")
    return f0, J


def law_gains(law: PDLaw):
    """(K, k_ref_dot, k_phidot): the law's linear gains.

    K (2 x 9) maps LAW_INPUTS to (du1, du2) with the analytic phidot_des; k_ref_dot is
    d u2 / d(d x_des/dt) for the exact derivative of phi_des; k_phidot (9,) is the part of
    d u2 / d LAW_INPUTS that comes through phidot_des (removed for phidot_des = 0).
    """
    probe = PDLaw(**law.gains(), m=law.m, g=law.g, sample_period=law.sample_period,
                  phidot_des="analytic", x_loop_sign=law.x_loop_sign)

    def u(v):
        probe.reset()
        return np.array(probe(*v))

    _, K = _jacobian(u, len(LAW_INPUTS))
    _, dphi = _jacobian(lambda v: probe.phi_des(*v), 3)  # (x_des, x, vx)
    _, dpd = _jacobian(lambda v: probe.phidot_des_analytic(*v), 2)  # (vx, ax)
    k_phidot = np.zeros(len(LAW_INPUTS))
    k_phidot[LAW_INPUTS.index("vx")] = probe.kd3 * dpd[0, 0]
    k_phidot[LAW_INPUTS.index("ax")] = probe.kd3 * dpd[0, 1]
    k_ref_dot = probe.kd3 * dphi[0, 0]  # phidot_des gets d/dt of the x_des term of phi_des
    return K, k_ref_dot, k_phidot


def plant_with_derivatives(model):
    """The linear plant (inputs u1, u2) with outputs [state, d state/dt]."""
    iu = [list(model.inputs).index(n) for n in ("u1", "u2")]
    A, B = model.A, model.B[:, iu]
    n = A.shape[0]
    C = np.vstack([np.eye(n), A])
    D = np.vstack([np.zeros((n, 2)), B])
    outs = list(STATE_NAMES) + [f"d{s}" for s in STATE_NAMES]
    return ct.ss(A, B, C, D, inputs=["u1", "u2"], outputs=outs, states=list(STATE_NAMES), name="plant")


def closed_loop(model=None, law: PDLaw | None = None, phidot="derivative"):
    """The linear closed loop: inputs (x_des, y_des, x_des_dot), outputs the state."""
    if phidot not in PHIDOT_VARIANTS:
        raise AnalysisError(f"phidot: expected one of {', '.join(PHIDOT_VARIANTS)}, got {phidot!r}")
    model = model or analytic_linearization()
    if law is None:
        law = PDLaw(**PAPER_GAINS, m=model.params.m, g=model.params.g)
    K, k_ref_dot, k_phidot = law_gains(law)
    if phidot == "zero":
        K = K.copy()
        K[1] -= k_phidot
    Kfull = np.zeros((2, len(LAW_INPUTS) + 1))
    Kfull[:, :-1] = K
    if phidot == "derivative":
        Kfull[1, -1] = k_ref_dot
    plant = plant_with_derivatives(model)
    # the law reads the state and dvx (ax) from the plant, and the setpoints
    cols = [plant.output_labels.index(n) for n in ("x", "y", "phi", "vx", "vy", "omega", "dvx")]
    Ky = np.zeros((2, plant.noutputs))
    Ky[:, cols] = Kfull[:, 2:9]
    Kr = Kfull[:, [0, 1, 9]]  # x_des, y_des, x_des_dot
    # u = Kr r + Ky y: positive feedback through the plant's direct feedthrough (ax depends on
    # u1 away from hover), solved by python-control's feedback (interconnect refuses such loops)
    inner = ct.feedback(plant, ct.ss([], [], [], Ky), sign=+1)
    cl = inner * ct.ss([], [], [], Kr)
    n = len(STATE_NAMES)
    return ct.ss(cl.A, cl.B, cl.C[:n], cl.D[:n], inputs=["x_des", "y_des", "x_des_dot"],
                 outputs=list(STATE_NAMES), states=list(STATE_NAMES), name=f"closed_loop_{phidot}")


def reference_system(cl, output, axis):
    """SISO state space from the setpoint of ``axis`` ('x' or 'y') to ``output``.

    For x it includes the setpoint-derivative path: with T2 = C (sI - A)^-1 b2 (no direct
    feedthrough), s T2 = C (sI - A)^-1 A b2 + C b2, so T_xdes + s T_xdesdot is the state
    space (A, b1 + A b2, C, d1 + C b2) of the same order (no pole-zero cancellation needed).
    """
    o = cl.output_labels.index(output)
    j = cl.input_labels.index(f"{axis}_des")
    A, C = cl.A, cl.C[o:o + 1]
    b, d = cl.B[:, j:j + 1], cl.D[o:o + 1, j:j + 1]
    if axis == "x":
        k = cl.input_labels.index("x_des_dot")
        b2, d2 = cl.B[:, k:k + 1], cl.D[o:o + 1, k:k + 1]
        if np.any(d2):
            raise AnalysisError("the setpoint derivative feeds through directly: s T is improper")
        b, d = b + A @ b2, d + C @ b2
    return ct.ss(A, b, C, d, inputs=[f"{axis}_des"], outputs=[output], name=f"{output}_from_{axis}_des")


def reference_tf(cl, output, axis):
    """:func:`reference_system` as a TransferFunction (coefficients cleaned of rounding noise)."""
    g = ct.ss2tf(reference_system(cl, output, axis))
    return ct.tf(clean_poly(g.num[0][0], 1e-10), clean_poly(g.den[0][0], 1e-14))


@dataclass
class ClosedLoopAnalysis:
    phidot: str
    x_loop_sign: str
    poles: np.ndarray
    wn: np.ndarray
    zeta: np.ndarray
    stability: object
    step_info: dict = field(default_factory=dict)  # axis -> python-control step_info dict
    T: dict = field(default_factory=dict)  # axis -> TransferFunction setpoint -> output

    @property
    def stable(self):
        return bool(self.stability.stable)

    def spec(self, max_overshoot=SPEC_MAX_OVERSHOOT, min_wn=SPEC_MIN_WN):
        """The paper's specification checked on every axis: {axis: (overshoot ok, wn ok)}.

        wn is checked on the closed-loop poles (all of them must have wn > min_wn)."""
        wn_ok = bool(self.stable and np.all(self.wn > min_wn))
        return {axis: {"overshoot": info["Overshoot"], "overshoot_ok": bool(self.stable and info["Overshoot"] < max_overshoot),
                       "wn_min": float(np.min(self.wn)), "wn_ok": wn_ok}
                for axis, info in self.step_info.items()}

    def meets_spec(self):
        if not (self.stable and self.step_info):
            return False
        return all(v["overshoot_ok"] and v["wn_ok"] for v in self.spec().values())


def analyse_closed_loop(model=None, law: PDLaw | None = None, phidot="derivative",
                        T_final=10.0) -> ClosedLoopAnalysis:
    """Poles, natural frequencies, damping ratios and (if stable) step_info for x and y."""
    cl = closed_loop(model, law, phidot)
    poles = cl.poles()
    wn, zeta, _ = ct.damp(cl, doprint=False)
    verdict = stability(cl.A)
    sign = law.x_loop_sign if law is not None else "corrected"
    res = ClosedLoopAnalysis(phidot, sign, poles, np.asarray(wn), np.asarray(zeta), verdict)
    if verdict.stable:
        for axis in ("x", "y"):
            res.T[axis] = reference_tf(cl, axis, axis)
            res.step_info[axis] = ct.step_info(reference_system(cl, axis, axis),
                                               T=np.linspace(0, T_final, 20001),
                                               SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
    return res
