"""The result of a run: a time array, named columns and metadata; saved atomically.

``Result.save(DIR)`` never leaves DIR without a complete result and only ever removes what this
project wrote:

* the new result (``result.csv`` with a quoted header, ``time`` first, the artifacts such as
  metrics and plots, and ``metadata.json`` last, holding the SHA-256 of every file and the marker
  ``"format": "quadcosim-result"``, ``"format_version"``) is written into a new sibling folder
  ``DIR.tmp-<pid>-<random>``, each file fsynced;
* the folders are then switched atomically: renamed into place if DIR is absent or empty,
  otherwise exchanged with the old DIR in one ``renameat2(RENAME_EXCHANGE)`` (Linux); the old
  result, now in the temporary folder, is then removed file by file (only the files its
  metadata lists). A ``kill -9`` at any moment leaves the old or the new complete result under
  DIR. Where the exchange is not available (another OS, a file system without it) the old DIR is
  renamed aside to ``DIR.old-<pid>-<random>`` first; a kill between the two renames leaves DIR
  missing for that instant, and the next save or load renames the old result back;
* DIR must hold nothing but a result of this project (recognised by its ``metadata.json``: the
  marker, or for results of earlier versions the schema with every listed file matching its
  checksum). Anything else (a foreign ``metadata.json``, files it does not list, files changed
  since they were written) is refused with a :class:`ResultError` naming them; nothing is touched;
* temporary siblings left by killed saves (``DIR.tmp-<pid>-*`` of a process that is no longer
  alive) are removed by the next save to DIR;
* files and folders are created with the process's umask (``0o666 & ~umask``), like any file.

:meth:`Result.load` refuses a folder without metadata or whose files do not match the
recorded checksums.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import io
import json
import os
import platform
import secrets
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .result_folder import (
    METADATA_JSON,
    RESULT_FORMAT,
    RESULT_FORMAT_VERSION,
    ResultError,
    _fsync_dir,
    _listed_files,
    _real,
    _recover,
    _remove_stale,
    _sha256_file,
    _switch,
    _write_file,
    check_result_folder,
    file_mode,
)

RESULT_CSV = "result.csv"


def package_versions() -> dict:
    """Versions of Python and the packages a result depends on (looked up once per process)."""
    return dict(_package_versions())


@functools.lru_cache(maxsize=1)
def _package_versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("quadcosim", "fmpy", "pythonfmu", "numpy", "scipy", "pydantic"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = None
    return out


def atomic_write(path: Path, write: Callable[[Path], None]) -> str:
    """Call ``write(tmp)`` on a temporary file beside ``path``, fsync, ``os.replace``; return its sha256.

    The file gets the mode ``open()`` would give it (0o666 & ~umask), not mkstemp's 0600."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, file_mode())
    finally:
        os.close(fd)
    tmp = Path(tmp)
    try:
        write(tmp)
        with tmp.open("rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return digest


def atomic_write_text(path: Path, text: str) -> str:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


class Result:
    """Recorded signals of one run.

    Attributes:
        time: 1-D array of sample times (s)
        columns: {signal name: 1-D array}, in column order
        metadata: JSON-serialisable dict (scenario, versions, FMU checksum, wall time,
            ``complete``, ``error``, ...)
    """

    def __init__(self, time, columns: Mapping[str, Sequence[float]], metadata: Mapping | None = None):
        self.time = np.asarray(time, dtype=float)
        self.columns = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
        for k, v in self.columns.items():
            if v.shape != self.time.shape:
                raise ValueError(f"column {k!r}: {v.shape[0] if v.ndim else 0} values for {self.time.shape[0]} times")
        self.metadata = dict(metadata or {})
        self.metadata.setdefault("complete", True)
        self.metadata.setdefault("error", None)

    # -------------------------------------------------------------- access
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.columns)

    @property
    def complete(self) -> bool:
        return bool(self.metadata.get("complete"))

    @property
    def error(self) -> str | None:
        return self.metadata.get("error")

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"no signal {name!r} in the result (has: {', '.join(self.columns)})") from None

    def __contains__(self, name) -> bool:
        return name == "time" or name in self.columns

    def __len__(self) -> int:
        return len(self.time)

    def __repr__(self):
        state = "complete" if self.complete else f"INCOMPLETE ({self.error})"
        span = f"{self.time[0]:g}..{self.time[-1]:g} s" if len(self) else "empty"
        return f"<Result {self.metadata.get('scenario_name', '?')}: {len(self)} samples, {span}, {state}>"

    # ------------------------------------------------------------------ CSV
    def csv_text(self) -> str:
        buf = io.StringIO()
        names = ["time", *self.columns]
        buf.write(",".join(f'"{n}"' for n in names) + "\n")
        if len(self):  # repr: the shortest text that reads back to the same double
            data = np.column_stack([self.time, *self.columns.values()]).tolist()
            buf.write("\n".join(",".join(map(repr, row)) for row in data))
            buf.write("\n")
        return buf.getvalue()

    @staticmethod
    def read_csv(path) -> tuple[np.ndarray, dict]:
        path = Path(path)
        with path.open(newline="") as f:
            header = next(csv.reader(f), None)
        if not header or header[0] != "time":
            raise ResultError(f"{path}: expected a header row starting with \"time\", got {header!r}")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if data.size == 0:
            data = np.zeros((0, len(header)))
        if data.shape[1] != len(header):
            raise ResultError(f"{path}: {data.shape[1]} columns of data for {len(header)} names")
        return data[:, 0], {n: data[:, i] for i, n in enumerate(header) if i}

    # --------------------------------------------------------- save / load
    def save(self, directory, artifacts: Mapping[str, Callable[[Path], None]] | None = None) -> Path:
        """Write the result folder (see the module's notes: a new sibling folder switched atomically
        into place, never a foreign file removed); return ``directory``.

        ``artifacts`` maps extra file names (``metrics.json``, ``plot.png``) to functions
        writing such a file to the path they are given.
        """
        d = Path(directory)
        for name in artifacts or {}:
            if Path(name).name != name or name in ("", ".", "..", RESULT_CSV, METADATA_JSON):
                raise ValueError(f"artifact name {name!r}: one file name other than {RESULT_CSV} and {METADATA_JSON}")
        target = _real(d)
        target.parent.mkdir(parents=True, exist_ok=True)
        _recover(target)
        check_result_folder(d)
        _remove_stale(target)
        new = target.parent / f"{target.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
        try:
            os.mkdir(new, 0o777)  # the umask applies
        except OSError as e:
            raise ResultError(f"{d}: cannot create {new.name} beside it ({e.strerror}): a result is written into "
                              "a new folder next to its place, then switched in") from None
        try:
            files = {RESULT_CSV: _write_file(new / RESULT_CSV,
                                             lambda p: p.write_text(self.csv_text(), encoding="utf-8"))}
            for name, writer in (artifacts or {}).items():
                files[name] = _write_file(new / name, writer)
            meta = {"format": RESULT_FORMAT, "format_version": RESULT_FORMAT_VERSION, **self.metadata}
            meta["format"], meta["format_version"] = RESULT_FORMAT, RESULT_FORMAT_VERSION
            meta["files"] = files
            meta["saved_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
            text = json.dumps(meta, indent=2, sort_keys=False, default=_json_default)
            _write_file(new / METADATA_JSON, lambda p: p.write_text(text, encoding="utf-8"))
            _fsync_dir(new)
            _switch(new, target)
        except OSError as e:
            shutil.rmtree(new, ignore_errors=True)
            raise ResultError(f"{d}: cannot save the result: {e.strerror or e} ({e.filename or new})") from None
        except BaseException:
            shutil.rmtree(new, ignore_errors=True)
            raise
        return d

    @classmethod
    def load(cls, directory) -> Result:
        """Read a saved result; refuse a folder whose save did not finish."""
        d = Path(directory)
        _recover(_real(d))
        meta_path = d / METADATA_JSON
        if not meta_path.exists():
            raise ResultError(f"{d}: no {METADATA_JSON} (not a result folder, or its save was interrupted)")
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            raise ResultError(f"{meta_path}: unreadable metadata: {e}") from None
        if not isinstance(meta, dict) or (meta.get("files") is not None and _listed_files(meta) is None):
            raise ResultError(f"{meta_path}: not the metadata of a quadcosim result (expected an object with "
                              "a \"files\" mapping of file names to SHA-256)")
        for name, digest in (meta.get("files") or {}).items():
            p = d / name
            if not p.exists():
                raise ResultError(f"{d}: {name} listed in {METADATA_JSON} is missing")
            if _sha256_file(p) != digest:
                raise ResultError(f"{d}: {name} does not match the checksum in {METADATA_JSON} "
                                  "(written by another run or modified)")
        time, columns = cls.read_csv(d / RESULT_CSV)
        return cls(time, columns, meta)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
