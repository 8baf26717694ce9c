"""Parameter sweeps: many independent co-simulation runs of one base scenario, on Dask.

A sweep file (YAML) names a base scenario and the scenario fields to vary::

    name: region_of_attraction
    base: ../paper/recover_phi_1.yaml        # relative to the sweep file
    set: {duration: 8.0}                      # optional fixed changes to the base
    vary:
      initial_state.phi:   {linspace: [-3.0, 3.0, 13]}      # grid: start, stop, count
      initial_state.omega: {values: [-20, 0, 20]}           # grid: explicit values
      plant.params.m:      {uniform: [0.7, 1.3], relative: true}   # random: factor of the base value
      disturbances[1].value: {normal: [0.1, 0.02]}          # random; also choice: [a, b, ...]
    samples: 50        # random draws (per grid combination), only with random fields
    seed: 1
    success: {recovery_time: {max: 7.0}}      # optional: a 'success' column from the metrics
    plot: {...}                               # optional: the study's plot (cosim.sweep_plots)

Field paths are dotted key paths into the scenario mapping, list items as ``[i]`` (the
form of the scenario's own error messages). Grids also take ``range: [start, stop, step]``. Each path is checked against the scenario schema when the sweep is loaded, by
validating the base scenario with a representative value at that path, so a typo is a
:class:`ScenarioError` naming ``vary.<path>`` and the sweep file.

Points are generated in the parent process, in a fixed order (grid in the order the fields
are written, then the random draws of ``numpy.random.default_rng(seed)``), so a sweep is
the same set of points on any number of workers. Each point gets an id (its index) and a
hash (of the base scenario, the values, the record version and the plant FMU's checksum);
the per-point records are appended to ``DIR/journal.jsonl`` as they complete (one line
each, one ``write``; see :class:`Journal`), so an interrupted sweep resumes by skipping the hashes
already in the journal. The table ``DIR/results.csv`` / ``DIR/results.parquet`` (sorted by
point id, written atomically) has the point id and hash, the varied values, ``status``
('ok' or 'failed'), ``error_type``, ``error`` and the metrics of each run; a failed run
(invalid value, FMU error, divergence) is recorded and the sweep continues.
``DIR/metadata.json`` (sweep, points done, ok/failed, versions, FMU checksums, wall time)
says ``complete: false`` while a sweep runs and ``true`` once the table is written.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from cosim.keypath import apply_values, get_path, set_path, valid_path  # noqa: F401  (re-exported)
from cosim.keypath import fmt as _fmt
from cosim.keypath import split as _split
from fmu_plant.core.errors import QuadcosimError, ScenarioError

#: Bump when the record produced by :func:`run_point` changes meaning (invalidates journals).
RECORD_VERSION = 1

SWEEP_KEYS = ("name", "description", "base", "set", "vary", "samples", "seed", "success", "plot")
GRID_KINDS = ("values", "linspace", "range")
RANDOM_KINDS = ("uniform", "normal", "choice")
FIELD_KEYS = (*GRID_KINDS, *RANDOM_KINDS, "relative")
SUCCESS_BOUNDS = ("min", "max")

TABLE_FIXED = ("point_id", "point_hash")
TABLE_STATUS = ("status", "error_type", "error")

JOURNAL = "journal.jsonl"
RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
METADATA = "metadata.json"


class SweepError(QuadcosimError, RuntimeError):
    """The sweep could not run (e.g. the Dask scheduler is unreachable)."""


# --------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class Field:
    """One varied scenario field.

    ``kind`` is 'grid' (``values`` holds the grid) or 'random' (``dist`` in
    'uniform' / 'normal' / 'choice' with ``args``). With ``relative`` the values are factors
    of the base scenario's value ``base_value``.
    """

    path: str
    kind: str
    values: tuple = ()
    dist: str = ""
    args: tuple = ()
    relative: bool = False
    base_value: float | None = None


@dataclass(frozen=True)
class Point:
    id: int
    values: dict  # path -> value applied to the scenario
    hash: str


@dataclass
class Sweep:
    """A validated sweep: the base scenario mapping and the fields to vary."""

    name: str
    base: dict
    fields: tuple[Field, ...]
    samples: int = 1
    seed: int | None = None
    success: dict = field(default_factory=dict)  # metric -> {"min": v, "max": v}
    plot: dict | None = None
    description: str = ""
    source: str | None = None
    base_source: str | None = None

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(f.path for f in self.fields)

    def points(self, salt: str = "") -> list[Point]:
        return generate_points(self, salt)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _load_yaml(path: Path):
    from cosim.scenario import read_yaml  # safe loader, duplicate keys rejected

    return read_yaml(path)


def _validate_scenario(mapping, base_dir=None):
    """Validate a scenario mapping; return the config (ScenarioError on problems)."""
    from cosim.scenario import load_scenario

    return load_scenario(mapping, base_dir=base_dir)


def _config_value(config, path):
    node = config
    for part in _split(path):
        if isinstance(part, int) or isinstance(node, (list, tuple, dict)):
            try:
                node = node[part]
                continue
            except (KeyError, IndexError, TypeError):
                return None
        node = getattr(node, part, None)
        if node is None:
            return None
    return node


def _parse_field(path, spec, problems, where):
    if not isinstance(spec, Mapping):
        problems.append(f"{where}: expected a mapping with one of {', '.join(GRID_KINDS + RANDOM_KINDS)}, "
                        f"got {spec!r}")
        return None
    unknown = sorted(set(spec) - set(FIELD_KEYS))
    if unknown:
        problems.append(f"{where}: unknown key(s) {', '.join(map(repr, unknown))} "
                        f"(allowed: {', '.join(FIELD_KEYS)})")
    kinds = [k for k in (*GRID_KINDS, *RANDOM_KINDS) if k in spec]
    if len(kinds) != 1:
        problems.append(f"{where}: give exactly one of {', '.join(GRID_KINDS + RANDOM_KINDS)}, got "
                        f"{', '.join(kinds) or 'none'}")
        return None
    kind = kinds[0]
    arg = spec[kind]
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        problems.append(f"{where}.relative: expected true or false, got {relative!r}")
        relative = False
    w = f"{where}.{kind}"
    if kind == "values":
        if not isinstance(arg, list) or not arg:
            problems.append(f"{w}: expected a non-empty list, got {arg!r}")
            return None
        return Field(path, "grid", values=tuple(arg), relative=relative)
    if kind in ("linspace", "range"):
        if isinstance(arg, Mapping):
            keys = ("start", "stop", "num") if kind == "linspace" else ("start", "stop", "step")
            extra = sorted(set(arg) - set(keys))
            if extra:
                problems.append(f"{w}: unknown key(s) {', '.join(map(repr, extra))} (allowed: {', '.join(keys)})")
            arg = [arg.get(k) for k in keys]
        if not (isinstance(arg, list) and len(arg) == 3 and all(_is_number(a) for a in arg)):
            form = "[start, stop, count]" if kind == "linspace" else "[start, stop, step]"
            problems.append(f"{w}: expected {form} numbers, got {arg!r}")
            return None
        start, stop, third = arg
        if kind == "linspace":
            if not (isinstance(third, int) and third >= 1):
                problems.append(f"{w}: count must be an integer >= 1, got {third!r}")
                return None
            if third == 1:
                vals = (float(start),)
            else:
                vals = tuple(float(start + (stop - start) * i / (third - 1)) for i in range(third))
        else:
            if third <= 0 or stop < start:
                problems.append(f"{w}: need step > 0 and stop >= start, got {arg!r}")
                return None
            n = int(math.floor((stop - start) / third + 1e-9)) + 1
            if n > 100000:
                problems.append(f"{w}: {n} values is too many")
                return None
            vals = tuple(round(start + i * third, 12) for i in range(n))
        return Field(path, "grid", values=vals, relative=relative)
    # random kinds
    if kind == "choice":
        if not isinstance(arg, list) or not arg:
            problems.append(f"{w}: expected a non-empty list, got {arg!r}")
            return None
        return Field(path, "random", dist="choice", args=tuple(arg), relative=relative)
    if not (isinstance(arg, list) and len(arg) == 2 and all(_is_number(a) for a in arg)):
        form = "[low, high]" if kind == "uniform" else "[mean, std]"
        problems.append(f"{w}: expected {form} numbers, got {arg!r}")
        return None
    a, b = float(arg[0]), float(arg[1])
    if kind == "uniform" and not b > a:
        problems.append(f"{w}: need high > low, got {arg!r}")
        return None
    if kind == "normal" and not b >= 0:
        problems.append(f"{w}: std must be >= 0, got {arg!r}")
        return None
    return Field(path, "random", dist=kind, args=(a, b), relative=relative)


def _strip_path(problem: str, path: str) -> str:
    """``"a.b: msg"`` for a problem of the scenario at the field's own path, else ``"a.b: <problem>"``."""
    canon = _fmt(_split(path))
    if problem.startswith(canon + ":"):
        return path + problem[len(canon):]
    return f"{path}: {problem}"


