"""FMI Cross-Check artefacts of the plant FMU reproduce: _in.csv under _ref.opt gives _ref.csv."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.cross_check.validate_vendor_repo import validate_test_fmu
from fmpy.util import read_csv

from cosim.interop.crosscheck import MAX_CSV_BYTES, export_crosscheck, read_ref_opt
from fmikit.errors import SimulationError
from fmu_plant.dynamics import step as plant_step
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS


@pytest.fixture(scope="module")
def model_dirs(plant_fmu, tmp_path_factory):
    return export_crosscheck(tmp_path_factory.mktemp("xc"), fmu=plant_fmu)


def test_layout_and_rules(model_dirs):
    # only the platform the reference was simulated on (the FMU's win64 binary was never run here)
    assert [d.parts[-6:-3] for d in model_dirs] == [("2.0", "cs", "linux64")]
    assert "win64" in (model_dirs[0] / "ReadMe.md").read_text()  # named as not run
    for d in model_dirs:
        names = sorted(p.name for p in d.iterdir())
        assert names == ["PlanarQuadrotor.fmu", "PlanarQuadrotor_in.csv", "PlanarQuadrotor_ref.csv",
                         "PlanarQuadrotor_ref.opt", "ReadMe.md"]
        assert validate_test_fmu(str(d.resolve())) == []  # fmpy's check of the cross-check rules
        for csv in ("PlanarQuadrotor_in.csv", "PlanarQuadrotor_ref.csv"):
            assert (d / csv).stat().st_size < MAX_CSV_BYTES
            assert (d / csv).read_text().splitlines()[0].startswith('"time",')
    d = model_dirs[0]
    assert (d / "PlanarQuadrotor_in.csv").read_text().splitlines()[0] == ",".join(
        f'"{n}"' for n in ("time", *PLANT_INPUTS))
    opts = read_ref_opt(d / "PlanarQuadrotor_ref.opt")
    assert opts == {"StartTime": 0.0, "StopTime": 10.0, "StepSize": 0.01, "RelTol": 1e-4}


def test_in_csv_under_ref_opt_reproduces_ref_csv(model_dirs):
    d = model_dirs[0]
    opts = read_ref_opt(d / "PlanarQuadrotor_ref.opt")
    inputs = read_csv(d / "PlanarQuadrotor_in.csv")
    ref = read_csv(d / "PlanarQuadrotor_ref.csv")
    res = simulate_fmu(str(d / "PlanarQuadrotor.fmu"), start_time=opts["StartTime"], stop_time=opts["StopTime"],
                       step_size=opts["StepSize"], output_interval=opts["StepSize"],
                       relative_tolerance=opts["RelTol"], input=inputs, output=list(PLANT_OUTPUTS))
    assert len(res) == len(ref) == 1001
    np.testing.assert_allclose(res["time"], ref["time"], rtol=0, atol=1e-12)
    for s in PLANT_OUTPUTS:
        assert np.max(np.abs(res[s] - ref[s])) <= 1e-9, s
    assert np.ptp(ref["x"]) > 1.0 and np.ptp(ref["y"]) > 1.0 and np.ptp(ref["phi"]) > 1e-3


def test_ref_csv_is_the_plant_dynamics(model_dirs):
    """The reference is right, not only self-consistent: the FMU's integrator stepped directly
    with the held inputs of _in.csv gives _ref.csv."""
    d = model_dirs[0]
    inputs = read_csv(d / "PlanarQuadrotor_in.csv")
    ref = read_csv(d / "PlanarQuadrotor_ref.csv")
    x = np.zeros(6)
    worst = 0.0
    for k in range(len(ref) - 1):
        x = plant_step(x, [inputs[n][k] for n in PLANT_INPUTS], dt=0.01)
        worst = max(worst, max(abs(x[i] - ref[s][k + 1]) for i, s in enumerate(PLANT_OUTPUTS)))
    assert worst <= 1e-9


def test_bad_ref_opt_is_an_error_naming_the_line(tmp_path):
    p = tmp_path / "M_ref.opt"
    p.write_text("StartTime,0\nStopTime,ten\n")
    with pytest.raises(SimulationError, match=r"M_ref.opt:2: expected 'Key,number'"):
        read_ref_opt(p)
    p.write_text("StartTime,0\nStopTime,1\n")
    with pytest.raises(SimulationError, match="missing StepSize, RelTol"):
        read_ref_opt(p)
