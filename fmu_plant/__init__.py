"""The plant: the planar quadrotor's parameters, its one dynamics function, its FMUs and their builders.

The lowest layer of the project: it imports no other package of it (checked by ``lint-imports``).

- :mod:`fmu_plant.core` -- dependency-free (standard library only) and copied into the FMU: the
  validated :class:`PlantParams` (Table I), the errors (:class:`QuadcosimError` and its kinds, the
  base of every error the project raises), the integrators and the generated right-hand side.
- :mod:`fmu_plant.symbolic` -- the equations of motion, written once in SymPy;
  :mod:`fmu_plant.codegen` generates the Python and C code from them (``quadcosim codegen``).
- :mod:`fmu_plant.dynamics` -- :func:`dynamics`, :func:`jacobians`, :func:`step`, :func:`hover_input`:
  what everything outside the FMU calls.
- :mod:`fmu_plant.paper` -- the paper's constants in one place (Table I, paper mode, Tables II/III).
- ``fmu/`` and ``native/`` -- the pythonfmu slave and the native C FMU's sources;
  :mod:`fmu_plant.python_build` and :mod:`fmu_plant.native_build` build them (``quadcosim build-fmu``) with
  the shared packaging of :mod:`fmikit.fmu_archive`; :func:`fmu_plant.build.ensure_fmu` keeps either one
  current in a build folder through the one build-and-stamp helper :mod:`fmikit.stamp`.
- :mod:`fmu_plant.plant_fmu` -- :class:`PlantFMU`: the plant's names on an instance of the
  model-free FMU runtime below this package (:class:`fmikit.runtime.FMUInstance`).
- :mod:`fmu_plant.cli` -- the subcommands ``build-fmu`` and ``codegen``.
"""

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
