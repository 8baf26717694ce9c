"""The hover model a scenario's LQR or MPC designs on: ``controller.model.linearization``.

* ``analytic`` (the default): the generated Jacobians at hover, :func:`controllers.lqr.hover_model`,
  at the controller's model parameters (``controller.model`` m, g, J, else the plant's). The block
  computes it itself (this module returns no matrices), so such runs are the runs of before.
* ``fmu``: the scenario's plant FMU (``plant.fmu``/``plant.fmi``, or the FMU the run is given)
  linearised at hover, phi = 0, u = (m g, 0), at the plant's parameters ``plant.params``:

  - a native FMU (it declares directional derivatives): :func:`cosim.linearize.directional_linearization`,
    ``fmi2GetDirectionalDerivative`` of der(x).. (exact: the C Jacobians generated from the sympy
    model; equal to the analytic model to rounding, about 1e-12);
  - the pythonfmu FMU (no directional derivatives): :func:`cosim.linearize.fmu_linearization`, central
    differences over one communication step of :data:`FD_STEP` = 10 ms with perturbations
    :data:`FD_EPS` = 1e-4 (m, rad, m/s, rad/s, N, N m) and the plant's integrator and sub-step. The
    hover model is nilpotent (M^5 = 0) so the RK4 map is exp(M h) exactly and its logarithm is A, B
    with no O(h) error; what is left is the central differences' truncation, O(eps^2) times the
    third derivatives of the dynamics (sin, cos of phi: about 1e-8 relative), and rounding, about
    1e-16 / (eps h) = 1e-10. With ``plant.integrator: euler`` the map is Euler's, and its logarithm
    differs from A, B by O(max_substep): the model is then the one of the plant as integrated.

  The hover feed-forward m g (and, for the MPC, the motor-limit constraint about it) still uses
  ``controller.model`` m and g (default the plant's); ``controller.model.J`` enters only the analytic
  A, B and is refused together with ``fmu`` (as is ``fmu`` on ``plant.kind: linear``,
  :mod:`cosim.scenario_checks`).

A model is computed once per process for each (FMU file and content, parameters, integrator). The
block records it (``model_info``) and the run's metadata keeps it as ``controller_model``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fmikit.errors import ScenarioError

from .linearize import directional_linearization, fmu_linearization, provides_directional_derivatives

#: communication step (s) of the perturbed steps through the pythonfmu FMU
FD_STEP = 1e-2
#: perturbation of each state and input of the central differences
FD_EPS = 1e-4
LINEARIZATIONS = ("analytic", "fmu")
_CACHE: dict[tuple, tuple] = {}


def _plant_fmu(scenario, plant_fmu) -> Path:
    if plant_fmu is not None:
        return Path(plant_fmu)
    from fmu_plant.build import ensure_fmu

    return ensure_fmu(scenario.plant.fmu_kind)


def fmu_hover_model(fmu_path, params, integrator: str = "rk4", max_substep: float = 1e-3):
    """(A, B, info) of the plant FMU at hover: 6 states, inputs (u1, u2); see the module docstring."""
    from fmu_plant.build import sha256

    path = Path(fmu_path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, tuple(params.as_dict().items()), integrator,
           float(max_substep))
    if key not in _CACHE:
        info = {"linearization": "fmu", "fmu": str(path), "sha256": sha256(path), "params": params.as_dict(),
                "about": "hover (phi = 0, u1 = m g, u2 = 0)"}
        if provides_directional_derivatives(path):
            lin = directional_linearization(path, params, outputs="state")
            info["method"] = "directional derivatives of the FMU (fmi2GetDirectionalDerivative, fmi3 in FMI 3.0)"
        else:
            lin = fmu_linearization(path, params, h=FD_STEP, eps=FD_EPS, outputs="state", integrator=integrator,
                                    max_substep=max_substep)
            info.update(method="central differences through the FMU, matrix logarithm", h=FD_STEP, eps=FD_EPS,
                        integrator=integrator, max_substep=float(max_substep))
        _CACHE[key] = (lin.A, lin.B[:, :2], info)
    A, B, info = _CACHE[key]
    return A.copy(), B.copy(), dict(info)


def controller_model(scenario, plant_fmu=None):
    """(A, B, info) for the scenario's LQR/MPC: A = B = None for the analytic model (the block's own)."""
    c = scenario.controller
    if c.model.linearization == "analytic":
        mp = {"m": c.model.m, "g": c.model.g, "J": c.model.J}
        p = scenario.plant_params()
        params = {**p.as_dict(), **{k: v for k, v in mp.items() if v is not None}}
        return None, None, {"linearization": "analytic", "source": "fmu_plant.dynamics.jacobians",
                            "params": params, "about": "hover (phi = 0, u1 = m g, u2 = 0)"}
    if scenario.plant.kind != "fmu":
        raise ScenarioError(["controller.model.linearization: 'fmu' linearises the plant FMU, but plant.kind is "
                             f"{scenario.plant.kind!r}"], scenario.source)
    path = _plant_fmu(scenario, plant_fmu)
    try:
        A, B, info = fmu_hover_model(path, scenario.plant_params(), scenario.plant.integrator,
                                     scenario.plant.max_substep)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
        raise ScenarioError([f"controller.model.linearization: linearising {str(path)!r} failed: {e}"],
                            scenario.source) from None
    return A, B, info
