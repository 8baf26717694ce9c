"""One self-contained HTML file: plotly.js, the viewer's script and style, and the data, all inline.

The page makes no request when it is opened (no CDN, no font, no image file: figures are data URIs).
Three blocks of base64 text inside ``<script type="application/octet-stream">`` elements, each gzip
data, unpacked by the browser's own ``DecompressionStream``:

* ``qv-lib``: plotly.js, the smallest bundle of the installed release with the page's trace types
  (:mod:`.bundles`: a partial bundle of 1.2-1.5 MB when installed, else ``plotly.min.js`` of the ``plotly``
  Python package, 4.8 MB, 2.0 MB packed; its name in ``data-bundle``) -- nothing is vendored;
* ``qv-json``: the page's content as JSON; each float array in it is a reference ``{"$a": k}``;
* ``qv-bin``: the float arrays, little-endian float64 with their bytes shuffled (all first bytes of the
  array, then all second bytes, ...) before gzip, which packs simulation data about twice as well.

The file starts with :data:`MARKER` (a ``<meta name="generator">``): an existing file at ``--out`` is
replaced only if it carries it (an earlier viewer output), atomically (:func:`cosim.result.atomic_write_text`).
"""

from __future__ import annotations

import base64
import functools
import gzip
import html
import json
from pathlib import Path

import numpy as np

from . import bundles
from .markdown import to_html
from .sources import ViewError, vehicle_columns

HERE = Path(__file__).resolve().parent
#: the first line of every page this viewer writes (what --out may replace)
MARKER = '<meta name="generator" content="quadcosim view">'
PAGE_FORMAT = 1


