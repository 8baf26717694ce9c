"""``quadcosim view``: one self-contained, interactive HTML page of results, opened without any network.

* :mod:`.sources` -- what a folder is (a run, a sweep, the paper report, the controller benchmark) and its
  content as plain data (:func:`~cosim.viz.view.sources.load`); units from the FMU's modelDescription;
* :mod:`.markdown` -- REPORT.md / README.md to escaped HTML with their figures embedded;
* :mod:`.page` -- the HTML file: plotly.js read from the installed ``plotly`` package, the data packed as
  gzip + base64 inside the page, written atomically (never over a file the viewer did not write);
* ``app.js`` / ``app.css`` -- the page's own script and style (decimation, linked time plots, the flight
  replay drawn with :func:`cosim.viz.drawing.vehicle_outline`, the sweep map, the report and benchmark).

The page's layout, how it decimates and why plotly: docs/viewer.md. It reads results and never imports
``analysis`` or ``rl``: the report's ``values.json`` is read as JSON.
"""

from __future__ import annotations

from pathlib import Path

from fmikit.locations import RUNS

__all__ = ["default_out", "view"]


def default_out(paths) -> Path:
    """runs/view/<folder name>[-and-N-more].html for the first folder given."""
    first = Path(paths[0]).resolve()
    name = first.name or "view"
    if len(paths) > 1:
        name += f"-and-{len(paths) - 1}-more"
    return RUNS / "view" / f"{name}.html"


def view(paths, out=None) -> tuple[Path, dict]:
    """Write the page of ``paths`` (folders) to ``out`` (default :func:`default_out`); return (path, content)."""
    from .page import check_out_file, write_page
    from .sources import load

    target = Path(out) if out is not None else default_out(paths)
    check_out_file(target)  # said before reading anything large
    content = load(paths)
    return write_page(content, target), content
