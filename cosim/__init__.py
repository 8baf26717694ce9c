"""Co-simulation of the planar quadrotor FMU: scenarios, the master, results and metrics.

The main names are importable from here (loaded on first use, so that ``quadcosim``
subcommands that do not need them start fast): :func:`load_scenario`, :func:`run_scenario`,
:class:`Master`, :class:`Result`, :func:`compute_metrics`.
"""

_EXPORTS = {
    "load_scenario": "cosim.scenario",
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