def _representative(f: Field):
    if f.kind == "grid":
        return f.values[0]
    if f.dist == "choice":
        return f.args[0]
    if f.dist == "uniform":
        return 0.5 * (f.args[0] + f.args[1])
    return f.args[0]


def load_sweep(path_or_mapping, base_dir=None) -> Sweep:
    """Load and validate a sweep (a YAML file or a mapping); every problem listed at once.

    A mapping's ``base`` may itself be a scenario mapping instead of a path; relative paths
    are resolved against ``base_dir`` (default: the sweep file's folder, or the cwd).
    """
    source = None
    if isinstance(path_or_mapping, (str, os.PathLike)):
        p = Path(path_or_mapping)
        source = str(p)
        data = _load_yaml(p)
        base_dir = Path(base_dir) if base_dir is not None else p.parent
    else:
        data = path_or_mapping
        base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    if not isinstance(data, Mapping):
        raise ScenarioError(f"(top): expected a mapping of {', '.join(SWEEP_KEYS)}, got {type(data).__name__}",
                            source=source)
    problems = []
    unknown = sorted(set(data) - set(SWEEP_KEYS))
    if unknown:
        problems.append(f"(top): unknown key(s) {', '.join(map(repr, unknown))} (allowed: {', '.join(SWEEP_KEYS)})")

    name = data.get("name")
    if name is None and source:
        name = Path(source).stem
    if not isinstance(name, str) or not name:
        problems.append(f"name: expected a non-empty string, got {name!r}")
        name = "sweep"
    description = data.get("description", "")
    if not isinstance(description, str):
        problems.append(f"description: expected a string, got {description!r}")
        description = ""

    # ---- base scenario
    base = None
    base_source = None
    base_config = None
    raw_base = data.get("base")
    if raw_base is None:
        problems.append("base: required (path of the base scenario, relative to the sweep file)")
    elif isinstance(raw_base, str):
        bp = Path(raw_base)
        if not bp.is_absolute():
            bp = base_dir / bp
        base_source = str(bp)
        try:
            base = _load_yaml(bp)
        except ScenarioError as e:
            problems.append(f"base: {bp}: {'; '.join(e.problems)}")
        if base is not None and not isinstance(base, Mapping):
            problems.append(f"base: {bp}: expected a scenario mapping, got {type(base).__name__}")
            base = None
    elif isinstance(raw_base, Mapping):
        base = copy.deepcopy(dict(raw_base))
    else:
        problems.append(f"base: expected a scenario path or mapping, got {raw_base!r}")
    scen_dir = Path(base_source).parent if base_source else base_dir
    fixed = data.get("set", {}) or {}
    if not isinstance(fixed, Mapping):
        problems.append(f"set: expected a mapping of scenario key paths to values, got {fixed!r}")
        fixed = {}
    for path, value in fixed.items():
        if not valid_path(path):
            problems.append(f"set: bad key path {path!r} (expected e.g. controller.model.m)")
        elif base is not None:
            try:
                base = set_path(base, path, value)
            except ScenarioError as e:
                problems.extend(f"set.{path}: {p}" for p in e.problems)
    if base is not None:
        try:
            base_config = _validate_scenario(base, scen_dir)
        except ScenarioError as e:
            problems.extend(f"base: {p}" for p in e.problems)
            base = None

    # ---- fields
    fields_ = []
    vary = data.get("vary")
    if not isinstance(vary, Mapping) or not vary:
        problems.append(f"vary: expected a mapping of scenario key paths to value specs, got {vary!r}")
        vary = {}
    for path, spec in vary.items():
        where = f"vary.{path}"
        if not valid_path(path):
            problems.append(f"vary: bad key path {path!r} (expected e.g. initial_state.phi or "
                            "disturbances[0].value)")
            continue
        f = _parse_field(path, spec, problems, where)
        if f is None:
            continue
        if f.relative:
            bv = get_path(base, path, None) if base is not None else None
            if bv is None and base_config is not None:
                bv = _config_value(base_config, path)
            if base is not None and not _is_number(bv):
                problems.append(f"{where}.relative: needs a numeric base value at {path}, got {bv!r}")
                continue
            f = Field(**{**f.__dict__, "base_value": float(bv) if bv is not None else None})
        fields_.append(f)

    # ---- sample count and seed
    has_random = any(f.kind == "random" for f in fields_)
    samples = data.get("samples", None)
    if samples is None:
        samples = 1
        if has_random:
            problems.append("samples: required with random fields (uniform/normal/choice)")
    elif not (isinstance(samples, int) and not isinstance(samples, bool) and samples >= 1):
        problems.append(f"samples: expected an integer >= 1, got {samples!r}")
        samples = 1
    elif not has_random and samples != 1:
        problems.append(f"samples: {samples} given but no field is random (use uniform/normal/choice)")
    seed = data.get("seed", None)
    if seed is not None and not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        problems.append(f"seed: expected an integer >= 0, got {seed!r}")
        seed = None
    if has_random and seed is None and "seed" not in data:
        problems.append("seed: required with random fields (the sweep must be reproducible)")

    # ---- success criteria
    success = data.get("success", {}) or {}
    if not isinstance(success, Mapping):
        problems.append(f"success: expected a mapping metric -> {{min/max: value}}, got {success!r}")
        success = {}
    for metric, bounds in success.items():
        if not isinstance(bounds, Mapping) or not bounds or set(bounds) - set(SUCCESS_BOUNDS):
            problems.append(f"success.{metric}: expected a mapping with min and/or max, got {bounds!r}")
            continue
        for k, v in bounds.items():
            if not _is_number(v):
                problems.append(f"success.{metric}.{k}: expected a number, got {v!r}")

    plot = data.get("plot")
    if plot is not None:
        from cosim import sweep_plots

        problems.extend(sweep_plots.check_plot(plot, [f.path for f in fields_]))

    # ---- field paths against the scenario schema
    if base is not None:
        for f in fields_:
            value = _representative(f)
            if f.relative and f.base_value is not None and _is_number(value):
                value = value * f.base_value
            try:
                trial = set_path(base, f.path, value)
                _validate_scenario(trial, scen_dir)
            except ScenarioError as e:
                problems.extend(f"vary.{_strip_path(p, f.path)}" for p in e.problems)

    if problems:
        raise ScenarioError(problems, source=source)
    return Sweep(name=name, base=base, fields=tuple(fields_), samples=samples, seed=seed,
                 success={k: dict(v) for k, v in success.items()}, plot=plot,
                 description=description, source=source, base_source=base_source)


