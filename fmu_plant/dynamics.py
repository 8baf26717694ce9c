"""The plant's dynamics as one pure function, in python-control's signature.

``dynamics(t, x, u, params)`` is the single entry point every consumer uses (FMU,
linearisation, RL environment, reference tests). It wraps the code generated from
:mod:`fmu_plant.symbolic`; there is no second copy of the equations.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .core import _generated as gen
from .core.integrators import integrate
from .core.params import PlantParams

if TYPE_CHECKING:  # the annotations only
    import numpy as np

STATE_NAMES = gen.STATE_NAMES
INPUT_NAMES = gen.INPUT_NAMES  # u1, u2, wind_fx, wind_fy, torque_dist
PARAM_NAMES = gen.PARAM_NAMES
NX = len(STATE_NAMES)
NU = len(INPUT_NAMES)


def _params(params) -> PlantParams:
    if params is None:
        return PlantParams()
    return PlantParams.from_mapping(params)


# numpy is imported in the functions (a cached import), not here: importing the package ``fmu_plant``, which
# every command line does, then costs no numpy (``quadcosim --help`` / ``--version``, tests/test_cli_startup.py)
def _inputs(u) -> tuple:
    import numpy as np

    u = tuple(float(v) for v in np.ravel(u))
    if len(u) == 2:
        return u + (0.0, 0.0, 0.0)
    if len(u) != NU:
        raise ValueError(f"u: expected 2 (u1, u2) or {NU} {INPUT_NAMES} values, got {len(u)}")
    return u


def dynamics(t, x, u, params=None) -> np.ndarray:
    """dx/dt of the planar quadrotor.

    Args:
        t: time (s); the plant is time-invariant, ``t`` is accepted for the
           ``updfcn(t, x, u, params)`` convention of python-control.
        x: state [x, y, phi, vx, vy, omega]
        u: [u1, u2] or [u1, u2, wind_fx, wind_fy, torque_dist]
        params: :class:`PlantParams`, a mapping of its fields, or None (paper values)
    """
    import numpy as np

    p = _params(params)
    s = tuple(float(v) for v in np.ravel(x))
    if len(s) != NX:
        raise ValueError(f"x: expected {NX} states {STATE_NAMES}, got {len(s)}")
    return np.array(gen.rhs(*s, *_inputs(u), *p.as_tuple()), dtype=float)


def jacobians(x, u, params=None):
    """Analytic Jacobians (A, B_all, dfdp) at (x, u): B_all has all 5 input columns."""
    import numpy as np

    p = _params(params)
    args = (*(float(v) for v in np.ravel(x)), *_inputs(u), *p.as_tuple())
    return (
        np.array(gen.jac_state(*args), dtype=float),
        np.array(gen.jac_input(*args), dtype=float),
        np.array(gen.jac_param(*args), dtype=float),
    )


def step(x, u, params=None, dt=1e-3, max_substep=1e-3, method="rk4") -> np.ndarray:
    """Advance the state by ``dt`` with ``u`` held (the FMU's own integrator, called directly)."""
    import numpy as np

    p = _params(params)
    s = tuple(float(v) for v in np.ravel(x))
    return np.array(integrate(s, _inputs(u), p.as_tuple(), dt, max_substep, method))


def hover_input(params=None) -> np.ndarray:
    """Equilibrium input [u1, u2] = [m g, 0]."""
    import numpy as np

    return np.array([_params(params).hover_thrust, 0.0])


def nonlinear_system(params=None, name="planar_quadrotor"):
    """The plant as a python-control NonlinearIOSystem (inputs u1, u2, full-state output)."""
    import control as ct

    p = _params(params)

    def updfcn(t, x, u, prm):
        return dynamics(t, x, u, p if not prm else PlantParams.from_mapping({**p.as_dict(), **prm}))

    return ct.nlsys(
        updfcn,
        None,
        inputs=["u1", "u2"],
        states=list(STATE_NAMES),
        outputs=list(STATE_NAMES),
        name=name,
    )
