"""Build an artefact only when its inputs changed: one source digest, one stamp.

:func:`ensure_built` keeps ``target`` (an FMU) up to date with the files and options it is
built from. Their digest (:func:`source_digest`) is stored beside the target in
``<target>.src-sha256``; the target is rebuilt when it is missing, the stamp is missing or
the digest differs. The stamp is removed before a rebuild and written atomically (temporary
file + rename) only after ``build_fn`` has put the target in place, so a failed or
interrupted build never leaves a stamp that vouches for a stale or missing target.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping
from hashlib import sha256
from pathlib import Path

from .core.errors import FMUBuildError

#: files under this folder are named by their path relative to it in the digest (others by file name)
ROOT = Path(__file__).resolve().parents[1]
STAMP_SUFFIX = ".src-sha256"


def _label(path: Path) -> str:
    try:
        return path.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return path.name


def source_digest(files: Iterable[os.PathLike | str], options: Mapping | None = None) -> str:
    """sha256 over each file's name and bytes (in the order given) and the build ``options``
    (a JSON-serialisable mapping, e.g. compiler and flags)."""
    h = sha256()
    for f in files:
        f = Path(f)
        try:
            data = f.read_bytes()
        except OSError as e:
            raise FMUBuildError(f"build input {str(f)!r} cannot be read: {e.strerror}") from None
        for part in (_label(f).encode(), len(data).to_bytes(8, "little"), data):
            h.update(part)
    h.update(json.dumps(dict(options or {}), sort_keys=True).encode())
    return h.hexdigest()


def stamp_path(target: os.PathLike | str) -> Path:
    target = Path(target)
    return target.with_name(target.name + STAMP_SUFFIX)


def is_current(target: os.PathLike | str, digest: str) -> bool:
    """``target`` exists and its stamp holds ``digest``."""
    stamp = stamp_path(target)
    try:
        return Path(target).exists() and stamp.read_text().strip() == digest
    except OSError:
        return False


def write_stamp(target: os.PathLike | str, digest: str) -> Path:
    """Write ``digest`` to the stamp of ``target`` atomically."""
    stamp = stamp_path(target)
    tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
    tmp.write_text(digest + "\n")
    os.replace(tmp, stamp)
    return stamp


def ensure_built(target: os.PathLike | str, sources: Iterable[os.PathLike | str],
                 build_fn: Callable[[Path], object], options: Mapping | None = None) -> Path:
    """``target``, (re)built by ``build_fn(target)`` when the digest of ``sources`` and
    ``options`` differs from its stamp; the stamp is written after the target is in place."""
    target = Path(target)
    digest = source_digest(sources, options)
    if is_current(target, digest):
        return target
    stamp_path(target).unlink(missing_ok=True)
    build_fn(target)
    if not target.exists():
        raise FMUBuildError(f"building {target} left no file there")
    write_stamp(target, digest)
    return target
