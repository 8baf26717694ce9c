"""The co-simulation master: the engine (:mod:`cosim.engine`: :class:`Master`, :meth:`Master.of_units`,
:class:`Unit`, the time grid, the exchange orders, the compiled loop's choice, errors and Ctrl-C) and
:func:`run_scenario`, which runs a quadrotor scenario as the preset it is (:mod:`cosim.system.preset`:
translated into its system and run by :meth:`Master.of_units`, as every system is) and returns the
:class:`~cosim.result.Result` with its metadata.

(The engine lives in its own module so that :mod:`cosim.system`, which runs on it, and this module, which
runs scenarios through :mod:`cosim.system`, import each other in one direction only.)
"""

from __future__ import annotations

from .engine import (
    COLUMN_ORDER,
    Master,
    RunInterrupted,
    Unit,
    WiringError,
    data_flow_order,
    default_build_dir,
    deferred_sigint,
    fmu_sha256,
    plant_fmu_path,
)
from .plants import LinearPlant
from .result import Result


def run_scenario(scenario, fmu_path=None) -> Result:
    """Run a scenario (path, mapping or :class:`Scenario`) and return its Result.

    The scenario is the quadrotor preset of a system: it is translated into its
    :class:`~cosim.system.model.System` and run by :meth:`Master.of_units`, the engine every system runs on
    (:func:`cosim.system.preset.run_preset`). ``fmu_path`` overrides the plant FMU (default: the up-to-date FMU
    of ``plant.fmu``). On a failure the :class:`SimulationError` carries the partial result (``.result``).
    """
    from .system.preset import run_preset

    # the plant FMU of plant.fmu looked up here when the run needs it (a caller may replace plant_fmu_path)
    return run_preset(scenario, fmu_path, plant_fmu=lambda kind: plant_fmu_path(kind))


__all__ = ["COLUMN_ORDER", "LinearPlant", "Master", "RunInterrupted", "Unit", "data_flow_order", "WiringError", "default_build_dir",
           "deferred_sigint", "fmu_sha256", "plant_fmu_path", "run_scenario"]
