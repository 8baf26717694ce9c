"""Systems of components (FMUs of any vendor, FMI 2.0 or 3.0 co-simulation, and the project's blocks).

* :mod:`cosim.system.model`: the resolved data model (:class:`System`, :class:`Component`,
  :class:`Connection`, :class:`MetricSpec`): plain frozen data, the contract other layers build on.
"""

from .model import EXCHANGES, KINDS, Component, Connection, MetricSpec, System, signal_name, split_signal

__all__ = ["EXCHANGES", "KINDS", "Component", "Connection", "MetricSpec", "System", "signal_name", "split_signal"]
