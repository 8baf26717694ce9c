"""The same closed loop in every engine of the registry: in-process PD and PD FMU (both in the project's master),
libcosim, ecos (ecospy and its CLI), fmpy's simulate_ssp."""

from __future__ import annotations

import pytest

pytest.importorskip("libcosimpy")

from cosim.interop.compare import TOLERANCE, compare, format_report  # noqa: E402
from cosim.interop.engines import ENGINES  # noqa: E402

SAME_ORDER = "in_process_pd vs pd_fmu (master, same order)"
JACOBI = "libcosim vs master jacobi"
LAG = "libcosim vs master gauss-seidel (in-process pd)"


@pytest.mark.parametrize("controller, y0", [
    ({"type": "pd"}, 0.0),  # the paper's finite-difference phidot_des (one-sample derivative kick)
    ({"type": "pd", "sample_period": 0.002, "gains": {"kp_y": 6.0}}, 0.2),
])
def test_every_engine_agrees(plant_fmu, pd_fmu, controller, y0):
    scenario = {"name": "compare", "duration": 2.0, "controller": controller, "setpoint": {"x": 1.0, "y": 1.0},
                "initial_state": {"y": y0}}
    report = compare(scenario, plant_fmu=plant_fmu, pd_fmu=pd_fmu)
    print(format_report(report))
    assert report["steps"] == 2000
    assert report["max"][SAME_ORDER] <= TOLERANCE
    assert report["max"][JACOBI] <= TOLERANCE
    assert report["ok"]
    # every engine installed here ran (none skipped) and was checked, but fmpy when an output starts off 0
    assert report["skipped"] == {}
    engines = {p.split(" ", 1)[0] for p in report["checked"][1:]}
    assert engines == set(ENGINES) - {"master"} - ({"fmpy"} if y0 else set())
    if y0:  # fmpy starts the plant's y connector at 0 instead of 0.2: reported, not checked
        assert "fmpy starts every connector at 0" in report["info"]["fmpy vs master jacobi"]
    # the comparison can see differences: libcosim's one-step lag is visible against the
    # Gauss-Seidel master, and the trajectories are not trivial
    assert report["max"][LAG] > 1e-6
    assert report["range"]["x"] > 0.9 and report["range"]["y"] > 0.7 and report["range"]["u2"] > 0


def test_cli_export_run_compare(plant_fmu, pd_fmu, tmp_path, capsys):
    import json

    from quadcosim.cli import main

    sc = tmp_path / "loop.yaml"
    sc.write_text("name: loop\nduration: 0.5\ncontroller: {type: pd}\nsetpoint: {x: 0.5, y: 0.5}\n")
    fmus = ["--plant-fmu", str(plant_fmu), "--pd-fmu", str(pd_fmu)]
    ssp = tmp_path / "loop.ssp"
    assert main(["export-ssp", str(sc), "--out", str(ssp), *fmus]) == 0 and ssp.is_file()
    assert main(["run-ssp", str(ssp), "--engine", "libcosim", "--out", str(tmp_path / "lib")]) == 0
    assert (tmp_path / "lib" / "result.csv").is_file()
    capsys.readouterr()
    assert main(["compare", str(sc), *fmus, "--json", str(tmp_path / "r.json")]) == 0
    assert "libcosim vs master jacobi" in capsys.readouterr().out
    assert json.loads((tmp_path / "r.json").read_text())["ok"] is True
    # a scenario the SSP cannot express: exit code 2 and the key named
    sc.write_text(sc.read_text() + "disturbances: [{type: constant, signal: wind_fx, value: 0.1}]\n")
    assert main(["export-ssp", str(sc), "--out", str(ssp), *fmus]) == 2
    assert "disturbances" in capsys.readouterr().err
