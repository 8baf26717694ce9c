"""What ``quadcosim view`` reads: the kind of each folder and its content, as plain data for the page.

Four kinds of folder, recognised by their files (never by their name):

* a **run** (``quadcosim run``): ``metadata.json`` with ``"format": "quadcosim-result"`` and ``result.csv``
  (``metrics.json`` beside them);
* a **sweep** (``quadcosim sweep``, :mod:`cosim.studies`): ``metadata.json`` with a ``"sweep"`` name and
  ``results.csv``; optional ``DIR/trajectories/<point_hash>.csv`` (a result CSV: ``time`` first) or
  ``DIR/trajectories/<point_hash>/result.csv`` (a run folder) per kept point (:data:`TRAJECTORIES`);
* the **paper report** (``quadcosim report``): ``values.json`` (``{"metadata", "values"}``) and ``REPORT.md``;
* the **controller benchmark** (``quadcosim benchmark-controllers``): ``results.json`` with ``"controllers"``.

Every reader returns a dict of JSON values (``nan`` only inside the float arrays, which the page ships as
binary, :mod:`cosim.viz.view.page`). Nothing read here is executed: JSON and CSV only, and the FMU's
``modelDescription.xml`` (read from its zip for the units) is parsed without entity expansion.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np

from cosim.viz.view.columns import column_units, model_units, setpoint_columns, vehicle_columns
from fmikit.errors import QuadcosimError

__all__ = [
    "MAX_EMBEDDED_TRAJECTORIES", "SWEEP_META_COLUMNS", "TRAJECTORIES", "TRAJECTORY_SAMPLES", "ViewError",
    "column_units", "detect_kind", "journal_rows", "load", "load_benchmark", "load_report", "load_run",
    "load_sweep", "model_units", "read_result_csv", "setpoint_columns", "vehicle_columns",
]

#: the sub-folder of a sweep holding the kept trajectories (``quadcosim sweep --keep-trajectories``)
TRAJECTORIES = "trajectories"
#: kept trajectories embedded in a sweep page at most (their samples decimated to TRAJECTORY_SAMPLES)
MAX_EMBEDDED_TRAJECTORIES = 400
TRAJECTORY_SAMPLES = 1500
#: the columns of a sweep table that are not metrics
SWEEP_META_COLUMNS = ("point_id", "point_hash", "status", "error_type", "error")


class ViewError(QuadcosimError, ValueError):
    """A path given to ``quadcosim view`` is not something it can show."""


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ViewError(f"{path}: unreadable JSON: {e}") from None


def detect_kind(path) -> str:
    """``"run"``, ``"sweep"``, ``"report"`` or ``"benchmark"``; :class:`ViewError` for anything else."""
    p = Path(path)
    if not p.exists():
        raise ViewError(f"{p}: no such folder")
    if not p.is_dir():
        raise ViewError(f"{p}: not a folder (give a run, sweep, report or benchmark folder)")
    meta = p / "metadata.json"
    if meta.is_file():
        m = _read_json(meta)
        if isinstance(m, dict) and m.get("format") == "quadcosim-result" and (p / "result.csv").is_file():
            return "run"
        if isinstance(m, dict) and "sweep" in m and (p / "results.csv").is_file():
            return "sweep"
    if (p / "journal.jsonl").is_file() and not (p / "results.csv").is_file():
        return "sweep"  # a sweep still running or interrupted: its journal
    if (p / "values.json").is_file() and (p / "REPORT.md").is_file():
        return "report"
    if (p / "results.json").is_file():
        r = _read_json(p / "results.json")
        if isinstance(r, dict) and isinstance(r.get("controllers"), dict):
            return "benchmark"
    raise ViewError(f"{p}: not a run folder (metadata.json + result.csv), a sweep folder (metadata.json + "
                    "results.csv), the report folder (values.json + REPORT.md) or the controller benchmark "
                    "folder (results.json)")


# ------------------------------------------------------------------------------------------ runs
def read_result_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """(column names, data of shape (n, columns)) of a result CSV whose first column is ``time``."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), None)
    except (OSError, UnicodeDecodeError) as e:
        raise ViewError(f"{path}: unreadable: {e}") from None
    if not header or header[0] != "time":
        raise ViewError(f"{path}: expected a header row starting with \"time\", got {header!r}")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float)
    except ValueError as e:
        raise ViewError(f"{path}: not a table of numbers: {e}") from None
    if data.size == 0:
        data = np.zeros((0, len(header)))
    if data.shape[1] != len(header):
        raise ViewError(f"{path}: {data.shape[1]} columns of data for {len(header)} names")
    return header, data


