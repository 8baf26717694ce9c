"""The sweep's embedded Dask workers: forked from a fork server that imported the co-simulation, so a
worker's first run imports nothing of it, with numpy imported under one thread (Dask's worker settings)."""

from __future__ import annotations

import gc
import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="the sweeps need the studies extra: pip install \"quadcosim[studies]\"")

from cosim.studies.cluster import WORKER_ENV, local_cluster, start_method  # noqa: E402
from cosim.studies.run import run_point  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STEP_XY = ROOT / "scenarios" / "paper" / "step_xy.yaml"
#: packages a run imports; none may be imported by a worker's first run (the FMU's own modules may)
COSIM_PACKAGES = {"cosim", "controllers", "fmu_plant", "fmpy", "numpy", "scipy", "lxml", "pythonfmu", "distributed"}


def _first_run_imports(base, base_dir):
    before = set(sys.modules)
    rec = run_point(base, {"duration": 0.2}, None, base_dir)
    new = sorted(set(sys.modules) - before)
    import multiprocessing

    return rec["status"], rec["error"], new, multiprocessing.get_start_method(allow_none=True)


def _fork_server_environment():
    """The environment the worker's parent (the fork server, where numpy was imported) started with."""
    raw = Path(f"/proc/{os.getppid()}/environ").read_bytes().split(b"\0")
    env = dict(item.decode().split("=", 1) for item in raw if b"=" in item)
    return {k: env.get(k) for k in WORKER_ENV}


@pytest.mark.skipif(start_method() != "forkserver" or not Path("/proc/self/environ").exists(),
                    reason="no fork server (or no /proc) on this platform")
def test_a_workers_first_run_imports_nothing_of_the_co_simulation_and_numpy_has_one_thread():
    import yaml
    from distributed import Client

    from cosim.master import plant_fmu_path

    plant_fmu_path("python")  # built here, not in the worker
    base = yaml.safe_load(STEP_XY.read_text())
    with local_cluster(1, ("cosim.studies.run",)) as cluster, Client(cluster) as client:
        status, error, new, method = client.submit(_first_run_imports, base, str(STEP_XY.parent), pure=False).result()
        (env,) = client.run(_fork_server_environment).values()
        (frozen,) = client.run(gc.get_freeze_count).values()
    assert status == "ok", error
    assert frozen > 50_000  # the start-up heap (Dask, the co-simulation) is out of the full collections
    assert method == "forkserver"
    imported = sorted(m for m in new if m.split(".")[0] in COSIM_PACKAGES)
    assert imported == [], f"add them to cosim.studies.cluster.WORKER_MODULES: {imported}"
    assert env == WORKER_ENV


def _timed_run(base, values, fmu_path=None, base_dir=None):
    """run_point, with its start time; the first point (x = -5 mm) takes 1.5 s more."""
    import time

    started = time.time()
    if values["initial_state.x"] == -0.005:
        time.sleep(1.5)
    return {**run_point(base, values, fmu_path, base_dir), "started": started}


def test_a_slow_point_holds_up_no_other_point(tmp_path):
    """Batches are handed out a few at a time as workers free up (cut by cost): while one worker runs a
    slow point, the other goes on with the points after it; every point runs once."""
    import json

    import yaml

    from cosim.studies.common import JOURNAL
    from cosim.studies.run import run_sweep
    from cosim.studies.spec import load_sweep

    base = yaml.safe_load(STEP_XY.read_text())
    base["duration"] = 1.0
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(
        {"name": "order", "base": "base.yaml", "vary": {"initial_state.x": {"linspace": [-0.005, 0.005, 24]}}}))
    sweep = load_sweep(tmp_path / "s.yaml")
    df = run_sweep(sweep, tmp_path / "out", workers=2, progress=False, plot=False, run_fn=_timed_run)
    assert (df["status"] == "ok").all() and list(df["point_id"]) == list(range(24))
    recs = [json.loads(line) for line in (tmp_path / "out" / JOURNAL).read_text().splitlines()]
    assert sorted(r["point_id"] for r in recs) == list(range(24))  # each once
    first = next(r for r in recs if r["point_id"] == 0)
    assert len({r["pid"] for r in recs}) == 2
    # while the slow point ran, the other worker went on with the points after it (none waited behind it)
    meanwhile = [r["point_id"] for r in recs if r["pid"] != first["pid"]
                 and first["started"] <= r["started"] <= first["started"] + 1.5]
    assert meanwhile, "the other worker waited"
    other = sorted((r for r in recs if r["pid"] != first["pid"]), key=lambda r: r["started"])
    gaps = [b["started"] - (a["started"] + a["wall_s"]) for a, b in zip(other, other[1:])]
    assert max(gaps) < 0.5, gaps  # never idle: no point waited behind the slow one
    held = [r["point_id"] for r in recs if r["pid"] == first["pid"] and r["point_id"] != 0]
    assert all(first["started"] + 1.5 <= r["started"] for r in recs if r["point_id"] in held)


def _frozen_run(base, values, fmu_path=None, base_dir=None):
    return {**run_point(base, values, fmu_path, base_dir), "frozen": gc.get_freeze_count()}


def test_points_run_in_this_process_with_the_heap_frozen_and_unfrozen_after(tmp_path):
    import json

    import yaml

    from cosim.studies.common import JOURNAL
    from cosim.studies.run import run_sweep
    from cosim.studies.spec import load_sweep

    base = yaml.safe_load(STEP_XY.read_text())
    base["duration"] = 0.2
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(
        {"name": "frozen", "base": "base.yaml", "vary": {"initial_state.x": {"values": [0.0, 0.001]}}}))
    assert gc.get_freeze_count() == 0
    run_sweep(load_sweep(tmp_path / "s.yaml"), tmp_path / "out", workers=0, progress=False, plot=False,
              run_fn=_frozen_run)
    assert gc.get_freeze_count() == 0
    recs = [json.loads(line) for line in (tmp_path / "out" / JOURNAL).read_text().splitlines()]
    assert all(r["frozen"] > 10_000 for r in recs), [r["frozen"] for r in recs]