# ------------------------------------------------------------------------- the points
def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True, default=str)


def point_hash(base: Mapping, values: Mapping, salt: str = "") -> str:
    """Hash of one point: the base scenario, the values, the record version and ``salt``
    (the FMU checksums), so a journal never serves records of another plant or base."""
    h = hashlib.sha256()
    h.update(canonical_json({"record_version": RECORD_VERSION, "base": base, "values": values,
                             "salt": salt}).encode())
    return h.hexdigest()[:16]


def generate_points(sweep: Sweep, salt: str = "") -> list[Point]:
    """All points of a sweep, in a fixed order (independent of how they are run)."""
    import numpy as np

    grid = [f for f in sweep.fields if f.kind == "grid"]
    rand = [f for f in sweep.fields if f.kind == "random"]
    rng = np.random.default_rng(sweep.seed)
    points = []
    combos = itertools.product(*(f.values for f in grid)) if grid else [()]
    for combo in combos:
        for _ in range(sweep.samples if rand else 1):
            values = {}
            for f, v in zip(grid, combo):
                values[f.path] = v
            for f in rand:
                if f.dist == "uniform":
                    v = float(rng.uniform(*f.args))
                elif f.dist == "normal":
                    v = float(rng.normal(*f.args))
                else:
                    v = f.args[int(rng.integers(len(f.args)))]
                values[f.path] = v
            applied = {}
            for f in sweep.fields:  # file order
                v = values[f.path]
                if f.relative and _is_number(v):
                    v = float(v) * f.base_value
                applied[f.path] = v
            points.append(Point(len(points), applied, point_hash(sweep.base, applied, salt)))
    return points


