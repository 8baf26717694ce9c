"""Studies: parameter sweeps, many independent co-simulation runs of one base scenario, on Dask.

The room, in the order a sweep goes through it (each module imports only those above it):

* :mod:`.common` - the output folder's file names, the record version, :class:`SweepError`,
  ``write_json`` (imports no other module of the package);
* :mod:`.points` - the points in a fixed order (grid, then seeded random draws) and their
  hashes (base scenario, values, record version, the plant FMUs' checksums);
* :mod:`.spec` - the sweep file (``load_sweep``; its format is documented there): every
  problem at once, each varied path checked against the scenario schema;
* :mod:`.journal` - ``DIR/journal.jsonl``, one record per finished point, so an interrupted
  sweep resumes by skipping the hashes already there;
* :mod:`.table` - ``DIR/results.csv`` / ``DIR/results.parquet``: point id and hash, the
  varied values, ``status``, ``error_type``, ``error``, ``success`` and the metrics of each run
  (a failed run - invalid value, FMU error, divergence - is a row; the sweep continues);
* :mod:`.plots` - the built-in studies' plots and ``summary.json``
  (region of attraction, Pareto front, robustness);
* :mod:`.cluster` - the embedded LocalCluster: workers forked from a fork server that imported the
  co-simulation, quiet event loops, malloc tuning;
* :mod:`.run` - ``run_sweep``: in this process (``workers=0``) or on Dask (a LocalCluster, a
  scheduler address or a client), in batches of points per task; ``DIR/metadata.json``;
* :mod:`.cli` - the ``quadcosim sweep`` subcommand.

The names below are importable from the package itself (lazily)::

    from cosim.studies import load_sweep, run_sweep
    df = run_sweep(load_sweep("scenarios/sweeps/gain_tuning.yaml"), "out/gains", workers=2)
"""

from __future__ import annotations

import importlib

_API = {
    "RECORD_VERSION": "common", "SweepError": "common", "write_json": "common",
    "JOURNAL": "common", "RESULTS_CSV": "common", "RESULTS_PARQUET": "common", "METADATA": "common",
    "Point": "points", "point_hash": "points", "generate_points": "points",
    "Field": "spec", "Sweep": "spec", "load_sweep": "spec",
    "Journal": "journal",
    "build_table": "table", "write_table": "table", "read_table": "table",
    "run_point": "run", "run_sweep": "run", "evaluate": "run",
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(f"{__name__}.{_API[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
