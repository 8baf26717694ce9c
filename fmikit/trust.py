"""Trusting what the project built: an artefact is loaded only from folders nobody else can write.

A built FMU or the compiled stepping loop's shared library is code the project then runs (the FMU's
binary is loaded into the process). Its stamp (:mod:`fmikit.stamp`) says which sources it was built
from, but anyone able to write the build folder could put another file (and another stamp) there.
So, like ``ssh`` with its keys, an artefact is trusted only when:

* it and every folder on its path (up to ``/``) belong to this user or to root, and none of them is
  writable by the group or by others; a world-writable folder with the sticky bit (``/tmp``) is
  allowed as an ancestor, since nobody else can rename or remove what this user made in it;
* its own bytes match the SHA-256 recorded when it was built (:func:`fmikit.stamp.ensure_built`
  records it in ``<artefact>.sha256``; a mismatch, a truncated file for instance, means a rebuild).

Artefacts are written with fixed modes (0644 for FMUs and stamps, 0755 for shared libraries) and build
folders the project creates get 0755, whatever the umask: under ``umask 000`` nothing it loads is
writable by others. Systems without POSIX owners (Windows) skip the owner and mode checks.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import FMUBuildError

FILE_MODE = 0o644
EXEC_MODE = 0o755
DIR_MODE = 0o755


class UntrustedBuildError(FMUBuildError):
    """A built artefact lies where another user could have replaced it."""


def _posix() -> bool:
    return hasattr(os, "getuid")


def _problem(p: Path, st: os.stat_result, uid: int) -> str | None:
    if st.st_uid not in (uid, 0):
        return f"{p} belongs to another user (uid {st.st_uid})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        if stat.S_ISDIR(st.st_mode) and st.st_mode & stat.S_ISVTX and st.st_uid == 0:
            return None  # /tmp-like: others cannot rename or remove this user's entries
        return f"{p} is writable by {'others' if st.st_mode & stat.S_IWOTH else 'its group'} " \
               f"(mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def untrusted_reason(path: os.PathLike | str) -> str | None:
    """Why the file (or folder) ``path`` and the folders above it cannot be trusted; None if they can.

    A missing ``path`` is judged by its nearest existing folder (it would be created there); a link by
    who may change it and by what it points to."""
    if not _posix():
        return None
    uid = os.getuid()
    p = Path(os.path.abspath(path))
    while True:
        try:
            st = os.lstat(p)
        except FileNotFoundError:
            st = None
        except OSError as e:
            return f"{p} cannot be inspected ({e.strerror})"
        if st is not None:
            if stat.S_ISLNK(st.st_mode):  # its owner may change it; then what it points to
                why = (f"{p} is a link of another user (uid {st.st_uid})" if st.st_uid not in (uid, 0)
                       else untrusted_reason(os.path.realpath(p)))
            else:
                why = _problem(p, st, uid)
            if why:
                return why
        if p.parent == p:
            return None
        p = p.parent


def check_trusted(path: os.PathLike | str, what: str = "built file") -> Path:
    """``path`` as a Path; an :class:`UntrustedBuildError` (with the fix) if it is not trusted."""
    why = untrusted_reason(path)
    if why:
        raise UntrustedBuildError(
            f"refusing to use the {what} {path}: {why}; another user could have replaced it. Make the folder "
            "yours and not writable by others (chmod go-w), or choose another build folder "
            "(QUADCOSIM_BUILD_DIR)")
    return Path(path)


def make_dirs(folder: os.PathLike | str) -> Path:
    """Create ``folder`` and its missing parents with mode 0755 (whatever the umask); return it."""
    folder = Path(folder)
    missing = []
    p = folder
    while not p.exists() and p.parent != p:
        missing.append(p)
        p = p.parent
    folder.mkdir(parents=True, exist_ok=True)
    for d in reversed(missing):
        try:
            os.chmod(d, DIR_MODE)
        except OSError:
            pass
    return folder


def set_mode(path: os.PathLike | str, executable: bool = False) -> None:
    """Give a written artefact its fixed mode (0755 or 0644), whatever the umask."""
    os.chmod(path, EXEC_MODE if executable else FILE_MODE)


__all__ = ["UntrustedBuildError", "check_trusted", "make_dirs", "set_mode", "untrusted_reason"]
