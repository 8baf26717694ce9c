"""Fixed-step integrators over the generated right-hand side (pure Python, no numpy).

States, inputs and parameters are plain tuples:
state = (x, y, phi, vx, vy, omega), inputs = (u1, u2, wind_fx, wind_fy, torque_dist),
params = (m, g, L, J). Inputs are held constant over the step (zero-order hold).
"""

import math

from ._generated import rhs
from fmikit.errors import PlantParameterError

INTEGRATORS = ("rk4", "euler")

#: Most sub-steps one communication step may take; a step that needs more is refused (a
#: tiny ``max_substep`` or a huge step would otherwise spin for hours in the pythonfmu FMU).
#: The native FMU uses the same number: ``QC_MAX_SUBSTEPS`` in the generated
#: ``fmu_plant/native/plant_generated.h`` is written from this constant by fmu_plant/codegen.py.
MAX_SUBSTEPS = 1_000_000


def euler_step(s, u, p, h):
    d = rhs(*s, *u, *p)
    return tuple(si + h * di for si, di in zip(s, d))


def rk4_step(s, u, p, h):
    k1 = rhs(*s, *u, *p)
    h2 = 0.5 * h
    k2 = rhs(*[si + h2 * ki for si, ki in zip(s, k1)], *u, *p)
    k3 = rhs(*[si + h2 * ki for si, ki in zip(s, k2)], *u, *p)
    k4 = rhs(*[si + h * ki for si, ki in zip(s, k3)], *u, *p)
    h6 = h / 6.0
    return tuple(
        si + h6 * (a + 2.0 * b + 2.0 * c + d) for si, a, b, c, d in zip(s, k1, k2, k3, k4)
    )


_STEPPERS = {"rk4": rk4_step, "euler": euler_step}


def substeps(step_size, max_substep):
    """Number of equal sub-steps so that none is longer than ``max_substep``.

    A relative slack of 1e-9 keeps e.g. a 1 ms step with a 1 ms ``max_substep`` at one
    sub-step despite floating-point noise in the step size. More than :data:`MAX_SUBSTEPS`
    is refused with a :class:`PlantParameterError` (the native FMU's message, word for word).
    """
    if not (max_substep > 0.0 and math.isfinite(max_substep)):
        raise PlantParameterError(f"max_substep: must be a finite number > 0 s, got {max_substep!r}")
    n = step_size / max_substep * (1.0 - 1e-9)
    if not n <= MAX_SUBSTEPS:  # also NaN; compared before ceil() so that inf cannot raise OverflowError
        raise PlantParameterError(f"a step of {step_size!r} s needs more than {MAX_SUBSTEPS} sub-steps of "
                                  f"max_substep = {max_substep!r} s")
    return max(1, math.ceil(n))


def integrate(state, inputs, params, step_size, max_substep=1e-3, method="rk4"):
    """Advance ``state`` by ``step_size`` with inputs held; return the new state tuple."""
    try:
        stepper = _STEPPERS[method]
    except KeyError:
        raise PlantParameterError(
            f"integrator: expected one of {', '.join(INTEGRATORS)}, got {method!r}"
        ) from None
    n = substeps(step_size, max_substep)
    h = step_size / n
    s = tuple(state)
    for _ in range(n):
        s = stepper(s, inputs, params, h)
    return s
