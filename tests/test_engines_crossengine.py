"""A system of two of the project's C test FMUs in a loop (VanDerPol <-> MassSpringDamper), written as a system
file, exported with ``export-ssp`` and run by every engine of the registry in the same exchange order.

Every engine equals the master's own run of the system file (:func:`cosim.system.run_system`, Jacobi) to
1e-12, row for row after each engine's time labels are relabelled ``t0 + k h`` by the protocol, with the
differences each engine has explained here:

* libcosim: Jacobi, time in integer nanoseconds: nothing to explain (equal to the last bit here);
* ecos (ecospy) adds ``t += h`` in floats, so the FMUs are told times that drift from ``k h``; these two
  models do not depend on time explicitly, so the values are the same;
* the ecos CLI writes its CSV with six decimals: equal within half a unit of the sixth decimal (5e-7);
* the toolbox's container (fmucontainer, parallel mode) records t0 as well, like the master;
* fmpy's ``simulate_ssp`` starts every connector at 0 (the first step runs with both inputs 0, not the other
  FMU's initial outputs): the system here starts both coupled outputs at 0 (``x0_init = 0``, ``x_init = 0``),
  so that first step is the same; tests/test_ssp_foreign.py checks fmpy's zero start against a reference.

Gauss-Seidel: only the master runs it (every other engine is Jacobi and refuses it); the master on the
exported package equals the master on the system file in both orders.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from cosim.interop.engines import ENGINES
from cosim.interop.ssp_format import NS, SSD_NAME, SSPError
from cosim.interop.ssp_load import load_ssp
from cosim.interop.ssp_system import export_system_ssp
from cosim.system import load_system, run_system

STEP, STOP = 0.01, 5.0
METADATA = ("engine", "exchange", "communication_step", "steps", "applies", "time_labels")


@pytest.fixture(scope="module")
def system_file(test_fmu, tmp_path_factory):
    folder = tmp_path_factory.mktemp("loop")
    doc = {"kind": "system", "name": "vdp_msd", "step": STEP, "stop_time": STOP, "exchange": "jacobi",
           "components": {
               "osc": {"fmu": str(test_fmu("vanderpol")), "parameters": {"mu": 1.3, "x0_init": 0.0, "x1_init": 1.0}},
               "spring": {"fmu": str(test_fmu("msd")), "parameters": {"k": 6.0, "c": 0.4, "m": 0.8}}},
           "connections": ["osc.x0 -> spring.F", "spring.x -> osc.u"]}
    path = folder / "loop.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture(scope="module")
def package(system_file, tmp_path_factory):
    return export_system_ssp(system_file, tmp_path_factory.mktemp("ssp") / "loop.ssp")


def _reference(system_file, exchange):
    sc = load_system(system_file)
    return run_system(sc.with_changes({"exchange": exchange}))


def test_the_export_holds_every_component_and_value(package, system_file):
    from fmpy.ssp.ssd import read_ssd, read_ssv

    assert read_ssd(str(package), validate=True).system.name == "vdp_msd"  # the SSP 1.0 schemas
    assert {p.name for p in read_ssv(str(package), "resources/default.ssv", validate=True).parameters} == {
        "osc.mu", "osc.x0_init", "osc.x1_init", "spring.k", "spring.c", "spring.m"}
    with zipfile.ZipFile(package) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read(SSD_NAME))
    assert names == {SSD_NAME, "resources/default.ssv", "resources/VanDerPol.fmu", "resources/MassSpringDamper.fmu"}
    comps = [c.get("name") for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)]
    assert comps == ["osc", "spring"]
    with load_ssp(package) as system:
        assert system.components["osc"].parameters == {"mu": 1.3, "x0_init": 0.0, "x1_init": 1.0}
        assert system.components["spring"].parameters == {"k": 6.0, "c": 0.4, "m": 0.8}
        assert system.step_size == STEP and system.stop_time == STOP
        assert system.recorded_outputs() == [("osc", "x0"), ("osc", "x1"), ("spring", "x"), ("spring", "v")]


@pytest.mark.parametrize("engine", [e for e in ENGINES if e != "master"])
def test_every_engine_equals_the_master_in_jacobi_order(package, system_file, engine):
    ref = _reference(system_file, "jacobi")
    with load_ssp(package) as system:
        res = ENGINES[engine].run(system)
    atol = 5.0000001e-7 if engine == "ecos-cli" else 1e-12
    n = round(STOP / STEP)
    rows = slice(None) if engine == "toolbox" else slice(1, None)  # the toolbox's container records t0 too
    assert len(res.time) == len(ref.time[rows]) and res.time[-1] == pytest.approx(STOP, abs=1e-12)
    assert len(ref.time) == n + 1
    np.testing.assert_array_equal(res.time, ref.time[rows])  # the protocol's labels: t0 + k h, the master's grid
    for col in ("osc.x0", "osc.x1", "spring.x", "spring.v"):
        np.testing.assert_allclose(res[col], ref[col][rows], rtol=0, atol=atol, err_msg=f"{engine} {col}")
    assert np.ptp(ref["spring.x"]) > 0.1  # the loop really moved
    assert set(res.metadata) >= {"engine", "exchange", "communication_step", "steps", "applies", "time_labels"}


@pytest.mark.parametrize("exchange", ["gauss-seidel", "jacobi"])
def test_the_master_on_the_package_equals_the_master_on_the_system_file(package, system_file, exchange):
    ref = _reference(system_file, exchange)
    with load_ssp(package) as system:
        res = ENGINES["master"].run(system, exchange=exchange)
    np.testing.assert_array_equal(res.time, ref.time)
    for col in res.names:
        np.testing.assert_array_equal(res[col], ref[col], err_msg=col)


def test_gauss_seidel_only_in_the_master(package):
    with load_ssp(package) as system:
        for name, engine in ENGINES.items():
            if name != "master":
                with pytest.raises(SSPError, match=f"the {name} engine exchanges in jacobi order only"):
                    engine.run(system, exchange="gauss-seidel")


@pytest.mark.e2e
def test_export_ssp_and_run_ssp_from_the_command_line(system_file, tmp_path, capsys):
    from quadcosim.cli import main

    out = tmp_path / "loop.ssp"
    assert main(["export-ssp", str(system_file), "--out", str(out)]) == 0
    assert main(["export-ssp", str(system_file), "--out", str(out), "--fmu", "native"]) == 2
    capsys.readouterr()
    finals = {}
    for engine in ("master", "libcosim", "ecos", "fmpy"):
        args = ["run-ssp", str(out), "--engine", engine, "--json"] + (["--exchange", "jacobi"] if engine == "master"
                                                                       else [])
        assert main(args) == 0, engine
        finals[engine] = json.loads(capsys.readouterr().out)
    assert all(f.keys() == finals["master"].keys() for f in finals.values())
    for f in finals.values():
        assert all(abs(f[k] - finals["master"][k]) <= 1e-12 for k in f)


def test_a_block_component_is_refused_by_name(test_fmu, tmp_path):
    from fmikit.errors import ScenarioError

    doc = {"kind": "system", "name": "mixed", "step": STEP, "stop_time": 1.0,
           "components": {"spring": {"fmu": str(test_fmu("msd"))},
                          "force": {"block": "constant", "config": {"value": 1.0}}},
           "connections": ["force.y -> spring.F"]}
    with pytest.raises(ScenarioError, match=r"components.force: a 'constant' block has no FMU to embed"):
        export_system_ssp(doc, tmp_path / "mixed.ssp")
    assert not (tmp_path / "mixed.ssp").exists()


@pytest.mark.e2e
def test_a_pd_block_is_exported_as_its_fmu_twin(native_fmu, tmp_path):
    """The native plant FMU with the ``pd`` block (sampled every 2 base steps) as a system file; exported, the
    block becomes the native PD FMU with the block's law as parameters. The master runs the package (the
    quadrotor's shape: the PD FMU as a block) exactly like the system file (the block in process), and
    libcosim equals the master's Jacobi run of the file."""
    states = ("x", "y", "phi", "vx", "vy", "omega")
    doc = {"kind": "system", "name": "pd_loop", "step": 0.001, "stop_time": 1.0,
           "components": {"plant": {"fmu": str(native_fmu), "parameters": {"x0": 0.5, "y0": -0.3}},
                          "ctrl": {"block": "pd", "step": 0.002}},
           "connections": [f"plant.{s} -> ctrl.{s}" for s in states] + ["ctrl.u1 -> plant.u1", "ctrl.u2 -> plant.u2"]}
    path = tmp_path / "pd_loop.yaml"
    path.write_text(yaml.safe_dump(doc))
    ssp = export_system_ssp(path, tmp_path / "pd_loop.ssp")
    with load_ssp(ssp) as system:
        assert Path(system.components["ctrl"].source).name == "PDControllerNative.fmu"
        assert system.components["ctrl"].parameters["sample_period"] == 0.002
        for exchange in ("gauss-seidel", "jacobi"):
            ref = _reference(path, exchange)
            res = ENGINES["master"].run(system, exchange=exchange)
            for s in states:
                np.testing.assert_allclose(res[f"plant.{s}"], ref[f"plant.{s}"], rtol=0, atol=1e-12, err_msg=s)
        lib = ENGINES["libcosim"].run(system)
    for s in states:
        np.testing.assert_allclose(lib[f"plant.{s}"], ref[f"plant.{s}"][1:], rtol=0, atol=1e-12, err_msg=s)
    assert abs(ref["plant.x"][-1]) < 0.5 * 0.5  # the PD flew it towards the origin


