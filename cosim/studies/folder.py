"""A sweep's output folder follows the project's rule (:mod:`cosim.result_folder`): quadcosim only replaces
its own earlier results.

``sweep --out DIR`` writes ``metadata.json``, the journal, the tables, the summary, the plot and the kept
trajectories into ``DIR``. It may do so when ``DIR`` is absent or empty (or holds only the lock and the journal of a sweep that
started), or when it is a sweep folder this project wrote: a ``metadata.json`` of a sweep (its ``sweep`` and ``record_version`` keys), nothing but the
files a sweep writes (:func:`sweep_files`) and their temporary files, and the tables, summary and plot
unchanged since they were written (their SHA-256 are recorded in the uncommitted ``run-log.json``; a
committed folder, without one, is believed). A folder of anything else (a user's files, a ``run`` result)
is refused with a :class:`~.common.SweepError` (exit 2) before anything is written.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from ..result_folder import folder_entries
from .common import JOURNAL, METADATA, RESULTS_CSV, RESULTS_PARQUET, RUN_LOG, SUMMARY, SweepError
from .journal import LOCK

#: the sub-folder of the kept trajectories (``--keep-trajectories``)
TRAJECTORIES = "trajectories"


def sweep_files(name: str) -> tuple[str, ...]:
    """The files a sweep named ``name`` writes into its folder."""
    return (METADATA, JOURNAL, LOCK, RUN_LOG, RESULTS_CSV, RESULTS_PARQUET, SUMMARY, f"{name}.png", TRAJECTORIES)


#: the files whose SHA-256 the run log records (what a user could have edited and would lose)
CHECKED = (RESULTS_CSV, RESULTS_PARQUET, SUMMARY)


def file_sha256_or_none(path: Path) -> str | None:
    """The SHA-256 of a regular file (not through a link), or None."""
    if path.is_symlink() or not path.is_file():
        return None
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except OSError:
        return None
    return h.hexdigest()


def _json(path: Path):
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _ours_tmp(entry: str, names) -> bool:
    return any(entry.startswith(f".{n}.") and entry.endswith(".tmp") for n in names) or \
        any(entry == f".{Path(n).stem}.tmp.png" for n in names if n.endswith(".png"))


def folder_problem(directory, name: str) -> str | None:
    """Why a sweep named ``name`` must not write into ``directory`` (None: absent, empty or its own)."""
    d = Path(directory)
    if d.is_symlink():
        return "is a symbolic link (a sweep writes into the folder itself)"
    entries, problem = folder_entries(d)
    if not entries:
        return problem
    meta = _json(d / METADATA)
    early = (LOCK, JOURNAL, METADATA)  # a sweep that is starting, or was killed before its first metadata
    if meta is None and all(e in early or _ours_tmp(e, early) for e in entries):
        return None  # the lock says whether it still runs; the journal is checked line by line
    if meta is None:
        shown = ", ".join(entries[:3]) + (f" and {len(entries) - 3} more" if len(entries) > 3 else "")
        return f"holds files that are not a quadcosim sweep ({shown}; no sweep {METADATA})"
    if not {"sweep", "record_version"} <= set(meta):
        what = "a quadcosim run result" if meta.get("format") == "quadcosim-result" else "not a sweep's"
        return f"its {METADATA} is {what} (a sweep would replace it)"
    names = sweep_files(str(meta.get("sweep")))
    if meta.get("sweep") != name:
        names = (*names, *sweep_files(name))
    others = [e for e in entries if e not in names and not _ours_tmp(e, names)]
    if others:
        shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
        return f"holds files a sweep does not write ({shown})"
    recorded = (_json(d / RUN_LOG) or {}).get("files")
    for fname, digest in (recorded.items() if isinstance(recorded, dict) else ()):
        if fname in names and (d / fname).exists() and file_sha256_or_none(d / fname) != digest:
            return f"{fname} was changed after quadcosim wrote it (its checksum differs from {RUN_LOG})"
    return None


def check_folder(directory, name: str) -> Path:
    """Raise a :class:`SweepError` if sweep ``name`` writing into ``directory`` would replace foreign files."""
    problem = folder_problem(directory, name)
    if problem:
        raise SweepError(f"{directory}: {problem}; quadcosim only replaces its own results: move these files away "
                         "or choose another --out")
    return Path(directory)


def written_files(directory, name: str) -> dict:
    """{file: SHA-256} of the checked files the sweep wrote (for the run log)."""
    d = Path(directory)
    out = {}
    for fname in (*CHECKED, f"{name}.png"):
        digest = file_sha256_or_none(d / fname)
        if digest is not None:
            out[fname] = digest
    return out