# -------------------------------------------------------------------- one run (worker)
def _flatten_metrics(metrics, prefix="") -> dict:
    out = {}
    if isinstance(metrics, Mapping):
        for k, v in metrics.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            out.update(_flatten_metrics(v, key) if isinstance(v, Mapping) else {key: v})
    return out


def _finite_or_none(v):
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    try:
        v = float(v)
    except (TypeError, ValueError):
        return str(v)
    return v


#: parts of cosim.metrics.compute_metrics that are not per-run numbers (left out of the table)
_NOT_METRICS = ("complete", "note", "recovery_tolerance")


def evaluate(scenario, result) -> dict:
    """Flat {metric name: number or None} of a finished run (``x.overshoot``, ``recovery_time``...),
    from the project's metrics module."""
    from cosim.metrics import compute_metrics

    flat = _flatten_metrics(compute_metrics(result, scenario))
    return {k: _finite_or_none(v) for k, v in flat.items()
            if not any(part in _NOT_METRICS for part in k.split("."))}


def run_point(base: Mapping, values: Mapping, fmu_path=None, base_dir=None) -> dict:
    """Run one sweep point; never raises for a bad point: returns its record.

    The record has ``status`` ('ok' or 'failed'), ``error_type``, ``error``, ``metrics``
    (a flat dict) and ``wall_s``. Runs in a worker process; the master hands out one FMU
    instance per process (reset between runs), so workers never re-instantiate per point.
    """
    from cosim.master import run_scenario

    t0, c0 = time.perf_counter(), time.process_time()
    rec = {"status": "ok", "error_type": "", "error": "", "metrics": {}}
    try:
        scenario = _validate_scenario(apply_values(base, values), base_dir)
        result = run_scenario(scenario, fmu_path=fmu_path)
        rec["metrics"] = evaluate(scenario, result)
    except ScenarioError as e:
        rec.update(status="failed", error_type="ScenarioError", error="; ".join(e.problems))
    except QuadcosimError as e:  # SimulationError (divergence, FMU error), FMU build errors...
        rec.update(status="failed", error_type=type(e).__name__, error=str(e))
    except Exception as e:  # an unexpected error of one point must not stop the sweep
        rec.update(status="failed", error_type=type(e).__name__, error=f"{type(e).__name__}: {e}")
    # journal only (not in the table, which must not depend on the machine): timing and worker
    rec["wall_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - c0
    rec["pid"] = os.getpid()
    return rec


# ------------------------------------------------------------------------- the journal
class Journal:
    """Append-only per-point records (JSON lines) keyed by point hash.

    Each record is one ``os.write`` of a whole line on an ``O_APPEND`` descriptor, so a killed
    or interrupted sweep keeps every record it reported (the kernel holds the data); the file
    is fsynced at most every ``sync_every`` seconds and on :meth:`close` (against power loss).
    A line cut by a crash is ignored on resume, and fenced off by a newline before appending.
    """

    def __init__(self, path, sync_every: float = 1.0):
        self.path = Path(path)
        self.sync_every = sync_every
        self._fd = None
        self._synced = 0.0

    def load(self) -> dict:
        done = {}
        if not self.path.exists():
            return done
        with open(self.path, "rb") as f:
            for line in f:
                if not line.endswith(b"\n"):
                    break  # cut line (interrupted write)
                try:
                    rec = json.loads(line)
                except ValueError:
                    continue
                if isinstance(rec, dict) and "point_hash" in rec:
                    done[rec["point_hash"]] = rec
        return done

    def open(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        size = os.fstat(self._fd).st_size
        if size and os.pread(self._fd, 1, size - 1) != b"\n":
            os.write(self._fd, b"\n")
        self._synced = time.monotonic()
        return self

    def append(self, record: dict):
        if self._fd is None:
            self.open()
        os.write(self._fd, (json.dumps(record, allow_nan=True, default=str) + "\n").encode())
        now = time.monotonic()
        if now - self._synced >= self.sync_every:
            os.fsync(self._fd)
            self._synced = now

    def close(self):
        if self._fd is not None:
            try:
                os.fsync(self._fd)
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self):
        return self.open() if self._fd is None else self

    def __exit__(self, *exc):
        self.close()


# ---------------------------------------------------------------------------- running
def write_json(path: Path, data):
    from cosim.result import atomic_write_text

    atomic_write_text(Path(path), json.dumps(data, indent=2, default=str) + "\n")


def _check_success(sweep: Sweep, rec: dict):
    if not sweep.success:
        return None
    if rec["status"] != "ok":
        return False
    for metric, bounds in sweep.success.items():
        v = rec["metrics"].get(metric)
        if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
            return False
        if "min" in bounds and v < bounds["min"]:
            return False
        if "max" in bounds and v > bounds["max"]:
            return False
    return True


def build_table(sweep: Sweep, points: Sequence[Point], records: Mapping):
    """The results table (pandas DataFrame, sorted by point id) of the points that have a record."""
    import pandas as pd

    metric_names = []
    seen = set()
    for p in points:
        rec = records.get(p.hash)
        if rec is None:
            continue
        for k in rec.get("metrics", {}):
            if k not in seen:
                seen.add(k)
                metric_names.append(k)
    metric_names.sort()
    rows = []
    for p in points:
        rec = records.get(p.hash)
        if rec is None:
            continue
        row = {"point_id": p.id, "point_hash": p.hash}
        for path in sweep.paths:
            row[path] = p.values[path]
        row["status"] = rec["status"]
        row["error_type"] = rec.get("error_type", "")
        row["error"] = rec.get("error", "")
        if sweep.success:
            row["success"] = _check_success(sweep, rec)
        for m in metric_names:
            v = rec.get("metrics", {}).get(m)
            row[m] = float("nan") if v is None else v
        rows.append(row)
    cols = [*TABLE_FIXED, *sweep.paths, *TABLE_STATUS, *(["success"] if sweep.success else []), *metric_names]
    df = pd.DataFrame(rows, columns=cols)
    for m in metric_names:
        df[m] = pd.to_numeric(df[m], errors="coerce").astype("float64") if df[m].dtype == object and \
            all(isinstance(x, (int, float)) or x is None for x in df[m]) else df[m]
    return df.sort_values("point_id", kind="stable").reset_index(drop=True)


def write_table(df, out_dir: Path):
    """Write results.csv and results.parquet atomically."""
    from cosim.result import atomic_write

    out_dir = Path(out_dir)
    atomic_write(out_dir / RESULTS_CSV, lambda t: df.to_csv(t, index=False))

    def _parquet(t):
        pdf = df.copy()
        for c in pdf.columns:
            if pdf[c].dtype == object:  # mixed-type varied values (e.g. strings and numbers)
                if not all(isinstance(x, str) for x in pdf[c]):
                    pdf[c] = pdf[c].map(lambda x: x if isinstance(x, str) else json.dumps(x))
        pdf.to_parquet(t, index=False)

    atomic_write(out_dir / RESULTS_PARQUET, _parquet)


def read_table(out_dir):
    import pandas as pd

    return pd.read_parquet(Path(out_dir) / RESULTS_PARQUET)


class _Executor:
    """A Dask client on an embedded LocalCluster (processes, 1 thread each) or a scheduler."""

    def __init__(self, workers=None, scheduler=None, connect_timeout=10):
        from distributed import Client

        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError, ValueError) as e:
                raise SweepError(f"--scheduler: cannot connect to {scheduler!r}: {e}") from None
        else:
            import logging

            from distributed import LocalCluster

            n = workers or os.cpu_count() or 1
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def prepare_fmus(sweep: Sweep) -> list:
    """Build (once, in this process) every plant FMU the sweep's points use; return their paths.

    Workers then find them up to date instead of racing to build them."""
    from cosim.master import plant_fmu_path

    plant = sweep.base.get("plant") or {}
    if plant.get("kind", "fmu") != "fmu" and "plant.kind" not in sweep.paths:
        return []
    kinds = {plant.get("fmu", "python")}
    for f in sweep.fields:
        if f.path == "plant.fmu":
            kinds |= set(f.values or f.args)
    return [plant_fmu_path(k) for k in sorted(kinds) if k in ("python", "native")]