@pytest.mark.e2e
def test_compare_runs_a_system_file_in_every_engine(system_file, tmp_path, capsys):
    from cosim.interop.compare import compare_system
    from quadcosim.cli import main

    report = compare_system(system_file)
    assert report["ok"] and report["skipped"] == {}
    engines = {p.split(" ", 1)[0] for p in report["checked"]}
    assert engines == set(ENGINES)  # the master (on the package, both orders) and every other engine
    for pair in report["checked"]:
        assert report["max"][pair] <= (5.0000001e-7 if pair.startswith("ecos-cli") else 1e-12), pair
    assert main(["compare", str(system_file), "--json", str(tmp_path / "r.json")]) == 0
    out = capsys.readouterr().out
    assert "master on the package vs the system file (jacobi)" in out and "fmpy vs master jacobi" in out
    assert json.loads((tmp_path / "r.json").read_text())["ok"] is True


@pytest.mark.e2e
def test_fmi3_components_run_in_the_master_and_ecos(test_fmu, tmp_path):
    """The same loop of FMI 3.0 test FMUs: the master and ecos run it (equal to the FMI 2.0 loop's master run,
    the models being the same C code); libcosim and fmpy's simulate_ssp step FMI 2.0 only and refuse it by name."""
    doc = {"kind": "system", "name": "vdp_msd3", "step": STEP, "stop_time": 1.0, "exchange": "jacobi",
           "components": {
               "osc": {"fmu": str(test_fmu("vanderpol", 3)), "parameters": {"mu": 1.3, "x0_init": 0.0, "x1_init": 1.0}},
               "spring": {"fmu": str(test_fmu("msd", 3)), "parameters": {"k": 6.0, "c": 0.4, "m": 0.8}}},
           "connections": ["osc.x0 -> spring.F", "spring.x -> osc.u"]}
    path = tmp_path / "loop3.yaml"
    path.write_text(yaml.safe_dump(doc))
    doc2 = json.loads(json.dumps(doc))
    doc2["components"]["osc"]["fmu"] = str(test_fmu("vanderpol"))
    doc2["components"]["spring"]["fmu"] = str(test_fmu("msd"))
    ref = run_system(load_system(doc2, base_dir=tmp_path).system)
    ssp = export_system_ssp(path, tmp_path / "loop3.ssp")
    with load_ssp(ssp) as system:
        assert {c.fmi_version for c in system.components.values()} == {"3.0"}
        for name in ("master", "ecos"):
            res = ENGINES[name].run(system, exchange="jacobi")
            rows = slice(None) if name == "master" else slice(1, None)
            for col in ("osc.x0", "spring.x"):
                np.testing.assert_allclose(res[col], ref[col][rows], rtol=0, atol=1e-12, err_msg=f"{name} {col}")
        for name in ("libcosim", "fmpy"):
            with pytest.raises(SSPError, match=r"component 'osc': an FMI 3.0 FMU; .* FMI .*2.0"):
                ENGINES[name].run(system)


