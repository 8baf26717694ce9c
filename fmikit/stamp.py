"""Build an artefact only when its inputs changed: one source digest, one stamp.

:func:`ensure_built` keeps ``target`` (an FMU) up to date with the files and options it is
built from. Their digest (:func:`source_digest`) is stored beside the target in
``<target>.src-sha256``; the target is rebuilt when it is missing, the stamp is missing or
the digest differs. The stamp is removed before a rebuild and written atomically (temporary
file + rename) only after ``build_fn`` has put the target in place, so a failed or
interrupted build never leaves a stamp that vouches for a stale or missing target.

The stamp vouches for the sources, which anyone can hash; the target's own bytes are vouched for by
their SHA-256, recorded in ``<target>.sha256`` when it was built: a target whose bytes differ
(truncated, replaced) is rebuilt. And nothing is trusted in a folder another user could write
(:mod:`fmikit.trust`): such a build folder is refused with a message. Targets, stamps and the
folders created for them get fixed modes (0644, 0755 for ``executable`` targets), whatever the umask.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping
from hashlib import sha256
from pathlib import Path

from .errors import FMUBuildError
from .trust import check_trusted, make_dirs, set_mode

#: files under this folder are named by their path relative to it in the digest (others by file name)
ROOT = Path(__file__).resolve().parents[1]
STAMP_SUFFIX = ".src-sha256"
#: the target's own SHA-256, recorded when it was built
DIGEST_SUFFIX = ".sha256"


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


def digest_path(target: os.PathLike | str) -> Path:
    target = Path(target)
    return target.with_name(target.name + DIGEST_SUFFIX)


def file_sha256(path: os.PathLike | str) -> str:
    h = sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def is_current(target: os.PathLike | str, digest: str) -> bool:
    """``target`` exists, its stamp holds ``digest`` and its bytes match the SHA-256 recorded at its build."""
    try:
        return Path(target).is_file() and stamp_path(target).read_text().strip() == digest \
            and digest_path(target).read_text().strip() == file_sha256(target)
    except OSError:
        return False


def _write_small(path: Path, text: str) -> None:
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    set_mode(tmp)
    os.replace(tmp, path)


def write_stamp(target: os.PathLike | str, digest: str, executable: bool = False) -> Path:
    """Record the target's own SHA-256, then the source ``digest`` in its stamp (each atomically); give the
    target its fixed mode."""
    set_mode(target, executable)
    _write_small(digest_path(target), file_sha256(target) + "\n")
    stamp = stamp_path(target)
    _write_small(stamp, digest + "\n")
    return stamp


def rebuild(target: os.PathLike | str, digest: str, build_fn: Callable[[Path], object],
            executable: bool = False, what: str = "built file") -> Path:
    """Build ``target`` with ``build_fn`` now (in a trusted folder) and stamp it with ``digest``."""
    target = Path(target)
    make_dirs(target.parent)
    check_trusted(target.parent, what)
    stamp_path(target).unlink(missing_ok=True)
    digest_path(target).unlink(missing_ok=True)
    build_fn(target)
    if not target.is_file():
        raise FMUBuildError(f"building {target} left no file there")
    write_stamp(target, digest, executable)
    return target


def ensure_built(target: os.PathLike | str, sources: Iterable[os.PathLike | str],
                 build_fn: Callable[[Path], object], options: Mapping | None = None,
                 executable: bool = False, what: str = "built file") -> Path:
    """``target``, (re)built by ``build_fn(target)`` when the digest of ``sources`` and
    ``options`` differs from its stamp or its bytes from the SHA-256 recorded at its build; the stamp is
    written after the target is in place. An :class:`fmikit.trust.UntrustedBuildError` if the target or
    a folder above it could be changed by another user."""
    target = Path(target)
    digest = source_digest(sources, options)
    make_dirs(target.parent)
    check_trusted(target, what)
    if is_current(target, digest):
        return target
    rebuild(target, digest, build_fn, executable, what)
    check_trusted(target, what)
    return target


def build_on_purpose(out: os.PathLike | str | None, name: str, sources: Iterable[os.PathLike | str],
                     build_fn: Callable[[Path], object], options: Mapping | None = None,
                     what: str = "built file") -> Path:
    """Build now what a ``build-*`` command asks for: at ``out``, or by default as ``name`` in the build folder
    the runs use (:func:`fmikit.locations.default_build_dir`), stamped there so that the runs use it."""
    from .locations import default_build_dir

    default = default_build_dir() / name
    target = Path(out) if out is not None else default
    try:
        if os.path.abspath(target) == os.path.abspath(default):
            return rebuild(target, source_digest(sources, options), build_fn, what=what)
        make_dirs(target.parent)
        build_fn(target)
        set_mode(target)  # 0644 (its new folders 0755) whatever the umask, as in the build folder
    except OSError as e:  # --out /proc/x: one line, not a traceback
        raise FMUBuildError(f"{target}: cannot write the {what} ({e.strerror or e})") from None
    return target


def checked_once(cache: dict, key, build) -> Path:
    """``build()`` (which checks a built artefact's stamp and rebuilds it if needed) once per process per
    ``key`` while the file it returned keeps its size and modification time; then the cached path."""
    got = cache.get(key)
    if got is not None:
        try:
            st = got[0].stat()
            if (st.st_size, st.st_mtime_ns) == got[1]:
                return got[0]
        except OSError:
            pass
    path = Path(build())
    st = path.stat()
    cache[key] = (path, (st.st_size, st.st_mtime_ns))
    return path
