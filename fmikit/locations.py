"""Where the project's files are: the source checkout (if any) and the FMU build folder.

* :func:`source_root`: the folder holding ``pyproject.toml`` when the packages run from a source checkout
  (an editable install or ``PYTHONPATH``), else ``None`` (an installed wheel).
* :func:`default_build_dir`: where FMUs are built when no path is given. ``$QUADCOSIM_BUILD_DIR`` if set;
  else the checkout's ``build/`` folder; else (an installed wheel) a per-user cache,
  ``$XDG_CACHE_HOME/quadcosim/build`` (``~/.cache/quadcosim/build``; ``%LOCALAPPDATA%\\quadcosim\\build`` on
  Windows). Never a folder inside site-packages.
* :data:`RUNS`: the folder (``runs/``, relative to the current folder) commands write to without ``--out``;
  committed results are only written where ``--out`` says (``scripts/main.sh``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ENV_BUILD_DIR = "QUADCOSIM_BUILD_DIR"
#: where commands write when no --out is given (relative to the current folder; git-ignored in the checkout)
RUNS = Path("runs")
_HERE = Path(__file__).resolve()
_PACKAGE_PARENT = _HERE.parents[1]


def source_root() -> Path | None:
    """The source checkout the packages are imported from, or None when they are installed."""
    root = _PACKAGE_PARENT
    if (root / "pyproject.toml").is_file() and (root / _HERE.parent.name / _HERE.name).is_file():
        return root
    return None


def user_cache_dir() -> Path:
    """The per-user cache folder of quadcosim (not created here)."""
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"]) / "quadcosim"
    base = os.environ.get("XDG_CACHE_HOME") or ""
    return (Path(base) if os.path.isabs(base) else Path.home() / ".cache") / "quadcosim"


def default_build_dir() -> Path:
    """Where FMUs are built by default: $QUADCOSIM_BUILD_DIR, the checkout's build/ or the user cache."""
    env = os.environ.get(ENV_BUILD_DIR)
    if env:
        return Path(env).expanduser()
    root = source_root()
    if root is not None:
        return root / "build"
    return user_cache_dir() / "build"


__all__ = ["ENV_BUILD_DIR", "RUNS", "default_build_dir", "source_root", "user_cache_dir"]
