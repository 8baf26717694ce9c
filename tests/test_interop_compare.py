"""The same closed loop three ways: in-process PD, PD FMU (both in the project's master) and libcosim."""

from __future__ import annotations

import pytest

pytest.importorskip("libcosimpy")

from cosim.interop_cli import TOLERANCE, compare, format_report  # noqa: E402

SAME_ORDER = "in_process_pd vs pd_fmu (master, same order)"
JACOBI = "libcosim vs master jacobi (pd_fmu)"
LAG = "libcosim vs master gauss-seidel (in-process pd)"


@pytest.mark.parametrize("controller", [
    {"type": "pd"},  # the paper's finite-difference phidot_des (one-sample derivative kick)
    {"type": "pd", "phidot_des": "analytic", "sample_period": 0.002, "gains": {"kp_y": 6.0}},
])
def test_three_ways_agree(plant_fmu, pd_fmu, controller):
    scenario = {"name": "compare", "duration": 2.0, "controller": controller, "setpoint": {"x": 1.0, "y": 1.0},
                "initial_state": {"y": 0.2}}
    report = compare(scenario, plant_fmu=plant_fmu, pd_fmu=pd_fmu)
    print(format_report(report))
    assert report["steps"] == 2000
    assert report["max"][SAME_ORDER] <= TOLERANCE
    assert report["max"][JACOBI] <= TOLERANCE
    assert report["ok"]
    # the comparison can see differences: libcosim's one-step lag is visible against the
    # Gauss-Seidel master, and the trajectories are not trivial
    assert report["max"][LAG] > 1e-6
    assert report["range"]["x"] > 0.9 and report["range"]["y"] > 0.7 and report["range"]["u2"] > 0