def test_every_engine_takes_a_resolved_system(system_file):
    """The protocol takes a :class:`cosim.system.System` too (exported to a package on the way): its step, stop
    time and order are the defaults, and a Jacobi-only engine refuses a Gauss-Seidel system instead of
    changing its order."""
    system = load_system(system_file).system  # exchange: jacobi
    ref = run_system(system)
    for name in ("master", "libcosim", "fmpy"):
        res = ENGINES[name].run(system)
        rows = slice(None) if name == "master" else slice(1, None)
        np.testing.assert_allclose(res["spring.x"], ref["spring.x"][rows], rtol=0, atol=1e-12, err_msg=name)
    gs = load_system(system_file).with_changes({"exchange": "gauss-seidel"}).system
    with pytest.raises(SSPError, match="--exchange gauss-seidel: the libcosim engine exchanges in jacobi order only"):
        ENGINES["libcosim"].run(gs)
    # the master runs a System directly (blocks too): a constant block drives the spring
    mixed = {"kind": "system", "name": "mixed", "step": STEP, "stop_time": 1.0,
             "components": {"force": {"block": "constant", "config": {"value": 2.0}},
                            "spring": {"fmu": str(load_system(system_file).system.component("spring").fmu)}},
             "connections": ["force.y -> spring.F"]}
    res = ENGINES["master"].run(load_system(mixed).system)
    assert res.metadata["engine"] == "master" and set(METADATA) <= set(res.metadata)
    assert res["spring.x"][-1] > 0.1  # pushed by the 2 N force (k = 10 N/m: towards 0.2 m)