def _flatten(d, prefix="") -> list:
    """[(dotted key, scalar)] of a nested JSON object (lists of scalars kept whole)."""
    rows = []
    if isinstance(d, dict):
        for k, v in d.items():
            rows += _flatten(v, f"{prefix}{k}." if not isinstance(v, dict) or not v else f"{prefix}{k}.")
        return rows
    key = prefix[:-1]
    if isinstance(d, list) and any(isinstance(x, (dict, list)) for x in d):
        return [(key, json.dumps(d, separators=(", ", ": ")))]
    return [(key, d)]


def _finite_json(v):
    """A JSON-able copy with non-finite floats as strings ("nan", "inf")."""
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    if isinstance(v, dict):
        return {str(k): _finite_json(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite_json(x) for x in v]
    return v


def _span(metadata: dict) -> float:
    from fmu_plant.core.params import PAPER_VALUES

    for key in ("scenario_resolved", "scenario"):
        params = ((metadata.get(key) or {}).get("plant") or {}).get("params") or {}
        if isinstance(params.get("L"), (int, float)) and params["L"] > 0:
            return float(params["L"])
    return float(PAPER_VALUES["L"])


def _weight(metadata: dict) -> float:
    """m g of the run's plant (the metadata's hover thrust), else the paper's."""
    from fmu_plant.core.params import PlantParams

    w = metadata.get("hover_thrust")
    return float(w) if isinstance(w, (int, float)) and w > 0 else float(PlantParams().hover_thrust)


def load_run(path, label=None) -> dict:
    """A run folder as the page's data: columns (float arrays), units, metrics, metadata, problems."""
    p = Path(path)
    meta = _read_json(p / "metadata.json")
    names, data = read_result_csv(p / "result.csv")
    metrics = _read_json(p / "metrics.json") if (p / "metrics.json").is_file() else {}
    problems = []
    if meta.get("complete") is False:
        problems.append(f"incomplete run: {meta.get('error') or 'stopped early'}"
                        + (f" (t = {meta['error_time']:g} s)" if isinstance(meta.get("error_time"), (int, float))
                           else ""))
    if len(data) == 0:
        problems.append("result.csv holds no samples")
    listed = meta.get("files") if isinstance(meta.get("files"), dict) else {}
    for name, digest in listed.items():
        f = p / str(name)
        if Path(str(name)).name == name and f.is_file() and hashlib.sha256(f.read_bytes()).hexdigest() != digest:
            problems.append(f"{name} does not match its checksum in metadata.json (changed since the run wrote it)")
    for i, n in enumerate(names):
        bad = ~np.isfinite(data[:, i])
        if bad.any():
            first = int(np.argmax(bad))
            t = data[first, 0]
            problems.append(f"{n}: {int(bad.sum())} non-finite value(s) (NaN/inf), the first at "
                            f"t = {t:.10g} s; drawn as gaps")
    units = column_units(names[1:], meta)
    units["time"] = "s"
    fixed = {k: meta.get(k) for k in ("scenario_name", "scenario_source", "complete", "error", "error_time",
                                      "error_signal", "steps_done", "steps", "communication_step", "start_time",
                                      "loop", "loop_reason", "hover_thrust", "versions", "plant", "blocks",
                                      "files", "started_utc", "saved_utc", "components") if k in meta}
    return {
        "kind": "run", "label": label or p.name, "path": str(p),
        "columns": names, "units": units, "data": data,
        "metrics": _finite_json(_flatten(metrics)), "metadata": _finite_json(_flatten(fixed)),
        "scenario": _finite_json(meta.get("scenario_resolved") or meta.get("scenario") or {}),
        "vehicle": vehicle_columns(names), "setpoints": setpoint_columns(names), "span": _span(meta), "weight": _weight(meta), "problems": problems,
    }


# ---------------------------------------------------------------------------------------- sweeps
def _number(text):
    """A boolean cell as 1.0 / 0.0, an empty one as NaN."""
    return {"True": 1.0, "False": 0.0}.get(text, math.nan)


def _read_trajectory(d: Path, point_hash: str):
    for f in (d / f"{point_hash}.csv", d / point_hash / "result.csv"):
        if f.is_file():
            try:
                return read_result_csv(f)
            except ViewError:
                return None
    return None


def load_sweep(path) -> dict:
    """A sweep folder: its fields, metric columns (floats; booleans as 0/1), failed points, kept trajectories."""
    p = Path(path)
    unfinished = not (p / "results.csv").is_file()
    meta = _read_json(p / "metadata.json") if (p / "metadata.json").is_file() else {}
    if unfinished:
        rows, fields_seen = journal_rows(p / "journal.jsonl")
        meta = {"sweep": p.name, **meta, "fields": meta.get("fields") or fields_seen}
    fields = [f for f in meta.get("fields") or [] if isinstance(f, str)]
    if not unfinished:
        try:
            with (p / "results.csv").open(newline="", encoding="utf-8") as f:
                rows = list(csv.reader(f))
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise ViewError(f"{p / 'results.csv'}: unreadable: {e}") from None
    if not rows:
        raise ViewError(f"{p / 'results.csv'}: empty (no header)")
    header, body = rows[0], rows[1:]
    col = {n: i for i, n in enumerate(header)}
    for need in ("point_hash", "status"):
        if need not in col:
            raise ViewError(f"{p / 'results.csv'}: no {need!r} column (not a quadcosim sweep table)")
    fields = [f for f in fields if f in col] or [n for n in header[1:] if n not in SWEEP_META_COLUMNS][:1]
    numeric, bools = {}, set()
    for name in header:
        if name in SWEEP_META_COLUMNS:
            continue
        i = col[name]
        text = [r[i] if i < len(r) else "" for r in body]
        if set(text) <= {"True", "False", ""}:
            bools.add(name)
            numeric[name] = np.array([_number(v) for v in text], dtype=float)
            continue
        try:  # numpy parses the numbers (10^5 rows x 25 columns in a second)
            numeric[name] = np.array([v or "nan" for v in text], dtype=float)
        except ValueError:
            continue  # a text column (not plotted)
    status = [r[col["status"]] if col["status"] < len(r) else "" for r in body]
    hashes = [r[col["point_hash"]] for r in body]
    ids = numeric.pop("point_id", None)
    failed = []
    for k, s in enumerate(status):
        if s != "ok":
            failed.append({"index": k, "error_type": body[k][col["error_type"]] if "error_type" in col else "",
                           "error": body[k][col["error"]] if "error" in col else ""})
    metrics = [n for n in numeric if n not in fields]
    problems = []
    if body and len(failed) == len(body):
        problems.append(f"every point failed ({len(body)} of {len(body)}): nothing to plot; the errors are "
                        "listed below")
    if not body:
        problems.append("the sweep has no points yet")
    if unfinished:
        problems.append(f"unfinished sweep: no results.csv yet; the {len(body)} points of journal.jsonl are shown "
                        "(quadcosim sweep on the same folder resumes it)")
    elif meta.get("complete") is False:
        problems.append(f"incomplete sweep: {meta.get('done', '?')} of {meta.get('points', '?')} points done")
    trajectories = {}
    tdir = p / TRAJECTORIES
    kept = 0
    if tdir.is_dir():
        for h in hashes:
            tr = _read_trajectory(tdir, h) if re.fullmatch(r"[0-9A-Za-z_-]{1,64}", h) else None
            if tr is None:
                continue
            kept += 1
            if len(trajectories) < MAX_EMBEDDED_TRAJECTORIES:
                names, data = tr
                step = max(1, math.ceil(len(data) / TRAJECTORY_SAMPLES))
                trajectories[h] = {"columns": names, "data": data[::step]}
    return {
        "kind": "sweep", "label": meta.get("sweep") or p.name, "path": str(p),
        "fields": fields, "metrics": metrics, "bools": sorted(bools), "columns": numeric,
        "point_id": ids, "hashes": hashes, "status": status, "failed": failed,
        "description": meta.get("description", ""), "source": meta.get("source"),
        "base_scenario": meta.get("base_scenario"),
        "metadata": _finite_json(_flatten({k: v for k, v in meta.items() if k != "description"})),
        "trajectories": trajectories, "trajectories_kept": kept, "problems": problems,
    }


def journal_rows(path: Path) -> tuple[list, list]:
    """The rows (header first, as results.csv's) of a sweep's journal.jsonl: one per point hash, the last record
    of a hash kept, sorted by point id; and the varied fields in their first order."""
    records = {}
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise ViewError(f"{path}: unreadable: {e}") from None
    for n, line in enumerate(lines, 1):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines):
                continue  # a last line cut by a kill
            raise ViewError(f"{path}:{n}: not a JSON record") from None
        if isinstance(rec, dict) and isinstance(rec.get("point_hash"), str):
            records[rec["point_hash"]] = rec
    recs = sorted(records.values(), key=lambda r: r.get("point_id") if isinstance(r.get("point_id"), int) else 0)
    fields, metrics = [], []
    for r in recs:
        for k in r.get("values") or {}:
            if k not in fields:
                fields.append(k)
        for k in r.get("metrics") or {}:
            if k not in metrics:
                metrics.append(k)

    def cell(v):
        return "" if v is None else str(v) if isinstance(v, (bool, str)) else repr(v)

    header = ["point_id", "point_hash", *fields, "status", "error_type", "error", *metrics]
    body = [[cell(r.get("point_id")), r["point_hash"], *(cell((r.get("values") or {}).get(f)) for f in fields),
             cell(r.get("status")), cell(r.get("error_type")), cell(r.get("error")),
             *(cell((r.get("metrics") or {}).get(m)) for m in metrics)] for r in recs]
    return [header, *body], fields


