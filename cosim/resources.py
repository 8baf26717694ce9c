"""The project's data files, in a source checkout and in an installed wheel alike.

The scenarios (``scenarios/``: the paper's cases, the report's, the sweeps, the examples and their CSV tables) and
the committed PPO policies (``results/ppo/policy``, ``results/ppo/robust/policy``) are shipped in the wheel as
package data under ``cosim/data/`` (copied there by ``setup.py`` at build time) and read with
:mod:`importlib.resources`. In a source checkout (editable install) there is no ``cosim/data/``: the files are read
where they are committed.

:func:`resolve_input` lets the documented command lines work from any folder: a path the user gave that does not
exist, relative and starting with ``scenarios/`` or one of the committed policy folders, is taken from the
shipped data (``quadcosim sweep scenarios/sweeps/gain_tuning.yaml`` from an empty folder runs the shipped sweep).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from fmikit.locations import source_root

#: committed policy folders: path in the source tree -> name under cosim/data/policies/
POLICIES = {"results/ppo/policy": "ppo", "results/ppo/robust/policy": "ppo_robust",
            "results/ppo/track/policy": "ppo_track"}


def _packaged(*parts: str) -> Path | None:
    try:
        base = resources.files("cosim") / "data"
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - cosim is always importable here
        return None
    path = Path(str(base.joinpath(*parts)))
    return path if path.exists() else None


def scenario_root() -> Path:
    """The folder of the scenarios (``scenarios/`` of the checkout, or the wheel's copy)."""
    packaged = _packaged("scenarios")
    if packaged is not None:
        return packaged
    root = source_root()
    if root is not None and (root / "scenarios").is_dir():
        return root / "scenarios"
    raise FileNotFoundError("the quadcosim scenarios are neither installed (cosim/data/scenarios) nor in a "
                            "source checkout: reinstall the package")


def scenario_path(name: str) -> Path:
    """A shipped scenario by its path relative to ``scenarios/`` (e.g. ``'paper/step_xy.yaml'``)."""
    return scenario_root() / name


def policy_dir(source_path: str = "results/ppo/policy") -> Path:
    """A committed policy folder by its path in the source tree (the checkout's, or the wheel's copy)."""
    return _shipped(source_path, f"policy {source_path}", "policies", POLICIES[source_path])


def _shipped(source_path: str, what: str, *packaged: str) -> Path:
    """The wheel's copy ``cosim/data/<packaged>`` of a committed file or folder, or the checkout's."""
    path = _packaged(*packaged)
    if path is not None:
        return path
    root = source_root()
    if root is not None:
        return root / source_path
    raise FileNotFoundError(f"the committed {what} is not installed: reinstall the package")


#: committed result files the commands read (the random goals of the PPO evaluation): source path -> name under
#: cosim/data/
RESULT_FILES = {"results/ppo/evaluation.json": "ppo/evaluation.json"}


def result_file(source_path: str = "results/ppo/evaluation.json") -> Path:
    """A committed result file by its path in the source tree (the checkout's, or the wheel's copy)."""
    return _shipped(source_path, source_path, *RESULT_FILES[source_path].split("/"))


def resolve_input(path: os.PathLike | str) -> Path:
    """``path`` if it exists (or is absolute, or names no shipped file); else the shipped copy it names."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    posix = p.as_posix().rstrip("/")
    for source, _name in sorted(POLICIES.items(), key=lambda kv: -len(kv[0])):
        if posix == source or posix.startswith(source + "/"):
            try:
                shipped = policy_dir(source) / posix[len(source):].lstrip("/")
            except FileNotFoundError:
                return p
            return shipped if shipped.exists() else p
    if p.parts and p.parts[0] == "scenarios":
        try:
            shipped = scenario_root().joinpath(*p.parts[1:])
        except FileNotFoundError:
            return p
        return shipped if shipped.exists() else p
    return p


def _within(path: str, folder: Path) -> str | None:
    """``path`` (absolute, normalised) relative to ``folder`` as a POSIX path, or None when it is not below it."""
    base = os.path.abspath(folder)
    if path == base or path.startswith(base.rstrip(os.sep) + os.sep):
        return Path(os.path.relpath(path, base)).as_posix()
    return None


def recorded_path(path: os.PathLike | str) -> str:
    """How a record names an input file or folder: never by an absolute path (a record committed or shared
    says nothing of the machine, the user or where the package is installed).

    The inverse of :func:`resolve_input`: a shipped scenario or committed policy (the checkout's or the wheel's
    copy) by the name the documented commands give it (``scenarios/...``, ``results/ppo/policy``); anything else
    relative to the working folder (``..`` where it lies outside it). Normalised (``a/../b`` is ``b``)."""
    p = os.path.abspath(path)
    named = []
    try:
        named.append(("scenarios", scenario_root()))
    except FileNotFoundError:
        pass
    for source in POLICIES:
        try:
            named.append((source, policy_dir(source)))
        except FileNotFoundError:
            pass
    for name, folder in sorted(named, key=lambda nf: -len(str(nf[1]))):  # the deepest folder first
        rel = _within(p, folder)
        if rel is not None:
            return name if rel == "." else f"{name}/{rel}"
    try:
        return Path(os.path.relpath(p, os.getcwd())).as_posix()
    except ValueError:  # another drive (Windows): no relative path exists
        return Path(p).as_posix()


__all__ = ["POLICIES", "policy_dir", "recorded_path", "resolve_input", "scenario_path", "scenario_root"]
