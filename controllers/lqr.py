"""Discrete-time LQR on the hover linearisation, with optional integral states.

The model is the plant's analytic hover linearisation (the generated Jacobians
:func:`fmu_plant.dynamics.jacobians` at phi = 0, u = (m g, 0); the same A, B as
:func:`analysis.linearize.analytic_linearization`), states (x, y, phi, vx, vy, omega),
inputs (u1, u2), discretised with a zero-order hold at the controller's sample period T
(:func:`discretize`, the matrix exponential of [[A, B], [0, 0]] T). The gain is
``control.dlqr(Ad, Bd, Q, R)`` and the law::

    z = (x - x_des, y - y_des, phi, vx - vx_des, vy - vy_des, omega [, I_x, I_y])
    (u1, u2) = (m g, 0) - K z

with vx_des = vy_des = 0 unless the velocity feed-forward is on. With integral states
(``integral=True``) the model is augmented with I_{k+1} = I_k + T (p_k - p_des) for p = x, y
(Q then has 8 diagonal entries), and the block integrates the same way (I_0 = 0, the command
at sample k uses I_k), optionally only while |error| < ``integral_radius`` (conditional
integration: a large step does not wind the integral up).

A continuous-time model (A, B) may be passed in instead of the analytic one, e.g. the plant FMU
linearised at hover by the co-simulation layer (:mod:`cosim.controller_model`, scenario key
``controller.model.linearization: fmu``); ``model_info`` then says where it came from (the block
keeps it as ``model_info``, the run's metadata as ``controller_model``). The hover feed-forward
(m g, 0) is always the block's ``params``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from fmu_plant.core.params import PlantParams
from fmu_plant.dynamics import hover_input, jacobians

from .base import Block

LQR_INPUTS = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega")
FF_INPUTS = ("vx_des", "vy_des")
#: default weights, tuned on the step to (1, 1) with motor limits (peak |phi| about 0.4-0.5 rad, 2 %
#: settling about 1.5 s): x, y, phi, vx, vy, omega [, I_x, I_y] and thrust, moment (R 2500 = 1 / (0.02 N m)^2)
DEFAULT_Q = (20.0, 30.0, 40.0, 3.0, 2.0, 0.04)
DEFAULT_Q_INTEGRAL = (4.0, 10.0)
DEFAULT_R = (1.0, 2500.0)


class LQRError(ValueError):
    """An invalid LQR setting (the message names the setting and the value)."""


def hover_model(params: PlantParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the hover linearisation: 6 states, inputs (u1, u2)."""
    p = params if params is not None else PlantParams()
    u0 = hover_input(p)
    A, B_all, _ = jacobians(np.zeros(6), [u0[0], u0[1], 0.0, 0.0, 0.0], p)
    return A, B_all[:, :2].copy()


def model_description(params: PlantParams, A, B, info: Mapping | None) -> dict:
    """``info`` as a dict, or what the model is when none is given: analytic (no A, B) or given."""
    if info is not None:
        return dict(info)
    if A is None or B is None:
        return {"linearization": "analytic", "source": "fmu_plant.dynamics.jacobians", "params": params.as_dict()}
    return {"linearization": "given"}


#: designs computed once per process (a benchmark builds the same controller for every episode): key -> value
_DESIGNS: dict = {}


def array_key(a) -> tuple:
    """A hashable key of an array's exact values (shape, dtype and bytes)."""
    a = np.ascontiguousarray(a, float)
    return a.shape, a.tobytes()


def designed_once(key: tuple, compute):
    """``compute()`` once per process for ``key`` (the exact inputs of a deterministic design: the same doubles
    as a new computation); later calls get the same value (callers copy what they may change)."""
    got = _DESIGNS.get(key)
    if got is None:
        if len(_DESIGNS) >= 256:  # (bounded: a sweep over weights makes ever new designs)
            _DESIGNS.clear()
        got = _DESIGNS[key] = compute()
    return got


