"""An FMU's files before an instance exists: :func:`_open_fmu` (checked, extracted, its model description) and
:func:`binary_problem` (the one message for a binary fmpy cannot load), used by :mod:`fmikit.runtime`."""

from __future__ import annotations

import shutil
from pathlib import Path

from .errors import SimulationError


def _open_fmu(path: Path, unzip_dir=None):
    """(extracted folder, the folder if it is ours to remove, model description) of an FMU.

    A ``.fmu`` file is checked and extracted by :func:`fmikit.archive.safe_extract` into a new
    folder with a safe path (fmpy never extracts it); a folder is used as it is if its path is
    safe for the FMU's resource URI. Every refusal is a :class:`SimulationError`.
    """
    from .archive import ArchiveError, is_safe_path, read_model_description, safe_extract

    if not path.exists():
        raise SimulationError(f"{path}: no such FMU")
    own = None
    try:
        if unzip_dir is None and not path.is_dir():
            own = safe_extract(path, kind="fmu")
        folder = Path(unzip_dir) if unzip_dir is not None else (own or path)
        if not is_safe_path(folder.resolve()):
            raise SimulationError(f"{folder}: the FMU folder's path holds characters other than A-Z a-z 0-9 . _ "
                                  "- ~ / and spaces; the FMU gets it as a file URI and pythonfmu's wrapper crashes "
                                  "on escapes: give the .fmu file or move the folder")
        md = read_model_description(folder)
        if md.coSimulation is None:
            raise SimulationError(f"{path}: the FMU does not support co-simulation")
    except ArchiveError as e:
        if own:
            shutil.rmtree(own, ignore_errors=True)
        member = f"member {e.member!r}: " if e.member is not None else ""
        raise SimulationError(f"FMU {path}: {member}{e.problem}") from None
    except BaseException:
        if own:
            shutil.rmtree(own, ignore_errors=True)
        raise
    return str(folder), (str(own) if own else None), md


def binary_problem(path, unzip_dir, md, error: BaseException) -> str:
    """What is wrong with an FMU whose binary fmpy cannot load (missing, another platform, empty, not a
    shared library of the FMI functions): the one message of every such failure."""
    from fmpy import platform, sharedLibraryExtension

    name = Path(path).name
    ident = (md.coSimulation.modelIdentifier if md.coSimulation is not None else None) or "?"
    binaries = Path(unzip_dir) / "binaries"
    have = sorted(p.name for p in binaries.iterdir() if p.is_dir()) if binaries.is_dir() else []
    lib = binaries / platform / f"{ident}{sharedLibraryExtension}"
    if not lib.is_file():
        has = f"it has binaries for {', '.join(have)}" if have else "it has no binaries at all"
        return f"FMU {name}: no binary for this platform ({platform}: binaries/{platform}/{lib.name}); {has}"
    if lib.stat().st_size == 0:
        return f"FMU {name}: its binary binaries/{platform}/{lib.name} is empty (0 bytes)"
    text = (str(error).strip().splitlines() or [type(error).__name__])[0][:300]
    return f"FMU {name}: its binary binaries/{platform}/{lib.name} cannot be loaded as an FMI library ({text})"


__all__ = ["binary_problem"]
