"""The committed small studies run on the native plant FMU (``plant.fmu: native``: docs/decisions.md, "The main
job's cost"); their tables are the pythonfmu plant FMU's. Points of each committed table, spread over it, run again
on the pythonfmu plant give the committed row's metrics bit for bit."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ("region_of_attraction", "region_of_attraction_motor_limits", "gain_tuning", "robustness")
#: points of each table run again (evenly spread, the first and the last included)
PER_STUDY = 4


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.mark.e2e
@pytest.mark.parametrize("study", STUDIES)
def test_points_of_the_committed_table_are_the_pythonfmu_plants(study):
    import pandas as pd

    from cosim.studies.run import plant_path, run_point
    from cosim.studies.spec import load_sweep

    sweep = load_sweep(ROOT / "scenarios" / "sweeps" / f"{study}.yaml")
    assert sweep.base["plant"]["fmu"] == "native"  # what the committed table was made with
    # the committed table (its CSV: floats written to round trip, read back exactly by pandas' default parser)
    table = pd.read_csv(ROOT / "results" / "studies" / study / "results.csv", keep_default_na=False,
                        na_values=[""]).set_index("point_id")
    points = sweep.points()
    assert len(points) == len(table)
    base = copy.deepcopy(sweep.base)
    base["plant"]["fmu"] = "python"
    base_dir = str(Path(sweep.base_source).parent)
    fmu = plant_path("python")
    chosen = sorted({round(i * (len(points) - 1) / (PER_STUDY - 1)) for i in range(PER_STUDY)})
    for k in chosen:
        p = points[k]
        row = table.loc[p.id]
        for path, value in p.values.items():
            assert row[path] == value, (study, p.id, path)
        rec = run_point(base, p.values, fmu, base_dir)
        assert rec["status"] == row["status"] == "ok", (study, p.id, rec["error"])
        metrics = rec["metrics"]
        assert metrics, (study, p.id)
        differ = {m: (v, row[m]) for m, v in metrics.items() if m in row.index and not _same(
            float("nan") if v is None else float(v), float(row[m]))}
        assert not differ, (study, p.id, differ)
        missing = set(metrics) - set(row.index)
        assert not missing, (study, p.id, missing)
