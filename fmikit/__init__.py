"""The ground floor: FMU infrastructure that knows no model (below :mod:`fmu_plant`, which imports it).

- :mod:`fmikit.runtime` -- :class:`~fmikit.runtime.FMUInstance`: any FMI 2.0 or 3.0 co-simulation FMU through
  fmpy (value references resolved once, FMI statuses as :class:`~fmikit.errors.SimulationError` with the FMU's
  log); :mod:`fmikit.instance_pool` -- the one instance-reuse policy; :mod:`fmikit.fmu_loading` and
  :mod:`fmikit.fmi3_slave` -- an FMU's files before an instance exists, FMI 3.0 behind the same calls;
- :mod:`fmikit.archive` -- safe reading of archives (FMUs, SSP packages) and their XML;
  :mod:`fmikit.fmu_archive` -- reproducible FMU packaging and validation; :mod:`fmikit.cross` -- native
  binaries per platform;
- :mod:`fmikit.stamp`, :mod:`fmikit.trust`, :mod:`fmikit.locations` -- build stamps, trusted build folders,
  where builds go;
- :mod:`fmikit.runtime_guard` -- exit-time release of instances, Ctrl-C outside FMU calls;
- :mod:`fmikit.errors` -- the project's error hierarchy, rooted in built-in exceptions;
  :mod:`fmikit.arguments`, :mod:`fmikit.out_paths` -- one-line checks of command-line numbers and paths;
  :mod:`fmikit.keypath` -- key paths into nested data (``a.b[2].c``); :mod:`fmikit.validation` -- pydantic
  validation errors as ``key.path: message`` with the keys allowed and a "did you mean" (every file format).

Nothing here imports another package of the project (checked by ``lint-imports``).
"""
