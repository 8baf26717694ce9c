"""FMU-versus-linear comparison on recorded co-simulation signals.

The FMU responses come from co-simulation results (the master ran the scenario); the
linear responses are computed here from the *recorded* plant inputs of those results, so
both plants see exactly the same input samples. The master holds each input over a
communication step, so the linear model is discretised with a zero-order hold at the same
step: the FMU and the linear model then differ only by the neglected nonlinear terms (and
the FMU's RK4 error, O(h^4)).

Physics of the difference under a torque step u2 from hover (u1 = m g): phi = k t^2 with
k = u2 / (2 J) is exact in both models (phidd = u2 / J is linear), so the only error is
xdd = -g sin(phi) versus -g phi. With sin(phi) = phi - phi^3 / 6 + ..., integrating twice,
x_lin = -g k t^4 / 12 and x - x_lin = g k^3 t^8 / 336 + ..., i.e. the relative error
(x - x_lin) / x_lin = -phi(t)^2 / 28 at leading order (:func:`predicted_relative_x_error`);
the vertical motion ydd = g (cos(phi) - 1) = -g phi^2 / 2 gives y = -g k^2 t^6 / 60, which
the linear model (y = 0) misses entirely. The linear model is useless once phi is of order
one; phi passes pi at t = sqrt(2 pi J / u2) (0.0396 s for u2 = 1 N m).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .errors import ComparisonError
from .linearize import LinearModel


def uniform_step(t):
    """The constant step of a time grid, or ComparisonError."""
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 2:
        raise ComparisonError("time grid: need at least two samples")
    d = np.diff(t)
    if not np.allclose(d, d[0], rtol=1e-6, atol=1e-12):
        raise ComparisonError("time grid: the steps are not uniform (the zero-order hold needs one step)")
    return float(d[0])


def _deviations(model: LinearModel, t, inputs):
    n = np.size(t)
    U = np.zeros((len(model.inputs), n))
    for i, name in enumerate(model.inputs):
        if name in inputs:
            v = np.broadcast_to(np.asarray(inputs[name], float), (n,))
            U[i] = v - model.u0[i]
        elif name != "g":  # gravity defaults to its operating value
            raise ComparisonError(f"inputs: no signal {name!r} (has: {', '.join(inputs)})")
    return U


def linear_response(model: LinearModel, t, inputs, x0=None):
    """States of the linear model under the recorded ``inputs`` ({name: samples}).

    ``inputs[name][k]`` is held over [t_k, t_k+1) as in the co-simulation; the state at
    t_k is returned (the same sampling as a co-simulation result). Absolute values in and
    out (the operating point is subtracted and added back).
    """
    t = np.asarray(t, float)
    h = uniform_step(t)
    n = model.A.shape[0]
    sys = ct.ss(model.A, model.B, np.eye(n), np.zeros((n, len(model.inputs))))
    dsys = ct.c2d(sys, h, "zoh")
    X0 = np.zeros(n) if x0 is None else np.asarray(x0, float) - model.x0
    resp = ct.forced_response(dsys, T=np.arange(t.size) * h, U=_deviations(model, t, inputs), X0=X0)
    x = np.asarray(resp.outputs) + model.x0[:, None]
    return {name: x[i] for i, name in enumerate(model.states)}


def tf_response(tfs, output, t, inputs, u0=None):
    """Output of the transfer matrix ``tfs`` ({(output, input): tf}) for the given inputs
    (deviations from ``u0`` = {name: value}; zero-order hold at the grid step)."""
    t = np.asarray(t, float)
    h = uniform_step(t)
    T = np.arange(t.size) * h
    y = np.zeros(t.size)
    for (o, name), g in tfs.items():
        if o != output or name not in inputs or not np.any(g.num[0][0]):
            continue
        u = np.broadcast_to(np.asarray(inputs[name], float), t.shape) - (u0 or {}).get(name, 0.0)
        y += np.asarray(ct.forced_response(ct.c2d(g, h, "zoh"), T=T, U=u).outputs).ravel()
    return y


def predicted_relative_x_error(phi):
    """Leading-order (x - x_lin) / x_lin under a torque step from hover: -phi^2 / 28."""
    return -np.asarray(phi, float) ** 2 / 28.0


def pi_crossing_time(u2, J):
    """When phi = u2 t^2 / (2 J) reaches pi (s)."""
    return float(np.sqrt(2.0 * np.pi * J / u2))


def crossing_time(t, signal, level):
    """First time ``signal`` reaches ``level`` (linear interpolation), or None."""
    t, s = np.asarray(t, float), np.asarray(signal, float)
    above = (s - level) * np.sign(level if level else 1.0) >= 0
    idx = np.flatnonzero(above)
    if not idx.size:
        return None
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - s[k - 1]) * (t[k] - t[k - 1]) / (s[k] - s[k - 1]))


@dataclass(frozen=True)
class AmplitudeComparison:
    amplitude: float
    phi_max: float  # rad, the largest |phi| in the window
    rel_error_x: float  # max |x - x_lin| / max |x_lin|
    predicted: float  # phi_max^2 / 28 (valid while phi_max << 1)
    abs_error_y: float  # max |y - y_lin| (m)


def amplitude_error(model: LinearModel, amplitude, t, inputs, outputs) -> AmplitudeComparison:
    """How far the FMU (``outputs``: {state: samples}) is from the linear model under the
    same ``inputs``, and what the second-order theory predicts."""
    lin = linear_response(model, t, inputs, x0=[outputs[s][0] for s in model.states])
    x, xl = np.asarray(outputs["x"]), lin["x"]
    phi_max = float(np.max(np.abs(outputs["phi"])))
    return AmplitudeComparison(
        amplitude=float(amplitude),
        phi_max=phi_max,
        rel_error_x=float(np.max(np.abs(x - xl)) / max(np.max(np.abs(xl)), 1e-300)),
        predicted=phi_max**2 / 28.0,
        abs_error_y=float(np.max(np.abs(np.asarray(outputs["y"]) - lin["y"]))),
    )
