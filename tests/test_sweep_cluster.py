"""The sweep's embedded Dask workers: forked from a fork server that imported the co-simulation, so a
worker's first run imports nothing of it, with numpy imported under one thread (Dask's worker settings)."""

from __future__ import annotations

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
    assert status == "ok", error
    assert method == "forkserver"
    imported = sorted(m for m in new if m.split(".")[0] in COSIM_PACKAGES)
    assert imported == [], f"add them to cosim.studies.cluster.WORKER_MODULES: {imported}"
    assert env == WORKER_ENV
