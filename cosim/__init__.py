"""The co-simulation engine: scenarios, the master, results and metrics (above :mod:`controllers`).

- :mod:`cosim.scenario` -- a YAML scenario loaded and validated into a :class:`Scenario`, every problem
  named by its key path (the pydantic models in :mod:`cosim.schema`, the cross-key checks in
  :mod:`cosim.scenario_checks`, the wording in :mod:`fmikit.validation`).
- :mod:`fmikit.keypath` -- the one key-path implementation (``a.b[2].c``) of scenarios, sweeps and the report.
- :mod:`cosim.blocks` -- the block factory (scenario -> controller blocks), :class:`~cosim.blocks.FMUBlock`.
- :mod:`cosim.master` -- the fixed-step master (:class:`Master`, :func:`run_scenario`);
  :mod:`cosim.native_loop` -- its compiled stepping loop (``cosim/native/fixed_step_loop.c``) for runs
  whose components are all native FMI 2.0 FMUs, bit-identical to the Python loop;
  :mod:`cosim.plants` -- the plant FMU and the linear plant (:class:`LinearPlant`) behind it.
- :mod:`cosim.linearize` -- the one black-box linearisation of a plant FMU (finite differences, or the
  native FMU's directional derivatives); :mod:`cosim.controller_model` -- the A, B an LQR or MPC designs
  on (``controller.model.linearization: analytic | fmu``).
- :mod:`cosim.result` -- :class:`Result`, saved atomically; :mod:`cosim.metrics` -- :func:`compute_metrics`.
- :mod:`cosim.cli` -- the subcommands ``run``, ``check`` and ``paper``.

Rooms of their own, built on the engine (nothing above imports them back):
:mod:`cosim.interop` (SSP, libcosim, FMI Cross-Check), :mod:`cosim.studies` (Dask sweeps and study plots),
:mod:`cosim.viz` (the quadrotor drawing, plots, animations).

The main names are importable from here, loaded on first use (so that ``quadcosim`` subcommands that
do not need them start fast): :func:`load_scenario`, :func:`check_scenario`, :class:`Scenario`,
:func:`run_scenario`, :class:`Master`, :class:`LinearPlant`, :class:`Result`, :func:`compute_metrics`.
The documented API of the whole project is :mod:`quadcosim`.
"""

_EXPORTS = {
    "load_scenario": "cosim.scenario",
    "check_scenario": "cosim.scenario",
    "Scenario": "cosim.scenario",
    "run_scenario": "cosim.master",
    "Master": "cosim.master",
    "LinearPlant": "cosim.plants",
    "Result": "cosim.result",
    "compute_metrics": "cosim.metrics",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
