"""The results table of a sweep: one row per point (sorted by point id) with the point id and
hash, the varied values, ``status`` ('ok' or 'failed'), ``error_type``, ``error``, ``success``
(when the sweep has criteria) and the metrics of each run. Written atomically as
``DIR/results.csv`` and ``DIR/results.parquet``; nothing in it depends on the machine.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from .common import RESULTS_CSV, RESULTS_PARQUET

TABLE_FIXED = ("point_id", "point_hash")
TABLE_STATUS = ("status", "error_type", "error")


def check_success(sweep, rec: dict):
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


def build_table(sweep, points: Sequence, records: Mapping):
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
            row["success"] = check_success(sweep, rec)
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
