"""Interop: the closed loop handed to other FMI tools, and run in them.

This room of the engine holds everything that crosses the project's border:

* :mod:`.ssp_format` - the SSP 1.0 names (XML namespaces, component and connector names) and
  :class:`~.ssp_format.SSPError`;
* :mod:`.ssp_export` - a scenario (plant FMU + PD controller FMU, constant setpoint) written as an
  SSP 1.0 package (:func:`~.ssp_export.export_ssp`), only in forms every engine applies;
* :mod:`.ssp_system` - SSP packages and the resolved system model (:class:`cosim.system.System`) both ways:
  :func:`~.ssp_system.to_system`, :func:`~.ssp_system.export_system_ssp`;
* :mod:`.ssp_load` - any SSP 1.0 package (``.ssp`` archive, folder or ``.ssd``) parsed and validated against
  the FMUs it names, bindings inline and in ``.ssv`` files resolved, what is not run refused by name
  (:func:`~.ssp_load.load_ssp`, :class:`~.ssp_load.SSPSystem`);
* :mod:`.engines` - the one engine protocol (:class:`~.engines.Engine`) and its registry
  :data:`~.engines.ENGINES`: the project's master, libcosim, ecos (ecospy and its CLI), fmpy's simulate_ssp;
* :mod:`.ssp_run` - a loaded system run in the project's master (:func:`~.ssp_run.run_ssp`: the quadrotor's
  shape, or any system of FMUs through :func:`cosim.system.run_system`);
* :mod:`.libcosim`, :mod:`.ecos`, :mod:`.toolbox` - the wrappers of libcosimpy, ecospy (and its CLI) and
  fmu-manipulation-toolbox's container;
* :mod:`.compare` - a scenario or system file run by every engine, the largest difference of every trajectory;
* :mod:`.crosscheck` - FMI Cross-Check artefacts of the plant FMU;
* :mod:`.cli` - the subcommands ``export-ssp``, ``run-ssp``, ``compare``, ``export-crosscheck``.

It builds on the engine (scenario, blocks, master, result) and never the other way round:
nothing else in :mod:`cosim` imports it.
"""
