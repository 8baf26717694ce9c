"""The embedded Dask cluster of ``sweep`` and ``benchmark-controllers`` (cosim.studies.cluster.local_cluster) starts
silently when port 8787 (Dask's dashboard default) is taken: no dashboard, and the scheduler's HTTP routes on a
free port of 127.0.0.1, so no "Port 8787 is already in use" warning on every run of a machine with a cluster
(or anything else) on that port."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytest.importorskip("distributed")

_START = """\
import json, warnings
warnings.simplefilter("always")
from cosim.studies.cluster import local_cluster
from distributed import Client
with local_cluster(1) as cluster, Client(cluster) as client:
    assert client.submit(sum, [1, 2]).result() == 3
    import sys
    print(json.dumps([client.scheduler_info()["services"], "distributed.dashboard.scheduler" in sys.modules]))
"""


@pytest.mark.e2e
def test_the_embedded_cluster_starts_without_a_port_warning_when_8787_is_taken():
    held = socket.socket()
    try:
        held.bind(("", 8787))
        held.listen(1)
    except OSError:  # taken by something else already: the case the test is about
        held.close()
        held = None
    try:
        env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "always"}
        p = subprocess.run([sys.executable, "-c", _START], cwd=ROOT, env=env, capture_output=True, text=True,
                           timeout=300)
    finally:
        if held is not None:
            held.close()
    assert p.returncode == 0, p.stderr[-3000:]
    assert "already in use" not in p.stderr and "Warning" not in p.stderr, p.stderr[-3000:]
    services, dashboard_loaded = json.loads(p.stdout.strip().splitlines()[-1])
    assert 8787 not in services.values() and not dashboard_loaded, p.stdout  # the HTTP routes elsewhere, no dashboard
