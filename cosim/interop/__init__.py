"""Interop: the closed loop handed to other FMI tools, and run in them.

This room of the engine holds everything that crosses the project's border:

* :mod:`.ssp_format` - the SSP 1.0 names (XML namespaces, component and connector names) and
  :class:`~.ssp_format.SSPError`;
* :mod:`.ssp_export` - a scenario (plant FMU + PD controller FMU, constant setpoint) written as an
  SSP 1.0 package (:func:`~.ssp_export.export_ssp`);
* :mod:`.ssp_load` - an ``.ssp`` archive, folder or ``.ssd`` parsed and validated against the FMUs
  it names (:func:`~.ssp_load.load_ssp`, :class:`~.ssp_load.SSPSystem`);
* :mod:`.ssp_run` - a loaded system run in the project's master (:func:`~.ssp_run.run_ssp`, every
  non-plant component an :class:`cosim.blocks.FMUBlock`) or in libcosim
  (:func:`~.ssp_run.run_ssp_libcosim`);
* :mod:`.libcosim` - the libcosimpy wrapper (:class:`~.libcosim.LibcosimSystem`,
  :func:`~.libcosim.run_fmu_open_loop`);
* :mod:`.compare` - one scenario run three ways (in-process PD, PD FMU, libcosim) and the largest
  difference of every trajectory;
* :mod:`.crosscheck` - FMI Cross-Check artefacts of the plant FMU;
* :mod:`.cli` - the subcommands ``export-ssp``, ``run-ssp``, ``compare``, ``export-crosscheck``.

It builds on the engine (scenario, blocks, master, result) and never the other way round:
nothing else in :mod:`cosim` imports it.
"""
