"""Actuator limits: per-motor thrust saturation, outside the plant's dynamics."""

from __future__ import annotations

import math

from .base import Block


def inputs_to_thrusts(u1, u2, L):
    """Motor thrusts (F1, F2) = (u1/2 + u2/L, u1/2 - u2/L), the inverse of :func:`thrusts_to_inputs`
    (works on floats and numpy arrays)."""
    half = 0.5 * u1
    d = u2 / L
    return half + d, half - d


def thrusts_to_inputs(f1, f2, L):
    """(u1, u2) = (F1 + F2, (L/2)(F1 - F2))."""
    return f1 + f2, 0.5 * L * (f1 - f2)


class MotorLimits(Block):
    """Map commanded (u1, u2) to motor thrusts, clip them to [f_min, f_max], map back.

    F1 = u1/2 + u2/L, F2 = u1/2 - u2/L (from u1 = F1 + F2, u2 = L/2 (F1 - F2)); each is
    clipped to [f_min, f_max]; the outputs are the achieved u1, u2 and F1, F2.

    Args:
        L: rotor span (m), the plant's L
        f_max: largest thrust of one motor (N)
        f_min: smallest thrust of one motor (N), default 0 (rotors cannot push down)
        inputs: names of the commanded (u1, u2)
        sample_period: None (every communication step) or the controller's period
    """

    outputs = ("u1", "u2", "F1", "F2")

    def __init__(self, L: float, f_max: float, f_min: float = 0.0, name: str = "motors",
                 inputs=("u1_cmd", "u2_cmd"), sample_period: float | None = None):
        for key, v in (("L", L), ("f_max", f_max), ("f_min", f_min)):
            if not math.isfinite(v):
                raise ValueError(f"{name}.{key}: must be finite, got {v!r}")
        if L <= 0.0:
            raise ValueError(f"{name}.L: must be > 0 m, got {L!r}")
        if not 0.0 <= f_min < f_max:
            raise ValueError(f"{name}: need 0 <= f_min < f_max, got f_min={f_min!r}, f_max={f_max!r}")
        self.name = name
        self.L = float(L)
        self.f_max = float(f_max)
        self.f_min = float(f_min)
        self.inputs = tuple(inputs)
        self.sample_period = sample_period

    def step(self, t, u):
        f1, f2 = inputs_to_thrusts(u[0], u[1], self.L)
        lo, hi = self.f_min, self.f_max
        f1 = min(max(f1, lo), hi)
        f2 = min(max(f2, lo), hi)
        return (*thrusts_to_inputs(f1, f2, self.L), f1, f2)
