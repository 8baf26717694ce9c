"""Up-front checks of the output paths the command line is given (``--out``).

A command checks its output path *before* it works (a report or a paper run takes minutes), so
that a path that is a file, lies under a file, or is not writable (permissions or a read-only
file system) is one message naming the option and the path (exit code 2 from the command
line), not a traceback after the work. The checks create nothing: the commands create their
folders themselves, the way they write their results.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import QuadcosimError


class OutPathError(QuadcosimError, ValueError):
    """An output path (``--out``) cannot be written."""


def _not_writable(folder: Path) -> str | None:
    """Why files cannot be created in the existing ``folder`` (None if they can)."""
    try:
        if os.statvfs(folder).f_flag & os.ST_RDONLY:
            return "is on a read-only file system"
    except OSError as e:
        return f"cannot be inspected ({e.strerror})"
    if not os.access(folder, os.W_OK | os.X_OK):
        return "is not writable"
    return None


def _existing_ancestor(path: Path) -> Path:
    anc = path.absolute().parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    return anc


def check_out_folder(path, option: str = "--out") -> Path:
    """``path`` as a Path if it is (or can be created as) a writable folder; else OutPathError."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise OutPathError(f"{option}: {str(p)!r} exists and is not a folder")
        why = _not_writable(p)
        if why:
            raise OutPathError(f"{option}: {str(p)!r} {why}")
        return p
    anc = _existing_ancestor(p)
    if not anc.is_dir():
        raise OutPathError(f"{option}: cannot create {str(p)!r}: {str(anc)!r} is not a folder")
    why = _not_writable(anc)
    if why:
        raise OutPathError(f"{option}: cannot create {str(p)!r}: {str(anc)!r} {why}")
    return p


def check_out_file(path, option: str = "--out") -> Path:
    """``path`` as a Path if a file can be written there (its folder existing or creatable); else OutPathError."""
    p = Path(path)
    if p.is_dir():
        raise OutPathError(f"{option}: {str(p)!r} is a folder (expected a file path)")
    parent = p.absolute().parent
    if parent.exists() and not parent.is_dir():
        raise OutPathError(f"{option}: cannot create {str(p)!r}: {str(p.parent)!r} is not a folder")
    check_out_folder(parent, option)
    if p.exists() and not os.access(p, os.W_OK):
        raise OutPathError(f"{option}: {str(p)!r} is not writable")
    return p


def _shown(names) -> str:
    names = sorted(names)
    return ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def claim_out_folder(path, what: str, signature, partial=(), option: str = "--out") -> Path:
    """``path`` checked as :func:`check_out_folder` does, and refused (:class:`OutPathError`) unless writing
    ``what``'s files there replaces only quadcosim's own earlier output: the folder is absent or empty,
    holds the ``signature`` files of an earlier ``what`` (regular files, not links: then only the files this
    command writes are replaced, anything else stays), or holds nothing but files matching the ``partial``
    patterns (``fnmatch``, what an interrupted ``what`` leaves before its signature). The same rule as
    ``run`` (:mod:`cosim.result`) for the commands that write several files into one folder."""
    import fnmatch

    p = check_out_folder(path, option)
    try:
        entries = [e.name for e in os.scandir(p)]
    except FileNotFoundError:
        return p
    except OSError as e:
        raise OutPathError(f"{option}: {str(p)!r} cannot be listed ({e.strerror})") from None
    if not entries:
        return p
    if signature and all((p / s).is_file() and not (p / s).is_symlink() for s in signature):
        return p
    foreign = [e for e in entries if not any(fnmatch.fnmatchcase(e, pat) for pat in (*partial, ".*.tmp"))]
    if not foreign:
        return p
    missing = f"; no {', '.join(signature)}" if signature else ""
    raise OutPathError(f"{option}: {str(p)!r} holds files that are not an earlier {what} of quadcosim "
                       f"({_shown(foreign)}{missing}); quadcosim only replaces its own results: "
                       f"move these files away or choose another {option}")
