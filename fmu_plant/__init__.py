"""Planar quadrotor plant: parameters, one dynamics function, the FMU and its builder."""

from .core import (
    FMUBuildError,
    PlantParameterError,
    PlantParams,
    QuadcosimError,
    ScenarioError,
    SimulationError,
)
from .dynamics import INPUT_NAMES, STATE_NAMES, dynamics, hover_input, jacobians, step

__version__ = "0.1.0"

__all__ = [
    "FMUBuildError",
    "INPUT_NAMES",
    "PlantParameterError",
    "PlantParams",
    "QuadcosimError",
    "STATE_NAMES",
    "ScenarioError",
    "SimulationError",
    "__version__",
    "dynamics",
    "hover_input",
    "jacobians",
    "step",
]
