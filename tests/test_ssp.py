"""SSP 1.0 export of the closed loop (plant FMU + PD controller FMU): loading, running, errors."""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from cosim.interop.ssp_export import export_ssp
from cosim.interop.ssp_format import NS, SSD_NAME, SSPError
from cosim.interop.ssp_load import load_ssp
from cosim.interop.ssp_run import run_ssp
from cosim.master import run_scenario
from fmikit.errors import ScenarioError
from fmu_plant.plant_fmu import PLANT_OUTPUTS

SCENARIO = {
    "name": "ssp_step",
    "duration": 1.5,
    "plant": {"params": {"m": 0.2}},
    "initial_state": {"x": 0.1, "y": -0.1, "phi": 0.02},
    "controller": {"type": "pd", "gains": {"kp_x": 3.0, "kd_phi": 0.009}, "model": {"m": 0.19}},
    "setpoint": {"x": 1.0, "y": 0.5},
}


@pytest.fixture(scope="module")
def ssp(plant_fmu, pd_fmu, tmp_path_factory):
    return export_ssp(SCENARIO, tmp_path_factory.mktemp("ssp") / "loop.ssp", plant_fmu=plant_fmu, pd_fmu=pd_fmu)


def _params(root, component):
    comp = root.find(f"ssd:System/ssd:Elements/ssd:Component[@name='{component}']", NS)
    out = {}
    for p in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet/"
                           "ssv:Parameters/ssv:Parameter", NS):
        el = p[0]
        out[p.get("name")] = el.get("value") if el.tag.endswith("String") else float(el.get("value"))
    return out


def test_export_writes_ssd_fmus_and_scenario_values(ssp, plant_fmu, pd_fmu):
    with zipfile.ZipFile(ssp) as z:
        assert sorted(z.namelist()) == [SSD_NAME, "resources/PDController.fmu", "resources/PlanarQuadrotor.fmu",
                                        "resources/default.ssv"]
        assert z.read("resources/PDController.fmu") == pd_fmu.read_bytes()
        root = ET.fromstring(z.read(SSD_NAME))
        ssv = ET.fromstring(z.read("resources/default.ssv"))
    assert root.get("version") == "1.0"
    # one parameter set, the same name on every component (ecos applies one named set per run)
    assert [ps.get("name") for ps in root.iterfind(".//ssv:ParameterSet", NS)] == ["default", "default"]
    qualified = {p.get("name"): p[0].get("value") for p in ssv.iterfind("ssv:Parameters/ssv:Parameter", NS)}
    assert float(qualified["plant.m"]) == 0.2 and float(qualified["pd.x_des"]) == 1.0  # for fmpy's simulate_ssp
    plant, pd = _params(root, "plant"), _params(root, "pd")
    assert plant["m"] == 0.2 and plant["x0"] == 0.1 and plant["phi0"] == 0.02
    assert pd["kp2"] == 3.0 and pd["kd3"] == 0.009 and pd["m"] == 0.19
    assert (pd["x_des"], pd["y_des"]) == (1.0, 0.5)
    # every value is a number: no ssv:String anywhere (OMSimulator's CLI aborts on a String binding, fmpy cannot
    # set one); the Strings the scenario gives equal the FMUs' start values, which the FMUs keep
    with zipfile.ZipFile(ssp) as z:
        for member in (SSD_NAME, "resources/default.ssv"):
            tree = ET.fromstring(z.read(member))
            kinds = {el.tag.rsplit("}", 1)[-1] for p in tree.iter(f"{{{NS['ssv']}}}Parameter") for el in p}
            assert kinds == {"Real"}, (member, kinds)
    assert "integrator" not in plant and "phidot_des" not in pd
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)}
    assert conns == {("plant", s, "pd", s) for s in PLANT_OUTPUTS} | {("pd", u, "plant", u) for u in ("u1", "u2")}
    step = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert float(step.get("baseStepSize")) == 1e-3