# ------------------------------------------------------------------------------ report / benchmark
def _figures(p: Path) -> dict:
    return {f.name: f.read_bytes() for f in sorted(p.glob("*.png")) if f.is_file()}


def load_report(path) -> dict:
    """The report folder: values.json's numbers (paper, paper mode, accurate...), REPORT.md, its figures."""
    p = Path(path)
    values = _read_json(p / "values.json")
    if not isinstance(values, dict) or not isinstance(values.get("values"), dict):
        raise ViewError(f"{p / 'values.json'}: expected an object with a \"values\" mapping")
    try:
        text = (p / "REPORT.md").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ViewError(f"{p / 'REPORT.md'}: unreadable: {e}") from None
    return {"kind": "report", "label": p.name, "path": str(p), "values": _finite_json(values["values"]),
            "metadata": _finite_json(_flatten(values.get("metadata") or {})), "markdown": text,
            "figures": _figures(p), "problems": []}


def load_benchmark(path) -> dict:
    """The controller benchmark folder: results.json, README.md and its figures."""
    p = Path(path)
    results = _read_json(p / "results.json")
    readme = p / "README.md"
    return {"kind": "benchmark", "label": p.name, "path": str(p), "results": _finite_json(results),
            "markdown": readme.read_text(encoding="utf-8") if readme.is_file() else "",
            "figures": _figures(p), "problems": []}


def load(paths) -> dict:
    """The page's content for the given folders: one report, benchmark or sweep, or one or more runs."""
    paths = [Path(x) for x in paths]
    if not paths:
        raise ViewError("give at least one folder")
    kinds = [detect_kind(x) for x in paths]
    if len(paths) > 1 and any(k != "run" for k in kinds):
        odd = next(x for x, k in zip(paths, kinds) if k != "run")
        raise ViewError(f"{odd}: a {dict(zip(paths, kinds))[odd]} folder; only run folders can be shown "
                        "together (overlaid)")
    if kinds[0] == "run":
        labels = _labels(paths)
        return {"kind": "run", "runs": [load_run(x, label) for x, label in zip(paths, labels)]}
    return {"sweep": load_sweep, "report": load_report, "benchmark": load_benchmark}[kinds[0]](paths[0])


def _labels(paths) -> list[str]:
    """Legend labels: the folder names, with the parent folder's name where two are the same."""
    names = [x.name or str(x) for x in paths]
    return [f"{x.parent.name}/{x.name}" if names.count(x.name) > 1 else n for x, n in zip(paths, names)]
