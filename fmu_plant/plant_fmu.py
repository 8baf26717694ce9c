"""The planar quadrotor's FMU as an instance: :class:`PlantFMU`, its exchanged variables and start values.

The names come from the generated model (:mod:`fmu_plant.symbolic` -> ``core/_generated.py``); the instance
itself is the model-free :class:`fmikit.runtime.FMUInstance`.
"""

from __future__ import annotations

from fmikit.runtime import FMUInstance

from .core import _generated

#: the plant FMU's exchanged inputs and outputs: the generated model's inputs and state (fmu_plant/symbolic.py)
PLANT_INPUTS = _generated.INPUT_NAMES
PLANT_OUTPUTS = _generated.STATE_NAMES


def plant_parameters(params=None, x0=None, integrator=None, max_substep=None) -> dict:
    """Start values for the plant FMU from a PlantParams, an initial state and settings."""
    out = {}
    if params is not None:
        out.update(params.as_dict())
    if x0 is not None:
        x0 = list(x0)
        if len(x0) != 6:
            raise ValueError(f"x0: expected 6 values {PLANT_OUTPUTS}, got {len(x0)}")
        out.update({n + "0": float(v) for n, v in zip(PLANT_OUTPUTS, x0)})
    if integrator is not None:
        out["integrator"] = integrator
    if max_substep is not None:
        out["max_substep"] = float(max_substep)
    return out


class PlantFMU(FMUInstance):
    """The planar quadrotor FMU: inputs (u1, u2, wind_fx, wind_fy, torque_dist), outputs the state."""

    def __init__(self, path, params=None, x0=None, integrator=None, max_substep=None,
                 instance_name="plant", **kw):
        super().__init__(path, instance_name=instance_name, inputs=PLANT_INPUTS, outputs=PLANT_OUTPUTS,
                         parameters=plant_parameters(params, x0, integrator, max_substep), **kw)


__all__ = ["PLANT_INPUTS", "PLANT_OUTPUTS", "PlantFMU", "plant_parameters"]