def test_ssd_validates_against_the_ssp_1_0_schema(ssp, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    assert read_ssd(str(ssp), validate=True).system.name == "closed_loop"
    bad = _rewrite(ssp, tmp_path / "bogus.ssp", edit_ssd=lambda s: s.replace(
        "<ssd:Connections>", "<ssd:Bogus /><ssd:Connections>"))
    with pytest.raises(Exception, match="Failed to validate SystemStructure.ssd"):
        read_ssd(str(bad), validate=True)


def test_ssp_loads_and_runs_in_the_master_like_the_scenario(ssp, plant_fmu):
    with load_ssp(ssp) as system:
        assert set(system.components) == {"plant", "pd"} and len(system.connections) == 8
        assert system.plant_name() == "plant" and system.stop_time == 1.5
        res = run_ssp(system)
    ref = run_scenario(SCENARIO, fmu_path=plant_fmu)
    assert len(res) == len(ref) == 1501
    for s in (*PLANT_OUTPUTS, "u1", "u2"):
        assert np.max(np.abs(res[s] - ref[s])) <= 1e-9, s
    assert abs(res["x"][-1] - ref["x"][0]) > 0.5  # it really flew to the setpoint


def test_ssp_loads_and_runs_in_libcosim(ssp):
    from cosim.interop.ssp_run import run_ssp_libcosim

    lib = run_ssp_libcosim(ssp)
    jac = run_ssp(ssp, exchange="jacobi")
    assert len(lib["time"]) == 1500
    for s in PLANT_OUTPUTS:
        assert np.max(np.abs(lib[f"plant.{s}"] - jac[s][1:])) <= 1e-9, s


def _rewrite(ssp, out, edit_ssd=None, drop=()):
    with zipfile.ZipFile(ssp) as z:
        entries = {n: z.read(n) for n in z.namelist() if n not in drop}
    if edit_ssd:
        entries[SSD_NAME] = edit_ssd(entries[SSD_NAME].decode()).encode()
    with zipfile.ZipFile(out, "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
    return out


def test_missing_fmu_is_a_clear_error(ssp, tmp_path):
    broken = _rewrite(ssp, tmp_path / "nofmu.ssp", drop=("resources/PDController.fmu",))
    with pytest.raises(SSPError, match=r"component 'pd': FMU 'resources/PDController.fmu' not found") as e:
        load_ssp(broken)
    assert str(broken) in str(e.value)
    from cosim.interop.libcosim import LibcosimSystem
    from fmikit.errors import SimulationError

    with pytest.raises(SimulationError, match="could not load the SSP"):
        LibcosimSystem.from_ssp(broken, 1e-3)


def test_unknown_connector_is_a_clear_error(ssp, tmp_path):
    bad = _rewrite(ssp, tmp_path / "conn.ssp", edit_ssd=lambda s: s.replace(
        'endElement="plant" endConnector="u2"', 'endElement="plant" endConnector="thrust"'))
    with pytest.raises(SSPError, match=r"connection 8 \(pd.u2 -> plant.thrust\): unknown connector 'thrust' "
                                       r"of component 'plant'"):
        load_ssp(bad)
    bad = _rewrite(ssp, tmp_path / "decl.ssp", edit_ssd=lambda s: s.replace(
        '<ssd:Connector name="u2" kind="input">', '<ssd:Connector name="torque" kind="input">', 1))
    with pytest.raises(SSPError) as e:
        load_ssp(bad)
    text = str(e.value)
    assert "component 'plant': connector 'torque' is not a variable of resources/PlanarQuadrotor.fmu" in text
    assert "unknown connector 'u2' of component 'plant'" in text  # every problem is listed


def test_unknown_parameter_and_wrong_direction(ssp, tmp_path):
    bad = _rewrite(ssp, tmp_path / "par.ssp", edit_ssd=lambda s: s.replace(
        '<ssv:Parameter name="kp1">', '<ssv:Parameter name="kp9">'))
    with pytest.raises(SSPError, match="component 'pd': parameter 'kp9' is not a variable"):
        load_ssp(bad)
    bad = _rewrite(ssp, tmp_path / "dir.ssp", edit_ssd=lambda s: s.replace(
        '<ssd:Connector name="u1" kind="output">', '<ssd:Connector name="u1" kind="input">'))
    with pytest.raises(SSPError, match="connector 'u1' is declared 'input' but is 'output'"):
        load_ssp(bad)


def test_a_string_parameter_other_than_the_fmus_is_refused(tmp_path, plant_fmu, pd_fmu):
    """A String that differs from the FMU's start value has no portable SSP form: the export names it."""
    sc = dict(SCENARIO, controller=dict(SCENARIO["controller"], phidot_des="analytic"))
    with pytest.raises(ScenarioError, match=r"component 'pd': String parameter 'phidot_des' = 'analytic' cannot be "
                                            r"exported: PDController.fmu starts at 'finite_difference'"):
        export_ssp(sc, tmp_path / "s.ssp", plant_fmu=plant_fmu, pd_fmu=pd_fmu)
    assert not (tmp_path / "s.ssp").exists()


def test_not_exportable_scenario_names_every_key(tmp_path, plant_fmu, pd_fmu):
    sc = dict(SCENARIO, setpoint={"steps": [{"time": 0.5, "x": 1.0, "y": 1.0}]},
              disturbances=[{"type": "constant", "signal": "wind_fx", "value": 0.1}])
    with pytest.raises(ScenarioError) as e:
        export_ssp(sc, tmp_path / "x.ssp", plant_fmu=plant_fmu, pd_fmu=pd_fmu)
    assert "setpoint.steps" in str(e.value) and "disturbances" in str(e.value)
    assert not (tmp_path / "x.ssp").exists()
    with pytest.raises(ScenarioError, match="must end in .ssp"):
        export_ssp(SCENARIO, tmp_path / "x.zip", plant_fmu=plant_fmu, pd_fmu=pd_fmu)
