"""Which plotly.js bundle a page carries: the smallest one of the same plotly.js release that has its trace types.

Opening a self-contained plotly page costs, before anything is drawn, the browser's compiling of the whole
library inline in it: for the full ``plotly.min.js`` (4.8 MB, every trace type: maps, 3-D, geo...) that is
most of the time to interactive (docs/viewer.md, "Performance"). plotly.js publishes *partial bundles* of the
same release with fewer trace types; a page that needs only ``scatter`` compiles 1.2 MB instead. They are
``dist/plotly-<name>.min.js`` of the npm package ``plotly.js`` (MIT), fetched by the ordinary npm client
(``npm pack``: the tarball only) beside the FMU builds, into ``<build dir>/plotly-dist``
(:func:`fmikit.locations.default_build_dir`) by ``scripts/plotly_bundles.sh`` (run by ``scripts/bootstrap.sh``
when npm is there); nothing is vendored into this repository. A partial bundle is used only when its header names the same plotly.js version
as the ``plotly.min.js`` of the installed Python package (so a page never depends on which bundle it got);
without them the page carries the full bundle and works the same, only opens slower.
"""

from __future__ import annotations

import functools
import importlib.util
import re
from pathlib import Path

from fmikit.locations import default_build_dir

__all__ = ["PARTIAL_BUNDLES", "bundle_dir", "choose", "library", "plotly_js", "trace_types", "version_of"]

#: plotly.js's partial bundles (lib/index-<name>.js of its release), smallest first, with their trace types
PARTIAL_BUNDLES = (
    ("basic", frozenset({"scatter", "bar", "pie"})),
    ("gl2d", frozenset({"scatter", "scattergl", "splom", "parcoords"})),
    ("cartesian", frozenset({"scatter", "bar", "box", "heatmap", "histogram", "histogram2d",
                             "histogram2dcontour", "contour", "scatterternary", "violin", "image", "pie"})),
)
#: a sweep with more points than this draws them with WebGL (``scattergl``; app.js SCATTERGL_ABOVE)
SCATTERGL_ABOVE = 5000
#: the first comment of a bundle: "plotly.js v4.1.1" or "plotly.js (basic - minified) v4.1.1"
_VERSION = re.compile(rb"plotly\.js (?:\([^)\n]*\) )?v(\d+\.\d+\.\d+\S*)")


def version_of(js: bytes) -> str | None:
    """The plotly.js version named in a bundle's leading comment, or None."""
    m = _VERSION.search(js[:400])
    return m.group(1).decode("ascii") if m else None


def plotly_js() -> bytes:
    """plotly.min.js of the installed ``plotly`` package (the ``view`` extra): every trace type."""
    from .sources import ViewError

    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("No module named 'plotly'", name="plotly")
    for folder in spec.submodule_search_locations:
        f = Path(folder) / "package_data" / "plotly.min.js"
        if f.is_file():
            return f.read_bytes()
    raise ViewError("the installed plotly package has no package_data/plotly.min.js (reinstall plotly)")


def bundle_dir() -> Path:
    """Where scripts/plotly_bundles.sh installs the partial bundles (npm's --prefix)."""
    return default_build_dir() / "plotly-dist"


def _partial_file(name: str) -> Path:
    return bundle_dir() / f"plotly-{name}.min.js"


def trace_types(content: dict) -> frozenset:
    """The plotly trace types the page of ``content`` may draw (app.js draws nothing else)."""
    kind = content["kind"]
    if kind == "benchmark":
        return frozenset({"bar", "box"})
    if kind == "sweep":
        types = {"scatter"}  # a kept trajectory's time plots; the scatter of a small sweep
        if len(content.get("status") or ()) > SCATTERGL_ABOVE:
            types.add("scattergl")
        if len(content.get("fields") or ()) == 2:
            types.add("heatmap")  # two fields may form a full grid
        return frozenset(types)
    return frozenset({"scatter"})  # a run's time plots and replay; the report's comparison


@functools.lru_cache(maxsize=8)
def _read(name: str, stamp) -> bytes:
    return plotly_js() if name == "plotly" else _partial_file(name).read_bytes()


def _stamp(path: Path):
    try:
        s = path.stat()
        return (s.st_size, s.st_mtime_ns)
    except OSError:
        return None


def choose(types) -> str:
    """The smallest installed bundle of the installed plotly.js version with every type in ``types``:
    ``"basic"``, ``"gl2d"``, ``"cartesian"`` or ``"plotly"`` (the full bundle)."""
    full_version = None
    for name, has in PARTIAL_BUNDLES:
        if not set(types) <= has:
            continue
        stamp = _stamp(_partial_file(name))
        if stamp is None:
            continue
        if full_version is None:
            full_version = version_of(_read("plotly", None))
        if full_version is not None and version_of(_read(name, stamp)) == full_version:
            return name
    return "plotly"


def library(content: dict) -> tuple[str, bytes]:
    """(bundle name, its bytes) for the page of ``content``."""
    name = choose(trace_types(content))
    return name, _read(name, None if name == "plotly" else _stamp(_partial_file(name)))
