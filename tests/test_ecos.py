"""SSPs of native FMUs in FMI hosts nobody here wrote (docs/decisions.md, "Without Python"): ecospy in-process, its ``ecos`` CLI
(a process without Python), libcosimpy and fmpy's ``simulate_ssp``, against the project's master in the
same exchange order (Jacobi: every engine here steps all components from the values of the previous step).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from cosim.interop.ecos import parameter_set_name, run_ssp_ecos, run_ssp_ecos_cli
from cosim.interop.ssp_export import export_ssp
from cosim.interop.ssp_format import PARAMETER_FILE, PARAMETER_SET
from cosim.interop.ssp_load import load_ssp
from cosim.interop.ssp_run import run_ssp, run_ssp_libcosim
from fmu_plant.plant_fmu import PLANT_OUTPUTS

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "results" / "ppo" / "policy"
STEP_XY = ROOT / "scenarios" / "paper" / "step_xy.yaml"


def _step_xy(**changes):
    doc = yaml.safe_load(STEP_XY.read_text())
    doc.update(changes)
    return doc


@pytest.fixture(scope="module")
def native_pd_ssp(tmp_path_factory):
    return export_ssp(STEP_XY, tmp_path_factory.mktemp("ssp") / "step_xy_native.ssp", fmu="native")


@pytest.fixture(scope="module")
def policy_ssp(tmp_path_factory):
    return export_ssp(_step_xy(duration=5.0), tmp_path_factory.mktemp("ssp") / "step_xy_policy.ssp",
                      fmu="native", controller="policy", policy=POLICY)


def _master_jacobi(ssp):
    res = run_ssp(ssp, exchange="jacobi")
    return {name: np.asarray(res[name])[1:] for name in res.names}


def _check_against_master(got: dict, ref: dict, controller: str, atol: float):
    outputs = [f"plant.{s}" for s in PLANT_OUTPUTS] + [f"{controller}.u1", f"{controller}.u2"]
    assert set(outputs) <= set(got)
    for key in outputs:
        np.testing.assert_allclose(got[key], ref[key.split(".")[1]], rtol=0, atol=atol, err_msg=key)


def test_the_native_package_has_one_parameter_set_for_every_component(native_pd_ssp):
    with load_ssp(native_pd_ssp) as system:
        assert parameter_set_name(system) == PARAMETER_SET
        assert {c.name for c in system.components.values()} == {"plant", "pd"}
    with zipfile.ZipFile(native_pd_ssp) as z:
        assert sorted(n for n in z.namelist() if n.endswith(".fmu")) == [
            "resources/PDControllerNative.fmu", "resources/PlanarQuadrotorNative.fmu"]
        assert PARAMETER_FILE in z.namelist()


@pytest.mark.parametrize("which", ["pd", "policy"])
def test_ecospy_in_process_matches_the_master(native_pd_ssp, policy_ssp, which):
    ssp = native_pd_ssp if which == "pd" else policy_ssp
    got = run_ssp_ecos(ssp)
    ref = _master_jacobi(ssp)
    n = 10000 if which == "pd" else 5000
    assert len(got["time"]) == n and abs(got["time"][-1] - n * 1e-3) < 1e-9  # to the end
    _check_against_master(got, ref, which, 1e-9)
    assert abs(got["plant.x"][-1] - 1.0) < 0.05 and abs(got["plant.y"][-1] - 1.0) < 0.05  # setpoint applied


@pytest.mark.parametrize("which", ["pd", "policy"])
def test_ecos_cli_without_python_matches_the_master(native_pd_ssp, policy_ssp, tmp_path, which):
    """The CLI's CSV prints six decimals (std::to_string): equal to the master within that rounding."""
    ssp = native_pd_ssp if which == "pd" else policy_ssp
    stop = 10.0 if which == "pd" else 5.0
    proc, got = run_ssp_ecos_cli(ssp, tmp_path / "run", 1e-3, stop, parameter_set=PARAMETER_SET)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    ref = _master_jacobi(ssp)
    assert len(got["time"]) == round(stop / 1e-3)
    _check_against_master(got, ref, which, 5.0000001e-7)
    assert abs(got["plant.x"][-1] - 1.0) < 0.05


def test_ecos_cli_applies_no_binding_without_the_set_name(native_pd_ssp, tmp_path):
    """Why run-ssp --engine ecos passes --parameterSet: ecos applies only a named set (the vehicle stays put)."""
    proc, got = run_ssp_ecos_cli(native_pd_ssp, tmp_path / "run", 1e-3, 1.0)
    assert proc.returncode == 0, proc.stderr
    assert np.max(np.abs(got["plant.x"])) == 0.0 and np.max(np.abs(got["pd.u2"])) == 0.0


