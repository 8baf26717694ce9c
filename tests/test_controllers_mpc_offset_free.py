"""A fair MPC: offset-free action (disturbance observer) and commands that never leave the motor limits."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.mpc import MPC
from fmu_plant.core.params import PlantParams

F_MAX, L = 1.764, PlantParams().L


def scenario(offset_free: bool, m=0.18 * 1.3, J=0.00025 * 0.7, goal=(0.5, 0.5), duration=6.0, wind=None):
    sc = {"name": "mpc_offset", "duration": duration, "initial_state": {"x": 0.0, "y": 0.0},
          "plant": {"params": {"m": m, "J": J}},
          "controller": {"type": "mpc", "model": {"m": 0.18, "g": 9.8, "J": 0.00025},
                         "motor_limits": {"f_max": F_MAX}, "offset_free": offset_free},
          "setpoint": {"x": goal[0], "y": goal[1]}, "output": {"record_interval": 0.001}}
    if wind is not None:
        sc["disturbances"] = [{"type": "gust", "signal": "wind_fx", "start": 0.0, "end": duration + 1.0,
                               "value": wind, "shape": "rect"}]
    return sc


def run(sc):
    from cosim.master import run_scenario

    return run_scenario(sc)


def thrusts(r):
    u1, u2 = np.asarray(r["u1"]), np.asarray(r["u2"])
    return 0.5 * u1 + u2 / L, 0.5 * u1 - u2 / L


@pytest.mark.parametrize("mass_scale", [0.7, 1.3])
def test_offset_free_removes_the_mass_offset(mass_scale):
    """A 30 % lighter or heavier quadrotor: the nominal-model MPC keeps an altitude offset, the
    offset-free one none (the disturbance observer supplies the thrust offset dm g)."""
    final = {}
    for of in (False, True):
        r = run(scenario(of, m=0.18 * mass_scale))
        err = np.hypot(r["x"] - 0.5, r["y"] - 0.5)
        final[of] = float(err[-1])
    assert final[False] > 0.01  # plain MPC: centimetres (dm g / stiffness)
    assert final[True] < 1e-3, final


def test_offset_free_removes_a_constant_wind_offset():
    r = run(scenario(True, m=0.18, J=0.00025, wind=0.1))
    assert abs(r["x"][-1] - 0.5) < 1e-3 and abs(r["y"][-1] - 0.5) < 1e-3
    r0 = run(scenario(False, m=0.18, J=0.00025, wind=0.1))
    assert abs(r0["x"][-1] - 0.5) > 5e-3


@pytest.mark.parametrize("of", [False, True])
def test_commands_never_exceed_the_motor_limits(of):
    """An aggressive step that saturates the motors: every command's thrusts F = u1/2 +- u2/L,
    recomputed from the outputs, lie in [0, f_max] (OSQP alone overshot them by its tolerance)."""
    r = run(scenario(of, goal=(1.5, 1.5), duration=3.0))
    f1, f2 = thrusts(r)
    assert f1.max() <= F_MAX and f2.max() <= F_MAX
    assert f1.min() >= 0.0 and f2.min() >= 0.0
    assert max(f1.max(), f2.max()) > F_MAX - 1e-3  # the limit was reached


def test_clipping_of_a_qp_answer_outside_the_limits():
    mpc = MPC(motor_limits=(0.0, F_MAX))
    u1, u2 = mpc._within_limits(2 * F_MAX + 0.01, 0.0005)
    f1, f2 = 0.5 * u1 + u2 / L, 0.5 * u1 - u2 / L
    assert f1 <= F_MAX and f2 <= F_MAX and f1 > F_MAX - 1e-12
    u1, u2 = mpc._within_limits(0.001, 0.0005)  # F2 would be negative
    f1, f2 = 0.5 * u1 + u2 / L, 0.5 * u1 - u2 / L
    assert f2 >= 0.0 and f1 >= 0.0
    assert MPC()._within_limits(5.0, 0.1) == (5.0, 0.1)  # no limits: unchanged


def test_steady_state_holds_the_disturbance():
    """(phi_ss, du_ss) make (0, 0, phi_ss, 0, 0, 0) an equilibrium of the disturbed model."""
    mpc = MPC()
    d = np.array([0.3, -0.8])
    phi, du = mpc.steady_state(d)
    z = np.zeros(6)
    z[2] = phi
    nxt = mpc.Ad @ z + mpc.Bd @ du + mpc.Ed @ d
    assert np.allclose(nxt, z, atol=1e-12)
    assert du[0] == pytest.approx(0.18 * 0.8, rel=1e-6)  # the thrust that cancels a_y = -0.8 m/s^2
