"""The result of a run: a time array, named columns and metadata; saved atomically.

``Result.save(dir)`` writes ``result.csv`` (quoted header, ``time`` first) and any extra
artifacts (metrics, plots) each through a temporary file and ``os.replace``, and writes
``metadata.json`` last, holding the SHA-256 of every file it belongs to. The old
``metadata.json`` is removed first, so a save interrupted at any point leaves no folder
that :meth:`Result.load` accepts as a whole result: it refuses a folder without metadata
or whose files do not match the recorded checksums.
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
import tempfile
from collections.abc import Callable, Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from fmu_plant.core.errors import QuadcosimError

RESULT_CSV = "result.csv"
METADATA_JSON = "metadata.json"


class ResultError(QuadcosimError, ValueError):
    """A result folder is missing, incomplete or corrupted."""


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
    """Call ``write(tmp)`` on a temporary file beside ``path``, fsync, ``os.replace``; return its sha256."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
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


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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
        """Write the result folder atomically; return its path.

        ``artifacts`` maps extra file names (``metrics.json``, ``plot.png``) to functions
        writing such a file to the path they are given.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        old_files = set()
        with contextlib.suppress(OSError, ValueError, AttributeError):
            old_files = set(json.loads((d / METADATA_JSON).read_text(encoding="utf-8")).get("files") or ())
        with contextlib.suppress(FileNotFoundError):
            (d / METADATA_JSON).unlink()  # from here until the end the folder is not a result
        files = {RESULT_CSV: atomic_write_text(d / RESULT_CSV, self.csv_text())}
        for name, writer in (artifacts or {}).items():
            files[name] = atomic_write(d / name, writer)
        for name in old_files - set(files):  # e.g. a plot of an earlier run saved with one
            if Path(name).name == name:
                with contextlib.suppress(FileNotFoundError):
                    (d / name).unlink()
        meta = dict(self.metadata)
        meta["files"] = files
        meta["saved_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        atomic_write_text(d / METADATA_JSON, json.dumps(meta, indent=2, sort_keys=False, default=_json_default))
        return d

    @classmethod
    def load(cls, directory) -> Result:
        """Read a saved result; refuse a folder whose save did not finish."""
        d = Path(directory)
        meta_path = d / METADATA_JSON
        if not meta_path.exists():
            raise ResultError(f"{d}: no {METADATA_JSON} (not a result folder, or its save was interrupted)")
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            raise ResultError(f"{meta_path}: unreadable metadata: {e}") from None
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
