"""results.parquet above ROW_GROUP rows is written one row group at a time (memory at 10^5 points): the table
read back, its schema and its pandas metadata are those of pandas' own to_parquet; at most ROW_GROUP rows it is
that file byte for byte (the committed studies' tables stay as they are)."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest

pq = pytest.importorskip("pyarrow.parquet")

from cosim.studies import table as T  # noqa: E402


def _frame(n, rng):
    return pd.DataFrame({
        "point_id": np.arange(n), "point_hash": [f"{i:064x}" for i in range(n)],
        "initial_state.phi": rng.normal(size=n), "status": ["ok" if i % 7 else "failed" for i in range(n)],
        "error": ["" if i % 7 else "diverged" for i in range(n)], "success": [bool(i % 3) for i in range(n)],
        "recovery_time": np.where(rng.random(n) < 0.2, np.nan, rng.random(n)),
        "plant.fmu": [("native" if i % 2 else 2) for i in range(n)],  # mixed varied values: JSON text
    })


def _pandas_bytes(df):
    ref = df.copy(deep=False)
    if ref["plant.fmu"].dtype == object:  # (write_table's rule for mixed columns)
        ref["plant.fmu"] = ref["plant.fmu"].map(lambda x: x if isinstance(x, str) else json.dumps(x))
    buf = io.BytesIO()
    ref.to_parquet(buf, index=False)
    return buf.getvalue()


@pytest.mark.parametrize("n", [1, 99, 100, 101, 350])
def test_row_groups_read_back_as_pandas_file(tmp_path, monkeypatch, n):
    monkeypatch.setattr(T, "ROW_GROUP", 100)
    df = _frame(n, np.random.default_rng(n))
    T.write_table(df, tmp_path)
    got, ref = (tmp_path / "results.parquet").read_bytes(), _pandas_bytes(df)
    f = pq.ParquetFile(tmp_path / "results.parquet")
    assert f.metadata.num_row_groups == max(1, -(-n // 100))
    assert f.schema_arrow.equals(pq.read_schema(io.BytesIO(ref)), check_metadata=True)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "results.parquet"), pd.read_parquet(io.BytesIO(ref)))
    if n <= 100:
        assert got == ref


def test_metric_columns_keep_the_types_pandas_gave_them():
    """Float metrics fill float64 arrays in place; a column with a bool or a text is a list again, so each column's
    type is the one pandas gives the list of its values (floats and None: float64 with NaN; bools: bool;
    floats and bools: float64; a text: object)."""
    class P:
        def __init__(self, i):
            self.id, self.hash, self.values = i, f"h{i}", {"a": i}

    class S:
        paths, success = ["a"], None

    pts = [P(i) for i in range(4)]
    ms = [{"f": 0.5, "b": True, "fb": 1.5, "t": 0.1}, {"f": None, "b": False, "fb": False, "t": "x"},
          {"b": True, "fb": 2.0, "t": 0.3}, {"f": 2.0, "b": False, "fb": None, "t": None}]
    recs = {p.hash: T.Record({"status": "ok", "metrics": m}) for p, m in zip(pts, ms)}
    df = T.build_table(S, pts, recs)
    assert str(df["f"].dtype) == "float64" and np.isnan(df["f"][1]) and np.isnan(df["f"][2]) and df["f"][3] == 2.0
    assert str(df["b"].dtype) == "bool" and list(df["b"]) == [True, False, True, False]
    assert str(df["fb"].dtype) == "float64" and list(df["fb"][:3]) == [1.5, 0.0, 2.0]
    assert df["t"].dtype == object and df["t"][1] == "x" and df["t"][0] == 0.1