def discretize(A, B, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (Ad, Bd) at the sample period T."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    import scipy.linalg  # (here: importing a controller module costs no scipy; start-up, docs/decisions.md)

    E = scipy.linalg.expm(M * T)
    return E[:n, :n], E[:n, n:]


def augment_integral(Ad, Bd, T: float):
    """(Ad, Bd) with the integral states I_x, I_y appended: I_{k+1} = I_k + T (x_k, y_k)."""
    n, m = Bd.shape
    Aa = np.zeros((n + 2, n + 2))
    Aa[:n, :n] = Ad
    Aa[n, 0] = T
    Aa[n + 1, 1] = T
    Aa[n:, n:] = np.eye(2)
    Ba = np.zeros((n + 2, m))
    Ba[:n] = Bd
    return Aa, Ba


def _weights(name, values, n):
    v = np.asarray(values, float).ravel()
    if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise LQRError(f"{name}: expected {n} finite values >= 0, got {values!r}")
    return v


def lqr_design(params: PlantParams | None, T: float, Q=None, R=None, integral: bool = False,
               A=None, B=None):
    """(K, Ad, Bd, Qm, Rm) of the discrete LQR at the sample period T (``control.dlqr``)."""
    import control

    if A is None or B is None:
        A, B = hover_model(params)
    Ad, Bd = (a.copy() for a in designed_once(("zoh", array_key(A), array_key(B), float(T)),
                                               lambda: discretize(A, B, T)))
    if integral:
        Ad, Bd = augment_integral(Ad, Bd, T)
    n = Ad.shape[0]
    if Q is None:
        Q = DEFAULT_Q + (DEFAULT_Q_INTEGRAL if integral else ())
    Qm = np.diag(_weights("Q", Q, n))
    Rv = _weights("R", DEFAULT_R if R is None else R, 2)
    if np.any(Rv <= 0):
        raise LQRError(f"R: must be > 0, got {R!r}")
    Rm = np.diag(Rv)
    K = designed_once(("dlqr", array_key(Ad), array_key(Bd), array_key(Qm), array_key(Rm)),
                      lambda: np.asarray(control.dlqr(Ad, Bd, Qm, Rm)[0], float))
    return K.copy(), Ad, Bd, Qm, Rm


class LQR(Block):
    """``(u1, u2) = (m g, 0) - K z`` at the sample period (see the module docstring).

    Args:
        params: the controller's model of the plant (m, g, J; the nominal plant by default)
        sample_period: T (s), also the discretisation step of the design
        Q: diagonal state weights (6, or 8 with ``integral``); R: diagonal input weights (2)
        integral: add the integral states of the x and y errors
        feed_forward: read ``vx_des, vy_des`` (the reference's velocity)
        A, B: a continuous-time hover model to design on instead of the analytic one
        integral_radius: integrate an axis only while its error is below this (m; conditional
            integration against the windup of a large step), None for always
        model_info: where a given (A, B) came from (kept as ``model_info``)
    """

    def __init__(self, params: PlantParams | None = None, sample_period: float = 1e-3, Q=None, R=None,
                 integral: bool = False, feed_forward: bool = False, name: str = "lqr",
                 outputs: Sequence[str] = ("u1", "u2"), A=None, B=None, integral_radius: float | None = None,
                 model_info: Mapping | None = None):
        if not (isinstance(sample_period, (int, float)) and math.isfinite(sample_period) and sample_period > 0):
            raise LQRError(f"sample_period: must be a number > 0 s, got {sample_period!r}")
        self.params = params if params is not None else PlantParams()
        self.sample_period = float(sample_period)
        self.integral = bool(integral)
        self.integral_radius = math.inf if integral_radius is None else float(integral_radius)
        self.K, self.Ad, self.Bd, self.Q, self.R = lqr_design(self.params, self.sample_period, Q, R,
                                                              self.integral, A, B)
        self._k = [list(map(float, row)) for row in self.K]
        self.model_info = model_description(self.params, A, B, model_info)
        self.u_hover = (float(self.params.hover_thrust), 0.0)
        self.feed_forward = bool(feed_forward)
        self.name = name
        self.inputs = LQR_INPUTS + (FF_INPUTS if self.feed_forward else ())
        self.outputs = tuple(outputs)
        self.reset()

    def closed_loop_eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.Ad - self.Bd @ self.K)

    def reset(self, t0: float = 0.0) -> None:
        self.ix = 0.0
        self.iy = 0.0

    def step(self, t, u):
        x_des, y_des, x, y, phi, vx, vy, omega = u[:8]
        vxd, vyd = (u[8], u[9]) if self.feed_forward else (0.0, 0.0)
        ex, ey = x - x_des, y - y_des
        z = [ex, ey, phi, vx - vxd, vy - vyd, omega]
        if self.integral:
            z += [self.ix, self.iy]
            if abs(ex) < self.integral_radius:
                self.ix += self.sample_period * ex
            if abs(ey) < self.integral_radius:
                self.iy += self.sample_period * ey
        k1, k2 = self._k
        # the sums left to right from 0.0, written out (Python 3.12's sum() of floats compensates; the compiled
        # loop's twin, cosim/native/fixed_step_loop.c qc_lqr, adds the same way: the same doubles on every Python)
        s1 = s2 = 0.0
        for a, b, c in zip(k1, k2, z):
            s1 += a * c
            s2 += b * c
        return self.u_hover[0] - s1, self.u_hover[1] - s2
