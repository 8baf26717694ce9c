"""Cascaded PID: the paper's cascaded PD plus integral action on x and y, with anti-windup.

The law is the PD law (:class:`controllers.pd_law.PDLaw`, the same gains, the same
``phidot_des`` modes) evaluated with the position errors augmented by their integrals::

    u1      = m g + kp_y e_y + ki_y I_y - kd_y (vy - vy_des)
    phi_des = -(kp_x e_x + ki_x I_x) + kd_x (vx - vx_des)
    u2      = kp_phi (phi_des - phi) + kd_phi (phidot_des - omega)

with e = (x_des - x, y_des - y). This is implemented exactly by calling the PD law with the
setpoints shifted by ``ki I / kp`` (and by ``kd v_des / kp`` for the optional velocity
feed-forward), so the PD part is the project's one PD law.

Integration (forward Euler, the command at sample k uses I_k)::

    I_{k+1} = clip(I_k + T e_k, -i_max, i_max)

**Anti-windup by clamping (conditional integration)**: when motor limits are known
(``f_min``, ``f_max``, rotor span ``L``), the commanded (u1, u2) are mapped to the motor
thrusts F1 = u1/2 + u2/L, F2 = u1/2 - u2/L. The y integral is frozen at a sample when the
thrust is saturated in the direction its error pushes: e_y > 0 and the achieved u1 (clipped
thrusts) is below the command, or e_y < 0 and it is above. The x integral (whose growth with
e_x > 0 lowers phi_des and so u2) is frozen when e_x > 0 and the achieved u2 is above the
command, or e_x < 0 and below. ``i_max`` bounds each integral in any case, and with
``integral_radius`` an axis integrates only while its error is below that radius (conditional
integration: a large setpoint step does not wind the integral up).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .actuator import inputs_to_thrusts, thrusts_to_inputs
from .base import Block
from .pd_law import PDLaw

PID_INPUTS = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega")
FF_INPUTS = ("vx_des", "vy_des")


class PIDError(ValueError):
    """An invalid PID setting (the message names the setting and the value)."""


def _num(name, v, low=None):
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise PIDError(f"{name}: expected a number, got {v!r}") from None
    if not math.isfinite(f) or (low is not None and f < low):
        raise PIDError(f"{name}: must be finite{'' if low is None else f' and >= {low}'}, got {v!r}")
    return f


class CascadedPID(Block):
    """The cascaded PD law plus integral action on x and y (see the module docstring).

    Args:
        law: the PD part (gains kp1..kd3, model m and g, sample period, phidot_des mode)
        ki_x: integral gain of the x loop (rad/(m s)); ki_y: of the altitude loop (N/(m s))
        i_max_x, i_max_y: bounds of the integrals (m s); None for no bound
        motor_limits: (f_min, f_max, L) for the clamping anti-windup, or None (no saturation known)
        feed_forward: read ``vx_des, vy_des`` and damp the velocity error instead of the velocity
        outputs: names of the (u1, u2) outputs
        integral_radius: integrate an axis only while its error is below this (m), None for always
    """

    def __init__(self, law: PDLaw, ki_x: float = 0.0, ki_y: float = 0.0, i_max_x: float | None = None,
                 i_max_y: float | None = None, motor_limits: tuple[float, float, float] | None = None,
                 feed_forward: bool = False, name: str = "pid", outputs: Sequence[str] = ("u1", "u2"),
                 integral_radius: float | None = None):
        if law.x_loop_sign != "corrected":
            raise PIDError("x_loop_sign: the PID uses the corrected (stable) sign")
        if law.kp1 == 0.0 or law.kp2 == 0.0:
            raise PIDError("kp_x and kp_y must be non-zero (the integral enters through them)")
        self.law = law
        self.ki_x = _num("ki_x", ki_x)
        self.ki_y = _num("ki_y", ki_y)
        self.i_max_x = math.inf if i_max_x is None else _num("i_max_x", i_max_x, 0.0)
        self.i_max_y = math.inf if i_max_y is None else _num("i_max_y", i_max_y, 0.0)
        self.integral_radius = math.inf if integral_radius is None else _num("integral_radius", integral_radius, 0.0)
        if motor_limits is not None:
            f_min, f_max, L = (float(v) for v in motor_limits)
            if not (0.0 <= f_min < f_max and L > 0.0):
                raise PIDError(f"motor_limits: need 0 <= f_min < f_max and L > 0, got {motor_limits!r}")
            motor_limits = (f_min, f_max, L)
        self.motor_limits = motor_limits
        self.feed_forward = bool(feed_forward)
        self.name = name
        self.inputs = PID_INPUTS + (FF_INPUTS if self.feed_forward else ())
        if len(outputs) != 2:
            raise PIDError(f"outputs: expected 2 names (u1, u2), got {tuple(outputs)!r}")
        self.outputs = tuple(outputs)
        self.sample_period = law.sample_period
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        self.law.reset()
        self.ix = 0.0
        self.iy = 0.0
        self.frozen = 0  # samples at which at least one integral was frozen by the anti-windup

    def _achieved(self, u1, u2):
        f_min, f_max, L = self.motor_limits
        f1, f2 = inputs_to_thrusts(u1, u2, L)
        return thrusts_to_inputs(min(max(f1, f_min), f_max), min(max(f2, f_min), f_max), L)

    def step(self, t, u):
        x_des, y_des, x, y, phi, vx, vy, omega = u[:8]
        law = self.law
        xs = x_des + self.ki_x * self.ix / law.kp2
        ys = y_des + self.ki_y * self.iy / law.kp1
        if self.feed_forward:
            vx_des, vy_des = u[8], u[9]
            xs += law.kd2 * vx_des / law.kp2  # phi_des = ... + kd_x (vx - vx_des)
            ys += law.kd1 * vy_des / law.kp1  # u1 = ... - kd_y (vy - vy_des)
        u1, u2 = law(xs, ys, x, y, phi, vx, vy, omega)
        ex, ey = x_des - x, y_des - y
        hold_x = abs(ex) >= self.integral_radius
        hold_y = abs(ey) >= self.integral_radius
        if self.motor_limits is not None:
            a1, a2 = self._achieved(u1, u2)
            hold_y = hold_y or (ey > 0.0 and a1 < u1) or (ey < 0.0 and a1 > u1)
            hold_x = hold_x or (ex > 0.0 and a2 > u2) or (ex < 0.0 and a2 < u2)
        T = law.sample_period
        if not hold_x:
            self.ix = min(max(self.ix + T * ex, -self.i_max_x), self.i_max_x)
        if not hold_y:
            self.iy = min(max(self.iy + T * ey, -self.i_max_y), self.i_max_y)
        self.frozen += hold_x or hold_y
        return u1, u2