@pytest.mark.parametrize("which", ["pd", "policy"])
def test_libcosim_matches_the_master(native_pd_ssp, policy_ssp, which):
    ssp = native_pd_ssp if which == "pd" else policy_ssp
    got = run_ssp_libcosim(ssp)
    _check_against_master(got, _master_jacobi(ssp), which, 1e-9)
    assert abs(got["plant.x"][-1] - 1.0) < 0.05


@pytest.mark.parametrize("which", ["native", "python"])
def test_fmpy_simulate_ssp_runs_60s_of_float_time(tmp_path, which):
    """fmpy's simulate_ssp adds t += h in floats: with the relative sample tolerance the PD FMUs run the
    60 s to the end and the controller output keeps changing after t = 8 s (it froze or failed at 7.981 s)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    ssp = export_ssp(_step_xy(duration=60.0), tmp_path / "step_xy_60.ssp", fmu=which)
    res = simulate_ssp(str(ssp), stop_time=60.0, step_size=1e-3, parameter_set=read_ssv(str(ssp), PARAMETER_FILE))
    assert abs(res["time"][-1] - 60.0) < 2e-3
    u2 = res["pd.u2"]
    t = res["time"]
    late = u2[(t > 8.0) & (t < 12.0)]
    assert np.count_nonzero(np.diff(late)) > 0.95 * (len(late) - 1)
    ref = _master_jacobi(ssp)
    n = min(len(u2), len(ref["u2"]))
    # fmpy records the connectors after the exchange of step k: the master's values after step k
    np.testing.assert_allclose(res["plant.x"][:n], ref["x"][:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(u2[:n], ref["u2"][:n], rtol=0, atol=1e-9)


def test_fmu_manipulation_toolbox_container_matches_the_master(native_pd_ssp, tmp_path):
    """fmucontainer builds one FMU from the package (its SSP import drops the bindings, so the description
    carries the parameter set as start values); fmpy runs it; parallel mode = Jacobi = the master's."""
    from fmpy import simulate_fmu

    from cosim.interop.toolbox import build_container

    fmu = build_container(native_pd_ssp, tmp_path / "container")
    res = simulate_fmu(str(fmu), stop_time=10.0, step_size=1e-3, output_interval=1e-3)
    ref = _master_jacobi(native_pd_ssp)
    # the container records t_0..t_N; the master's rows after t_0
    for s in PLANT_OUTPUTS:
        np.testing.assert_allclose(res[f"plant.{s}"][1:], ref[s], rtol=0, atol=1e-9, err_msg=s)
    assert abs(res["plant.x"][-1] - 1.0) < 0.05


def test_run_ssp_engine_ecos_has_the_keys_of_libcosim_and_compare_checks_it(native_pd_ssp, capsys):
    import json

    from cosim.interop.compare import compare
    from quadcosim.cli import main

    finals = {}
    for engine in ("ecos", "libcosim"):
        assert main(["run-ssp", str(native_pd_ssp), "--engine", engine, "--json"]) == 0
        finals[engine] = json.loads(capsys.readouterr().out)
    assert finals["ecos"].keys() == finals["libcosim"].keys()
    assert all(abs(finals["ecos"][k] - finals["libcosim"][k]) < 1e-9 for k in finals["ecos"])
    assert main(["run-ssp", str(native_pd_ssp), "--engine", "ecos", "--exchange", "gauss-seidel"]) == 2
    report = compare(_step_xy(duration=2.0))
    for pair in ("ecos vs master jacobi", "ecos-cli vs master jacobi (native fmus)"):
        assert pair in report["checked"] and report["max"][pair] <= report["tolerances"][pair]
    assert report["ok"]


def test_an_fmu_error_in_ecos_is_not_silent(tmp_path):
    """Ecos steps on after a failed fmi2DoStep (the PD's outputs would stay frozen): both runners read its
    debug log and refuse the run, naming the FMU and its message."""
    from cosim.interop.ecos import EcosFMUError, fmu_errors

    ssp = export_ssp(_step_xy(duration=0.03, controller={"type": "pd", "sample_period": 0.002}),
                     tmp_path / "skips.ssp", fmu="native")
    with pytest.raises(EcosFMUError, match="PDControllerNative.fmu returned fmi2Error: the step from t = 0.0 of "
                                           "0.003 s jumps over the sample instant t = 0.002"):
        run_ssp_ecos(ssp, step_size=0.003)
    proc, got = run_ssp_ecos_cli(ssp, tmp_path / "cli", 0.003, 0.03, parameter_set=PARAMETER_SET)
    assert got is None and fmu_errors(proc.stdout)[0][:2] == ("PDControllerNative.fmu", "fmi2Error")
    assert run_ssp_ecos(ssp, step_size=0.002)["plant.x"].size == 15  # a step that divides the period runs
