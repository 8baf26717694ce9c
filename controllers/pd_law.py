"""The paper's cascaded PD law as pure Python (standard library only).

This module is copied verbatim into the PD-controller FMU, so it must stay dependency
free. It is the single definition of the control law: the in-process block
:class:`controllers.pd.CascadedPD` and the controller FMU both call :class:`PDLaw`.

Three loops (ERRATA items 3-5, corrected):

* thrust from the altitude error:   u1 = m g + kp1 (y_des - y) - kd1 vy
* desired tilt from the x error:    phi_des = -kp2 (x_des - x) + kd2 vx   (corrected sign)
* moment from the attitude error:   u2 = kp3 (phi_des - phi) + kd3 (phidot_des - omega)

``phidot_des`` (the time derivative of ``phi_des``, not defined in the paper) is either

* ``"finite_difference"`` (default, as the paper's code): (phi_des - previous phi_des) /
  sample_period, the previous value starting at 0, so a setpoint step gives a one-sample
  derivative kick; or
* ``"analytic"``: d/dt of the phi_des expression from the measured velocity and the
  acceleration, phidot_des = kp2 vx + kd2 ax (for a constant x_des); the acceleration is
  the measured one when given, otherwise the model's ax = -u1 sin(phi) / m with the
  thrust just computed. No kick.

``x_loop_sign="printed"`` uses the sign printed in the paper's Eq. 17,
phi_des = +kp2 (x_des - x) - kd2 vx, which is unstable (kept so analysis can show it).
"""

import math

PHIDOT_DES_MODES = ("finite_difference", "analytic")
X_LOOP_SIGNS = ("corrected", "printed")

#: The paper's gains (ERRATA item 4): thrust (1), x -> tilt (2), attitude (3).
PAPER_GAINS = {"kp1": 7.0, "kd1": 1.42, "kp2": 2.5, "kd2": 0.56, "kp3": 0.04, "kd3": 0.008}

#: Defaults of the law's model constants and sample period. m and g are the plant's paper
#: values (fmu_plant.core.params.PAPER_VALUES, which this dependency-free module cannot
#: import inside the controller FMU; tests/test_controllers.py checks that they agree).
MODEL_DEFAULTS = {"m": 0.18, "g": 9.8, "sample_period": 1e-3}


class PDLawError(ValueError):
    """An invalid setting of the PD law (the message names the setting and the value)."""


def _finite(name, value, positive=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PDLawError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise PDLawError(f"{name}: must be finite, got {v!r}")
    if positive and v <= 0.0:
        raise PDLawError(f"{name}: must be > 0, got {v!r}")
    return v


class PDLaw:
    """The cascaded PD law with its gains, model constants and derivative memory.

    Args:
        kp1, kd1: altitude loop gains (N/m, N s/m)
        kp2, kd2: x -> desired tilt gains (rad/m, rad s/m)
        kp3, kd3: attitude loop gains (N m/rad, N m s/rad)
        m, g: the controller's model of mass and gravity (hover feed-forward m g)
        sample_period: seconds between calls (used by the finite difference)
        phidot_des: "finite_difference" or "analytic"
        x_loop_sign: "corrected" (default, stable) or "printed" (the paper's Eq. 17)
    """

    def __init__(self, kp1=PAPER_GAINS["kp1"], kd1=PAPER_GAINS["kd1"], kp2=PAPER_GAINS["kp2"],
                 kd2=PAPER_GAINS["kd2"], kp3=PAPER_GAINS["kp3"], kd3=PAPER_GAINS["kd3"],
                 m=MODEL_DEFAULTS["m"], g=MODEL_DEFAULTS["g"], sample_period=MODEL_DEFAULTS["sample_period"],
                 phidot_des="finite_difference", x_loop_sign="corrected"):
        self.kp1 = _finite("kp1", kp1)
        self.kd1 = _finite("kd1", kd1)
        self.kp2 = _finite("kp2", kp2)
        self.kd2 = _finite("kd2", kd2)
        self.kp3 = _finite("kp3", kp3)
        self.kd3 = _finite("kd3", kd3)
        self.m = _finite("m", m, positive=True)
        self.g = _finite("g", g)
        self.sample_period = _finite("sample_period", sample_period, positive=True)
        if phidot_des not in PHIDOT_DES_MODES:
            raise PDLawError(f"phidot_des: expected one of {', '.join(PHIDOT_DES_MODES)}, got {phidot_des!r}")
        if x_loop_sign not in X_LOOP_SIGNS:
            raise PDLawError(f"x_loop_sign: expected one of {', '.join(X_LOOP_SIGNS)}, got {x_loop_sign!r}")
        self.phidot_des_mode = phidot_des
        self.x_loop_sign = x_loop_sign
        # +1: phi_des = -kp2 (x_des - x) + kd2 vx ; -1: the printed (unstable) sign
        self._s = 1.0 if x_loop_sign == "corrected" else -1.0
        self._analytic = phidot_des == "analytic"
        self.reset()

    def reset(self):
        """Forget the previous phi_des (it starts at 0, as in the paper's code)."""
        self.prev_phi_des = 0.0

    def gains(self):
        return {"kp1": self.kp1, "kd1": self.kd1, "kp2": self.kp2, "kd2": self.kd2,
                "kp3": self.kp3, "kd3": self.kd3}

    def phi_des(self, x_des, x, vx):
        """Desired tilt from the x error (corrected sign unless ``x_loop_sign='printed'``)."""
        return self._s * (self.kd2 * vx - self.kp2 * (x_des - x))

    def phidot_des_analytic(self, vx, ax):
        """d/dt phi_des for a constant x_des: s (kp2 vx + kd2 ax)."""
        return self._s * (self.kp2 * vx + self.kd2 * ax)

    def __call__(self, x_des, y_des, x, y, phi, vx, vy, omega, ax=None):
        """One sample of the law; returns (u1, u2). Updates the derivative memory."""
        u1 = self.m * self.g + self.kp1 * (y_des - y) - self.kd1 * vy
        phi_des = self.phi_des(x_des, x, vx)
        if self._analytic:
            if ax is None:
                ax = -u1 * math.sin(phi) / self.m
            phidot_des = self.phidot_des_analytic(vx, ax)
        else:
            phidot_des = (phi_des - self.prev_phi_des) / self.sample_period
        self.prev_phi_des = phi_des
        u2 = self.kp3 * (phi_des - phi) + self.kd3 * (phidot_des - omega)
        return u1, u2
