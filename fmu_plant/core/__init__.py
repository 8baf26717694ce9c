"""Dependency-free core of the planar quadrotor plant.

Everything in this sub-package uses only the Python standard library and relative
imports, because it is copied verbatim into the FMU's ``resources/`` folder (as the
package ``quadcosim_plantcore``) so that the FMU is self-contained.
"""

from fmikit.errors import (
    FMUBuildError,
    PlantParameterError,
    QuadcosimError,
    ScenarioError,
    SimulationError,
)
from .integrators import INTEGRATORS, integrate, substeps
from .params import PlantParams

__all__ = [
    "FMUBuildError",
    "INTEGRATORS",
    "PlantParameterError",
    "PlantParams",
    "QuadcosimError",
    "ScenarioError",
    "SimulationError",
    "integrate",
    "substeps",
]
