"""Systems of components (FMUs of any vendor, FMI 2.0 or 3.0 co-simulation, and the project's blocks).

* :mod:`cosim.system.model`: the resolved data model (:class:`System`, :class:`Component`,
  :class:`Connection`, :class:`MetricSpec`): plain frozen data, the contract other layers build on;
* :mod:`cosim.system.loader`: system files (``kind: system``) -> :class:`SystemScenario` (``.system``);
* :mod:`cosim.system.run`: :func:`run_system` on the one engine, :class:`cosim.master.Master`;
* :mod:`cosim.system.blocks`: the project's blocks as components; :mod:`cosim.system.graph`: the exchange
  order and algebraic loops; :mod:`cosim.system.fmuinfo`: what a modelDescription says, read safely.

The loader and runner are imported on first use (``from cosim.system import load_system`` works).
"""

from .model import EXCHANGES, KINDS, Component, Connection, MetricSpec, System, signal_name, split_signal

_LAZY = {"load_system": "loader", "check_system": "loader", "is_system_file": "loader",
         "SystemScenario": "loader", "run_system": "run", "system_units": "run"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["EXCHANGES", "KINDS", "Component", "Connection", "MetricSpec", "System", "SystemScenario",
           "check_system", "is_system_file", "load_system", "run_system", "signal_name", "split_signal",
           "system_units"]
