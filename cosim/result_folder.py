"""Result folders: recognising this project's own result, the atomic switch of a new folder into
place, cleaning what killed saves left, and the umask's file mode (the rules: :mod:`cosim.result`)."""

from __future__ import annotations

import contextlib
import errno
import functools
import hashlib
import json
import os
import re
import secrets
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

from fmikit.errors import QuadcosimError

METADATA_JSON = "metadata.json"
#: the marker of a result folder's metadata.json ("format") and its schema version ("format_version")
RESULT_FORMAT = "quadcosim-result"
RESULT_FORMAT_VERSION = 1
#: the temporary siblings of a result folder DIR: DIR.tmp-<pid>-<8 hex> (new), DIR.old-<pid>-<8 hex> (aside)
_SIBLING = re.compile(r"^(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>[0-9]+)-[0-9a-f]{8}$")


class ResultError(QuadcosimError, ValueError):
    """A result folder is missing, incomplete or corrupted."""


def current_umask() -> int:
    """The process's umask (read from /proc where there is one, without changing it)."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)  # no /proc: the classic read (not thread-safe, but only briefly changed)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a new file gets from ``open()``: 0o666 without the umask's bits."""
    return 0o666 & ~current_umask()


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ------------------------------------------------------------ result folders
def _read_metadata(d: Path):
    try:
        meta = json.loads((d / METADATA_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def _listed_files(meta) -> dict | None:
    files = meta.get("files")
    if not isinstance(files, dict) or not all(
            isinstance(k, str) and Path(k).name == k and k not in ("", ".", "..", METADATA_JSON)
            and isinstance(v, str) and re.fullmatch(r"[0-9a-f]{64}", v) for k, v in files.items()):
        return None
    return files


def folder_entries(d: Path) -> tuple[list[str] | None, str | None]:
    """(the sorted names in folder ``d``, None), or (None, why it cannot be listed); ([], None) if absent."""
    try:
        return sorted(p.name for p in d.iterdir()), None
    except FileNotFoundError:
        return [], None
    except NotADirectoryError:
        return None, "is not a folder"
    except OSError as e:
        return None, f"cannot be listed ({e.strerror})"


def foreign_problem(directory) -> str | None:
    """Why ``directory`` is not this project's to replace, or None (absent, empty, or our result)."""
    d = Path(directory)
    entries, problem = folder_entries(d)
    if not entries:
        return problem
    if METADATA_JSON not in entries:
        shown = ", ".join(entries[:3]) + (f" and {len(entries) - 3} more" if len(entries) > 3 else "")
        return f"holds files that are not a quadcosim result ({shown}; no {METADATA_JSON})"
    meta = _read_metadata(d)
    files = _listed_files(meta) if meta is not None else None
    marked = meta is not None and meta.get("format") == RESULT_FORMAT \
        and isinstance(meta.get("format_version"), int)
    legacy = meta is not None and "format" not in meta and {"complete", "error"} <= set(meta)
    if files is None or not (marked or legacy):
        return f"its {METADATA_JSON} was not written by quadcosim (no \"format\": \"{RESULT_FORMAT}\" " \
               "with the files it lists)"
    # ours: metadata, the files it lists, and the temporary files of an atomic write of them
    others = [e for e in entries if e != METADATA_JSON and e not in files
              and not any(e.startswith(f".{f}.") and e.endswith(".tmp") for f in (*files, METADATA_JSON))]
    if others:
        shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
        return f"holds files its {METADATA_JSON} does not list ({shown})"
    for name, digest in files.items():
        p = d / name
        if not p.is_file() or p.is_symlink():
            if not p.exists() and not p.is_symlink():
                continue  # listed but gone: nothing to protect
            return f"{name} is not the file quadcosim wrote (a folder or a link)"
        if _sha256_file(p) != digest:
            return f"{name} was changed after quadcosim wrote it (its checksum differs from {METADATA_JSON})"
    return None


def check_result_folder(directory) -> Path:
    """Raise a :class:`ResultError` if saving a result to ``directory`` would replace foreign files."""
    d = Path(directory)
    problem = foreign_problem(_real(d))
    if problem:
        raise ResultError(f"{d}: {problem}; quadcosim only replaces its own results: move these files away "
                          "or choose another --out")
    return d


def _real(d: Path) -> Path:
    """``d`` with its links resolved (the switch renames the real folder, not a link to it)."""
    return Path(os.path.realpath(d))


def pid_alive(pid: int) -> bool:
    """True if a process with this PID runs (this one included; another user's counts too)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: somebody else's live process
        return True
    return True


def _siblings(target: Path):
    """The temporary siblings of ``target`` left by saves: (path, kind, pid)."""
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return []
    out = []
    for p in entries:
        m = _SIBLING.match(p.name)
        if m and m.group("name") == target.name and p.is_dir() and not p.is_symlink():
            out.append((p, m.group("kind"), int(m.group("pid"))))
    return out


def _recover(target: Path) -> None:
    """Put back an old result renamed aside by a save that was killed (the no-exchange fallback)."""
    if target.exists() or target.is_symlink():
        return
    for p, kind, pid in _siblings(target):
        if kind == "old" and not pid_alive(pid) and foreign_problem(p) is None:
            with contextlib.suppress(OSError):
                os.rename(p, target)
                return


def _remove_stale(target: Path) -> None:
    """Remove what killed saves to ``target`` left: ``tmp`` folders (and ``old`` ones once DIR is back)."""
    for p, kind, pid in _siblings(target):
        if pid_alive(pid):
            continue
        if kind == "tmp":
            shutil.rmtree(p, ignore_errors=True)
        elif target.exists() and foreign_problem(p) is None:
            _remove_own(p)


def _remove_own(d: Path) -> None:
    """Remove a result folder this project wrote: the files its metadata lists, the metadata, the folder.

    Anything else found in it stays (with the folder), and is said on stderr."""
    meta = _read_metadata(d) or {}
    for name in (*(_listed_files(meta) or {}), METADATA_JSON):
        with contextlib.suppress(FileNotFoundError):
            (d / name).unlink()
    for p in d.glob(".*.tmp"):  # atomic_write's temporary files of listed files (older saves)
        with contextlib.suppress(OSError):
            p.unlink()
    try:
        d.rmdir()
    except OSError:
        print(f"kept {d}: it holds files that are not part of the result saved there", file=sys.stderr)


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


@functools.lru_cache(maxsize=1)
def _renameat2():
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2  # glibc >= 2.28
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


def exchange(a: Path, b: Path) -> bool:
    """Swap the folders ``a`` and ``b`` in one atomic step; False where the system cannot."""
    import ctypes

    fn = _renameat2()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _switch(new: Path, target: Path) -> None:
    """Put the complete folder ``new`` at ``target``; remove the old result that was there."""
    try:
        os.rename(new, target)  # target absent (or an empty folder): atomic
        _fsync_dir(target.parent)
        return
    except OSError as e:
        if e.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise
    problem = foreign_problem(target)  # checked again: the folder may have changed during the run
    if problem:
        raise ResultError(f"{target}: {problem}; quadcosim only replaces its own results: move these files "
                          "away or choose another --out")
    if exchange(new, target):
        _fsync_dir(target.parent)
        _remove_own(new)  # the old result, now in the temporary folder
        return
    aside = target.parent / f"{target.name}.old-{os.getpid()}-{secrets.token_hex(4)}"
    os.rename(target, aside)
    try:
        os.rename(new, target)
    except BaseException:
        os.rename(aside, target)
        raise
    _fsync_dir(target.parent)
    _remove_own(aside)


def _write_file(path: Path, write: Callable[[Path], None]) -> str:
    """``write(path)``, then the umask's mode, fsync; return the file's sha256."""
    write(path)
    os.chmod(path, file_mode())
    with path.open("rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
        os.fsync(f.fileno())
    return digest