def run_sweep(sweep: Sweep, out_dir, workers=None, scheduler=None, client=None, progress=True,
              retry_failed=False, fmu_path=None, run_fn=None, plot=True):
    """Run every point of ``sweep`` not yet in ``out_dir``'s journal; write the table.

    Returns the results table (pandas DataFrame). ``client`` uses an existing
    ``distributed.Client``; otherwise ``scheduler`` (an address) or an embedded
    LocalCluster of ``workers`` processes (default: this machine's cores). ``workers=0``
    runs the points one by one in this process (no Dask).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    run_fn = run_fn or run_point
    fmus = [Path(fmu_path)] if fmu_path is not None else prepare_fmus(sweep)
    fmu_path = None if fmu_path is None else str(fmu_path)
    from cosim.master import fmu_sha256

    points = sweep.points(salt=",".join(fmu_sha256(p) for p in fmus))
    journal = Journal(out_dir / JOURNAL).open()
    records = journal.load()
    if retry_failed:
        records = {h: r for h, r in records.items() if r.get("status") == "ok"}
    todo = [p for p in points if p.hash not in records]
    base_dir = str(Path(sweep.base_source).parent) if sweep.base_source else None
    started = time.time()
    meta = _metadata(sweep, points, records, fmus, complete=False, wall=0.0,
                     backend="local" if workers == 0 else (scheduler or f"LocalCluster({workers or os.cpu_count()})"))
    write_json(out_dir / METADATA, meta)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(points), initial=len(points) - len(todo), desc=sweep.name, unit="run",
                   dynamic_ncols=True, leave=True)

    def done(p, rec):
        rec = {"point_id": p.id, "point_hash": p.hash, "values": p.values, **rec}
        journal.append(rec)
        records[p.hash] = rec
        if bar is not None:
            bar.update(1)
            if rec["status"] != "ok":
                bar.set_postfix_str(f"failed: {sum(r['status'] != 'ok' for r in records.values())}")

    try:
        if todo and workers == 0 and client is None and scheduler is None:
            for p in todo:
                done(p, run_fn(sweep.base, p.values, fmu_path, base_dir))
        elif todo:
            ex = None if client is not None else _Executor(workers, scheduler)
            cl = client if client is not None else ex.client
            try:
                _run_on_dask(cl, run_fn, sweep, todo, fmu_path, base_dir, done)
            finally:
                if ex is not None:
                    ex.close()
    finally:
        journal.close()
        if bar is not None:
            bar.close()
    df = build_table(sweep, points, records)
    write_table(df, out_dir)
    if plot and sweep.plot:
        from cosim import sweep_plots

        sweep_plots.draw(sweep, df, out_dir)
    write_json(out_dir / METADATA, _metadata(sweep, points, records, fmus, complete=True,
                                             wall=time.time() - started, backend=meta["backend"]))
    return df


def _run_on_dask(client, run_fn, sweep, todo, fmu_path, base_dir, done):
    from distributed import as_completed

    base = client.scatter(sweep.base, broadcast=True) if len(todo) > 1 else sweep.base
    futures = {}
    for p in todo:
        fut = client.submit(run_fn, base, p.values, fmu_path, base_dir, key=f"{sweep.name}-{p.hash}",
                            pure=False)
        futures[fut] = p
    try:
        for fut in as_completed(futures, loop=client.loop):
            p = futures[fut]
            try:
                rec = fut.result()
            except Exception as e:  # the worker died (e.g. a crash in the FMU) or the task failed
                rec = {"status": "failed", "error_type": type(e).__name__, "error": f"{type(e).__name__}: {e}",
                       "metrics": {}, "wall_s": float("nan")}
            done(p, rec)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise


def _metadata(sweep, points, records, fmus, complete, wall, backend):
    from cosim.master import fmu_sha256
    from cosim.result import package_versions

    recs = [records[p.hash] for p in points if p.hash in records]
    return {
        "sweep": sweep.name,
        "description": sweep.description,
        "source": sweep.source,
        "base_scenario": sweep.base_source,
        "fields": [f.path for f in sweep.fields],
        "samples": sweep.samples,
        "seed": sweep.seed,
        "points": len(points),
        "done": len(recs),
        "ok": sum(r["status"] == "ok" for r in recs),
        "failed": sum(r["status"] != "ok" for r in recs),
        "complete": bool(complete and len(recs) == len(points)),
        "wall_time_s": wall,
        "backend": backend,
        "versions": package_versions(),
        "fmus": {str(p): fmu_sha256(Path(p)) for p in fmus},
        "record_version": RECORD_VERSION,
    }
