"""The results table of a sweep: one row per point (sorted by point id) with the point id and
hash, the varied values, ``status`` ('ok' or 'failed'), ``error_type``, ``error``, ``success``
(when the sweep has criteria) and the metrics of each run. Written atomically as
``DIR/results.csv`` and ``DIR/results.parquet``; nothing in it depends on the machine.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from .common import RESULTS_CSV, RESULTS_PARQUET

TABLE_FIXED = ("point_id", "point_hash")
#: results.parquet holds row groups of at most this many rows (a larger table is converted and written one
#: row group at a time: at 10^5 rows pyarrow then holds one group's columns, not the whole table's, beside the
#: DataFrame); a table of at most this many rows is one row group, the file pandas' to_parquet writes
ROW_GROUP = 1 << 14
TABLE_STATUS = ("status", "error_type", "error")


class Record:
    """What the table reads of a point's record, kept small: a sweep of 10^5 points holds 10^5 of them
    (status and error type interned, the metric names a tuple shared by every record that has them)."""

    __slots__ = ("status", "error_type", "error", "keys", "values")
    _names: dict = {}

    def __init__(self, rec: dict):
        metrics = rec.get("metrics") or {}
        keys = tuple(metrics)
        self.keys = Record._names.setdefault(keys, keys)
        self.values = tuple(metrics.values())
        self.status = sys.intern(str(rec["status"]))
        self.error_type = sys.intern(str(rec.get("error_type", "")))
        self.error = rec.get("error", "")

    def __getitem__(self, key):
        if key == "metrics":
            return dict(zip(self.keys, self.values))
        return getattr(self, key)

    def get(self, key, default=None):
        return self[key] if key in ("status", "error_type", "error", "metrics") else default


def check_success(sweep, rec):
    if not sweep.success:
        return None
    if rec["status"] != "ok":
        return False
    metrics = rec["metrics"]
    for metric, bounds in sweep.success.items():
        v = metrics.get(metric)
        if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
            return False
        if "min" in bounds and v < bounds["min"]:
            return False
        if "max" in bounds and v > bounds["max"]:
            return False
    return True


def build_table(sweep, points: Sequence, records: Mapping):
    """The results table (pandas DataFrame, sorted by point id) of the points that have a record
    (:class:`Record` or a record dict), built column by column (no row objects: 10^5 rows stay small)."""
    import pandas as pd

    seen_keys, metric_names, seen = set(), [], set()
    for p in points:
        rec = records.get(p.hash)
        if rec is None:
            continue
        keys = rec.keys if isinstance(rec, Record) else tuple(rec.get("metrics", {}))
        if keys in seen_keys:
            continue
        seen_keys.add(keys)
        for k in keys:
            if k not in seen:
                seen.add(k)
                metric_names.append(k)
    metric_names.sort()
    import numpy as np

    cols = [*TABLE_FIXED, *sweep.paths, *TABLE_STATUS, *(["success"] if sweep.success else []), *metric_names]
    data = {c: [] for c in cols if c not in metric_names}
    n_rows = sum(p.hash in records for p in points)
    # a metric column is a float64 array filled in place while its values are floats (or None: NaN), what
    # pandas makes of a list of them, without the list (10^5 rows x the metrics: 8 bytes a cell, not 8 + the
    # list's); a column with any other value (a bool, a text) is made a list again, as before (_metric_list)
    arrays = {m: np.empty(n_rows) for m in metric_names}
    fixed = [(c, data[c]) for c in ("point_id", "point_hash", "status", "error_type", "error")]
    paths = [(path, data[path]) for path in sweep.paths]
    success = data.get("success")
    nan = float("nan")
    row = 0
    for p in points:
        rec = records.get(p.hash)
        if rec is None:
            continue
        metrics = rec["metrics"] if isinstance(rec, Record) else rec.get("metrics", {})
        for c, col in fixed:
            col.append(p.id if c == "point_id" else p.hash if c == "point_hash" else
                       rec["status"] if c == "status" else rec.get(c, ""))
        values = p.values
        for path, col in paths:
            col.append(values[path])
        if success is not None:
            success.append(check_success(sweep, {"status": rec["status"], "metrics": metrics}))
        for m, a in list(arrays.items()):
            v = metrics.get(m)
            if v is None:
                a[row] = nan
            elif type(v) is float:
                a[row] = v
            else:
                del arrays[m]
                data[m] = None  # made below from the records
        row += 1
    for m in metric_names:
        if m in data:
            data[m] = _metric_list(points, records, m)
    data = {c: arrays[c] if c in arrays else data[c] for c in cols}
    arrays.clear()
    df = pd.DataFrame(data, columns=cols, copy=False)
    data.clear()  # the lists go before the conversions below (the peak memory of a 10^5-row table)
    for m in metric_names:
        df[m] = pd.to_numeric(df[m], errors="coerce").astype("float64") if df[m].dtype == object and \
            all(isinstance(x, (int, float)) or x is None for x in df[m]) else df[m]
    if df["point_id"].is_monotonic_increasing:  # the points come in id order: no sorted copy needed
        return df
    return df.sort_values("point_id", kind="stable").reset_index(drop=True)


def _metric_list(points, records, m) -> list:
    """Metric ``m`` of every point with a record, as a list (NaN for none), the form pandas converts."""
    nan, out = float("nan"), []
    for p in points:
        rec = records.get(p.hash)
        if rec is not None:
            v = (rec["metrics"] if isinstance(rec, Record) else rec.get("metrics", {})).get(m)
            out.append(nan if v is None else v)
    return out


def write_table(df, out_dir: Path):
    """Write results.csv and results.parquet atomically."""
    from cosim.result import atomic_write

    out_dir = Path(out_dir)
    atomic_write(out_dir / RESULTS_CSV, lambda t: df.to_csv(t, index=False))

    def _parquet(t):
        pdf = df.copy(deep=False)  # only the mixed columns below are replaced (in the copy): no copy of the rest
        for c in pdf.columns:
            if pdf[c].dtype == object:  # mixed-type varied values (e.g. strings and numbers)
                if not all(isinstance(x, str) for x in pdf[c]):
                    pdf[c] = pdf[c].map(lambda x: x if isinstance(x, str) else json.dumps(x))
        if len(pdf) <= ROW_GROUP:
            pdf.to_parquet(t, index=False)
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        schema = pa.Schema.from_pandas(pdf, preserve_index=False)  # (the whole table's types and pandas metadata)
        with pq.ParquetWriter(t, schema, compression="snappy") as writer:
            for i in range(0, len(pdf), ROW_GROUP):
                writer.write_table(pa.Table.from_pandas(pdf.iloc[i:i + ROW_GROUP], schema=schema,
                                                        preserve_index=False))

    atomic_write(out_dir / RESULTS_PARQUET, _parquet)


def read_table(out_dir):
    import pandas as pd

    return pd.read_parquet(Path(out_dir) / RESULTS_PARQUET)