class _Packer:
    """Collects float arrays out of the content: each becomes ``{"$a": k}`` in the JSON."""

    def __init__(self):
        self.chunks, self.meta, self.offset = [], [], 0

    def array(self, a) -> dict:
        a = np.ascontiguousarray(np.asarray(a, dtype="<f8"))
        raw = a.view(np.uint8).reshape(-1, 8).T.tobytes()  # byte-shuffled
        self.chunks.append(raw)
        self.meta.append([self.offset, int(a.size)])
        self.offset += len(raw)
        return {"$a": len(self.meta) - 1}

    def walk(self, v):
        if isinstance(v, np.ndarray):
            return self.array(v)
        if isinstance(v, dict):
            return {str(k): self.walk(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [self.walk(x) for x in v]
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            return v.item()
        return v


def _b64gz(data: bytes, level: int = 6) -> str:
    return base64.b64encode(gzip.compress(data, compresslevel=level, mtime=0)).decode("ascii")


@functools.lru_cache(maxsize=4)
def _packed_library(name: str, js: bytes) -> str:
    """A plotly.js bundle packed for the page, once per process and bundle."""
    return _b64gz(js)


def _prepare(content: dict) -> dict:
    """The content as the script reads it: run columns split into arrays, figures and Markdown as HTML."""
    from ..drawing import ARROW_HEAD, ARROW_HEAD_HALF_WIDTH, BODY, GOAL, ROTOR, THRUST, TRAIL, vehicle_outline

    content = dict(content)
    content["colors"] = {"body": f"rgb{BODY}", "rotor": f"rgb{ROTOR}", "goal": f"rgb{GOAL}",
                         "trail": f"rgb{TRAIL}", "thrust": f"rgb{THRUST}"}
    content["arrow"] = {"head": ARROW_HEAD, "head_half_width": ARROW_HEAD_HALF_WIDTH}
    if content["kind"] == "run":
        runs = []
        for r in content["runs"]:
            r = dict(r)
            data = r.pop("data")
            r["arrays"] = {n: data[:, i] for i, n in enumerate(r["columns"])}
            r["outline"] = [[list(p) for p in seg] for _, seg in vehicle_outline(r["span"])]
            r.update(_thrusts(r))
            runs.append(r)
        content["runs"] = runs
    elif content["kind"] == "sweep":
        trajectories = {}
        for h, tr in content["trajectories"].items():
            names, data = tr["columns"], tr["data"]
            trajectories[h] = {"columns": names, "arrays": {n: data[:, i] for i, n in enumerate(names)},
                               "vehicle": vehicle_columns(names)}
        content["trajectories"] = trajectories
    if "markdown" in content:
        content["markdown_html"] = to_html(content.pop("markdown"), content.get("figures"))
        figures = content.pop("figures", {})
        content["figures"] = {n: base64.b64encode(b).decode("ascii") for n, b in figures.items()}
    return content


def _thrusts(run: dict) -> dict:
    """The rotor thrusts the replay draws as arrows, as the GIF animations draw them (cosim.viz.animate): F1, F2
    from u1, u2 by the actuator's mapping, never below 0 nor above ARROW_CLIP x the weight; the weight m g is drawn
    two spans long."""
    from controllers.actuator import inputs_to_thrusts

    from ..animate import ARROW_CLIP

    v = run.get("vehicle") or {}
    if "u1" not in v or "u2" not in v:
        return {}
    weight = run.get("weight") or 0.0
    if not weight > 0:
        return {}
    f1, f2 = inputs_to_thrusts(run["arrays"][v["u1"]], run["arrays"][v["u2"]], run["span"])
    clip = ARROW_CLIP * weight
    return {"thrusts": [np.clip(f1, 0.0, clip), np.clip(f2, 0.0, clip)], "arrow_full": 2.0 * run["span"],
            "arrow_per_newton": 2.0 * run["span"] / weight}


def title_of(content: dict) -> str:
    if content["kind"] == "run":
        return "quadcosim view: " + ", ".join(r["label"] for r in content["runs"])
    label = content.get("label") or ""
    return f"quadcosim view: {content['kind']}" + (f" {label}" if label and label != content["kind"] else "")


def build_html(content: dict, library: bytes | None = None) -> str:
    """The page's HTML text for the content of :func:`cosim.viz.view.sources.load`."""
    packer = _Packer()
    body = packer.walk(_prepare(content))
    body["format"] = PAGE_FORMAT
    body["arrays"] = packer.meta
    text = json.dumps(body, allow_nan=False, separators=(",", ":"))
    script = (HERE / "app.js").read_text(encoding="utf-8")
    style = (HERE / "app.css").read_text(encoding="utf-8")
    if "</script" in script.lower() or "</style" in style.lower():
        raise AssertionError("app.js / app.css must not close their element")
    if library is None:
        bundle, library = bundles.library(content)
        lib = _packed_library(bundle, library)
    else:
        bundle, lib = "given", _b64gz(library)
    title = html.escape(title_of(content))
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head>{MARKER}<meta charset=\"utf-8\">\n"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{title}</title>\n"
            f"<style>{style}</style></head>\n<body>\n<header id=\"qv-header\"><h1>{title}</h1></header>\n"
            "<div id=\"qv-problems\" class=\"problems\" hidden></div>\n<main id=\"qv-main\">"
            "<p id=\"qv-loading\">Loading...</p></main>\n"
            "<noscript><p class=\"problems\">This page needs JavaScript.</p></noscript>\n"
            f"<script type=\"application/octet-stream\" id=\"qv-lib\" data-bundle=\"{bundle}\">{lib}</script>\n"
            f"<script type=\"application/octet-stream\" id=\"qv-json\">{_b64gz(text.encode('utf-8'), 9)}</script>\n"
            f"<script type=\"application/octet-stream\" id=\"qv-bin\">{_b64gz(b''.join(packer.chunks))}</script>\n"
            f"<script>{script}</script>\n</body></html>\n")


def check_out_file(out) -> Path:
    """``out`` if a page may be written there: absent, or a file this viewer wrote (:data:`MARKER`)."""
    p = Path(out)
    if p.suffix.lower() not in (".html", ".htm"):
        raise ViewError(f"--out {p}: the page is an .html file")
    if p.is_dir():
        raise ViewError(f"--out {p}: is a folder")
    if p.exists() or p.is_symlink():
        if p.is_symlink() or not p.is_file():
            raise ViewError(f"--out {p}: exists and is not a regular file; not replaced")
        try:
            with p.open("rb") as f:
                head = f.read(4096)
        except OSError as e:
            raise ViewError(f"--out {p}: cannot read it ({e.strerror}); not replaced") from None
        if MARKER.encode() not in head:
            raise ViewError(f"--out {p}: exists and was not written by quadcosim view; not replaced "
                            "(remove it or choose another --out)")
    return p


def write_page(content: dict, out) -> Path:
    """Write the page atomically at ``out`` (checked by :func:`check_out_file`); return the path."""
    from cosim.result import atomic_write_text

    p = check_out_file(out)
    text = build_html(content)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(p, text)
    except OSError as e:
        raise ViewError(f"--out {p}: cannot write it: {e.strerror or e}") from None
    return p
