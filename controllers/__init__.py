"""Controller blocks of the co-simulation master (above :mod:`fmu_plant`, below :mod:`cosim`).

- :mod:`controllers.base` -- :class:`~controllers.base.Block`, the one interface (``reset``, ``step``).
- :mod:`controllers.pd_law` -- the paper's cascaded PD law, standard library only (shipped in the PD FMU);
  :mod:`controllers.pd` -- the same law as a block.
- :mod:`controllers.actuator` -- motor mixing and per-motor thrust limits, outside the plant's dynamics.
- :mod:`controllers.sources` -- open-loop inputs, setpoint schedules and disturbances.
- :mod:`controllers.policy` -- a trained policy stored as data (JSON + weights) and the block that flies it.
- ``fmu/`` and :mod:`controllers.fmu_build` -- the PD controller as an FMI 2.0 co-simulation FMU.
- ``native/`` -- C sources: the PD controller and the policy as native FMUs (:mod:`controllers.native_build`,
  :mod:`controllers.policy_fmu`) and a plain closed-loop FMI host (:mod:`controllers.native_host`).
- :mod:`controllers.cli` -- ``build-controller-fmu [--native]`` and ``export-policy-fmu``.
"""
