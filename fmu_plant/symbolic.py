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