@pytest.mark.e2e
def test_integer_and_boolean_connections(test_fmu, tmp_path):
    """Real, Integer and Boolean values through two Feedthrough test FMUs (``a`` fed by the oscillator and by
    start values of its unconnected Integer and Boolean inputs, ``b`` fed by ``a``), Jacobi order (each
    connection one step late). The master equals its run of the system file; libcosim's engine reads Reals
    only and refuses the package by name. Two differences, explained:

    * ecos reads every output after the connections are transferred and the inputs of the next step set, so a
      direct-feedthrough output (``a.*_out``, ``b.*_out``: outputs computed from the inputs at every get)
      already shows the next step's input: ecos's row k is the master's row k + 1 (the values passed along the
      connections are the same; the oscillator's outputs, which are states, agree row for row);
    * fmpy starts every connector at 0, so ``b``'s inputs are 0 in the first step (not ``a``'s 3 and true) and
      ``a``'s Real input 0 (the oscillator starts at x0 = 2): the rows agree from the third on, once that
      start has passed through both feedthrough stages.
    """
    doc = {"kind": "system", "name": "types", "step": STEP, "stop_time": 0.5, "exchange": "jacobi",
           "components": {"osc": {"fmu": str(test_fmu("vanderpol"))},
                          "a": {"fmu": str(test_fmu("feedthrough")), "start": {"int_in": 3, "bool_in": True}},
                          "b": {"fmu": str(test_fmu("feedthrough"))}},
           "connections": ["osc.x0 -> a.real_in", "a.real_out -> b.real_in", "a.int_out -> b.int_in",
                           "a.bool_out -> b.bool_in"]}
    path = tmp_path / "types.yaml"
    path.write_text(yaml.safe_dump(doc))
    ref = run_system(load_system(path).system)
    assert list(ref["b.int_out"][:3]) == [0, 3, 3] and list(ref["b.bool_out"][:3]) == [0, 1, 1]
    feedthrough = ("a.real_out", "a.int_out", "a.bool_out", "b.real_out", "b.int_out", "b.bool_out")
    ssp = export_system_ssp(path, tmp_path / "types.ssp")
    with load_ssp(ssp) as system:
        res = ENGINES["master"].run(system, exchange="jacobi")
        for col in ("osc.x0", *feedthrough):
            np.testing.assert_array_equal(res[col], ref[col], err_msg=f"master {col}")
        eco = ENGINES["ecos"].run(system)
        np.testing.assert_array_equal(eco["osc.x0"], ref["osc.x0"][1:])
        for col in feedthrough:
            np.testing.assert_array_equal(eco[col][:-1], ref[col][2:], err_msg=f"ecos {col}")
        fm = ENGINES["fmpy"].run(system)
        for col in ("osc.x0", *feedthrough):
            np.testing.assert_array_equal(fm[col][2:], ref[col][3:], err_msg=f"fmpy {col}")
        assert fm["b.int_out"][0] == 0 and ref["b.int_out"][1] == 3  # the zero start, visible
        with pytest.raises(SSPError, match=r"a.int_out -> b.int_in: Integer values are not exchanged by the libcosim"):
            ENGINES["libcosim"].run(system)
