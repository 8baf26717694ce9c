"""The one definition of the planar quadrotor's equations of motion.

Everything else is generated from here by :mod:`fmu_plant.codegen`: the pure-Python
right-hand side used by the FMU, the dynamics function and the RL environment, its
Jacobians (analytic linearisation) and the C code of the native FMU.

State  X = [x, y, phi, vx, vy, omega]          (m, m, rad, m/s, m/s, rad/s)
Inputs U = [u1, u2, wind_fx, wind_fy, torque_dist]  (N, N m, N, N, N m)
Params P = [m, g, L, J]                          (kg, m/s2, m, kg m2)

    xdd   = (-u1 sin(phi) + wind_fx) / m
    ydd   = -g + (u1 cos(phi) + wind_fy) / m
    phidd = (u2 + torque_dist) / J

(paper Eqs. 3-5 plus external disturbance inputs; phi is not wrapped).
"""

import sympy as sp

STATE_NAMES = ("x", "y", "phi", "vx", "vy", "omega")
INPUT_NAMES = ("u1", "u2", "wind_fx", "wind_fy", "torque_dist")
PARAM_NAMES = ("m", "g", "L", "J")
#: the unit of every state, input and parameter (FMI unit names, as the modelDescriptions carry them)
UNITS = {
    "x": "m", "y": "m", "phi": "rad", "vx": "m/s", "vy": "m/s", "omega": "rad/s",
    "u1": "N", "u2": "N.m", "wind_fx": "N", "wind_fy": "N", "torque_dist": "N.m",
    "m": "kg", "g": "m/s2", "L": "m", "J": "kg.m2",
}
#: the description of every state and input (the parameters': fmu_plant/core/params.py, beside their checks)
SIGNAL_DESCRIPTIONS = {
    "x": "Horizontal position",
    "y": "Vertical position (altitude)",
    "phi": "Roll angle (positive counter-clockwise; not wrapped)",
    "vx": "Horizontal velocity",
    "vy": "Vertical velocity",
    "omega": "Angular rate dphi/dt",
    "u1": "Total thrust F1 + F2",
    "u2": "Moment (L/2)(F1 - F2)",
    "wind_fx": "External horizontal force (wind)",
    "wind_fy": "External vertical force (wind)",
    "torque_dist": "External disturbance torque",
}


def symbols():
    """Return (state, inputs, params) as tuples of sympy symbols."""
    state = sp.symbols(STATE_NAMES, real=True)
    inputs = sp.symbols(INPUT_NAMES, real=True)
    params = sp.symbols(PARAM_NAMES, positive=True)
    return state, inputs, params


def equations():
    """Return (state, inputs, params, rhs) with rhs a sympy Matrix dX/dt."""
    state, inputs, params = symbols()
    x, y, phi, vx, vy, omega = state
    u1, u2, fx, fy, tau = inputs
    m, g, L, J = params
    rhs = sp.Matrix(
        [
            vx,
            vy,
            omega,
            (-u1 * sp.sin(phi) + fx) / m,
            -g + (u1 * sp.cos(phi) + fy) / m,
            (u2 + tau) / J,
        ]
    )
    return state, inputs, params, rhs


def jacobians():
    """Return (A, B, G): d rhs / d state, d rhs / d inputs, d rhs / d params (sympy)."""
    state, inputs, params, rhs = equations()
    return rhs.jacobian(state), rhs.jacobian(inputs), rhs.jacobian(params)
