"""Staging folders beside an output that a killed build does not leave behind for good.

A build stages its files in a hidden folder beside its output (``.NAME.stage-XXXX``: the same file system,
so the result is moved into place, and removed on errors, Ctrl-C and SIGTERM). A ``kill -9`` removes
nothing, so every staging folder holds a lock file locked (``flock``) by the process that made it for as long
as it lives: the kernel releases the lock when that process dies, however it dies. Each build of an output
first removes the staging folders of earlier builds of the same output whose lock nobody holds any more (their
builder is dead), and only those: a folder without the lock file (not ours, or being made) or whose lock is
held (a build running now) is left alone.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

#: the lock file every staging folder holds (made as LOCK_TMP, locked, then renamed: never unlocked under its name)
LOCK = ".quadcosim-stage.lock"
LOCK_TMP = LOCK + ".new"


def _prefix(out: Path) -> str:
    return f".{out.name}.stage-"


def _locked_by_nobody(lock: Path) -> bool:
    """True when no process holds ``lock`` (then this process holds it until the returned check ends)."""
    import fcntl

    try:
        fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False  # held: its build is alive
    finally:
        os.close(fd)
    return True


def remove_stale_stagings(out: os.PathLike | str) -> list[Path]:
    """Remove the staging folders of ``out`` left by dead builds (see the module docstring); the removed ones."""
    out = Path(out)
    try:
        import fcntl  # noqa: F401 - (no flock: nothing can be told stale, nothing is removed)

        entries = list(out.parent.iterdir()) if out.parent.is_dir() else []
    except (ImportError, OSError):
        return []
    removed = []
    for entry in entries:
        if not entry.name.startswith(_prefix(out)) or entry.is_symlink() or not entry.is_dir():
            continue
        lock = entry / LOCK
        if lock.is_symlink() or not lock.is_file() or not _locked_by_nobody(lock):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


@contextlib.contextmanager
def staging_folder(out: os.PathLike | str):
    """A new staging folder beside ``out`` (yielded as a Path), locked while this process lives and removed
    when the block ends; stale ones of ``out`` are removed first."""
    out = Path(out)
    remove_stale_stagings(out)
    fd = None
    try:
        with tempfile.TemporaryDirectory(prefix=_prefix(out), dir=out.parent) as td:
            fd = _hold_lock(Path(td))
            yield Path(td)
    finally:  # (unlocked only once the folder is gone: no cleaner takes a folder being removed)
        if fd is not None:
            os.close(fd)


def _hold_lock(stage: Path) -> int | None:
    """Lock ``stage``'s lock file for this process's life (the open descriptor; None where flock is missing)."""
    try:
        import fcntl
    except ImportError:
        return None
    fd = os.open(stage / LOCK_TMP, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.rename(stage / LOCK_TMP, stage / LOCK)  # (locked before it has the name the cleaner looks for)
    except BaseException:
        os.close(fd)
        raise
    return fd
