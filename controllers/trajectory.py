"""Periodic setpoint trajectories: a circle and a figure eight (lemniscate of Gerono).

With tau = t - start (0 before ``start``: the reference waits at its first point) and
w = 2 pi / period:

* circle:      x = cx + a cos(w tau),  y = cy + a sin(w tau)        (counter-clockwise, from (cx + a, cy))
* lemniscate:  x = cx + a sin(w tau),  y = cy + (a / 2) sin(2 w tau)   (through the centre, both lobes)

``a`` is the ``size`` (radius, or half-width of the figure eight). The block writes
``x_des, y_des`` and, with ``feed_forward``, the reference velocity ``vx_des, vy_des`` (its
exact time derivative; zero before the start).
"""

from __future__ import annotations

import math

from .base import Block

SHAPES = ("circle", "lemniscate")


class Trajectory(Block):
    """A circle or lemniscate reference (see the module docstring)."""

    inputs = ()

    def __init__(self, shape: str, period: float, size: float, center=(0.0, 0.0), start: float = 0.0,
                 feed_forward: bool = False, name: str = "trajectory"):
        if shape not in SHAPES:
            raise ValueError(f"trajectory.type: expected one of {', '.join(SHAPES)}, got {shape!r}")
        for key, v in (("period", period), ("size", size)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"trajectory.{key}: must be a finite number > 0, got {v!r}")
        self.shape = shape
        self.period, self.size = float(period), float(size)
        self.cx, self.cy = float(center[0]), float(center[1])
        self.start = float(start)
        self.feed_forward = bool(feed_forward)
        self.name = name
        self.outputs = ("x_des", "y_des", "vx_des", "vy_des") if self.feed_forward else ("x_des", "y_des")
        self.w = 2.0 * math.pi / self.period

    def state(self, t: float) -> tuple[float, float, float, float]:
        """(x, y, vx, vy) of the reference at time t."""
        tau = t - self.start
        moving = tau > 0.0
        tau = max(tau, 0.0)
        a, w = self.size, self.w
        if self.shape == "circle":
            c, s = math.cos(w * tau), math.sin(w * tau)
            x, y, vx, vy = self.cx + a * c, self.cy + a * s, -a * w * s, a * w * c
        else:
            x = self.cx + a * math.sin(w * tau)
            y = self.cy + 0.5 * a * math.sin(2.0 * w * tau)
            vx, vy = a * w * math.cos(w * tau), a * w * math.cos(2.0 * w * tau)
        if not moving:
            vx = vy = 0.0
        return x, y, vx, vy

    def step(self, t, u):
        s = self.state(t)
        return s if self.feed_forward else s[:2]
