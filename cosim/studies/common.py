"""What every part of the studies package shares, importing none of them: the file names of a
sweep's output folder, the record version, :class:`SweepError` and :func:`write_json`."""

from __future__ import annotations

import json
from pathlib import Path

from fmikit.errors import QuadcosimError

#: Bump when the record produced by :func:`cosim.studies.run.run_point` changes meaning
#: (it is part of every point hash, so old journals are then not reused).
RECORD_VERSION = 1

#: the files of a sweep's output folder
JOURNAL = "journal.jsonl"
RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
METADATA = "metadata.json"
#: the run's wall time and FMU paths (not committed: results/studies/.gitignore)
RUN_LOG = "run-log.json"
SUMMARY = "summary.json"


class SweepError(QuadcosimError, RuntimeError):
    """The sweep could not run (e.g. the Dask scheduler is unreachable)."""


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def write_json(path, data) -> None:
    """Write ``data`` as indented JSON, atomically."""
    from cosim.result import atomic_write_text

    atomic_write_text(Path(path), json.dumps(data, indent=2, default=str) + "\n")
