"""The engine protocol (cosim/interop/engines.py): one registry, one Result shape, one-line reasons for an engine
that cannot run, and every engine applying the exported package's values by default (docs/decisions.md, "FMUs other tools meet").

The exported step_xy package carries the scenario's values in one named parameter set inline on each
component (and in resources/default.ssv). Run through the protocol with nothing named (no .ssv for fmpy, no
set name for ecos), fmpy, ecos and libcosim each fly the vehicle to the setpoint exactly like the master.
Called directly, two of the tools apply nothing by default, as docs/using-the-fmu-in-other-tools.md says:
fmpy's simulate_ssp without a parameter_set and ecos without a set name leave every FMU at its own start
values (the vehicle hovers at the origin); libcosim applies the inline bindings by itself.
"""

from __future__ import annotations

import importlib.util
from importlib import metadata

import numpy as np
import pytest
import yaml

from cosim.interop import ecos as ecos_module
from cosim.interop.engines import ENGINES, METADATA_KEYS, EngineUnavailable, get_engine
from cosim.interop.ssp_export import export_ssp
from cosim.interop.ssp_format import ENGINE_NAMES, SSPError
from cosim.interop.ssp_load import load_ssp
from fmu_plant.plant_fmu import PLANT_OUTPUTS

STEP_XY = __import__("pathlib").Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "step_xy.yaml"

DURATION = 2.0


@pytest.fixture(scope="module")
def step_xy(tmp_path_factory):
    doc = yaml.safe_load(STEP_XY.read_text())
    doc["duration"] = DURATION
    return export_ssp(doc, tmp_path_factory.mktemp("ssp") / "step_xy_native.ssp", fmu="native")


@pytest.fixture(scope="module")
def master_jacobi(step_xy):
    with load_ssp(step_xy) as system:
        return ENGINES["master"].run(system, exchange="jacobi")


def test_the_registry_is_the_command_lines_list():
    assert tuple(ENGINES) == ENGINE_NAMES
    assert all(e.name == name and e.exchanges and e.applies for name, e in ENGINES.items())
    with pytest.raises(SSPError, match="--engine nope: expected one of master, libcosim, ecos, ecos-cli, fmpy, toolbox"):
        get_engine("nope")


@pytest.mark.parametrize("engine", ["fmpy", "ecos", "libcosim", "toolbox"])
def test_every_engine_applies_the_scenarios_values_by_default(step_xy, master_jacobi, engine):
    with load_ssp(step_xy) as system:
        res = ENGINES[engine].run(system)  # nothing named: no .ssv, no set name, no start values given
    assert set(res.metadata) >= set(METADATA_KEYS) and res.metadata["engine"] == engine
    assert res.names == master_jacobi.names  # the same columns, component.variable
    rows = slice(None) if len(res.time) == len(master_jacobi.time) else slice(1, None)  # the toolbox records t0
    np.testing.assert_array_equal(res.time, master_jacobi.time[rows])
    for col in res.names:
        np.testing.assert_allclose(res[col], master_jacobi[col][rows], rtol=0, atol=1e-9, err_msg=f"{engine} {col}")
    assert abs(res["plant.x"][-1] - 1.0) < 0.05 and abs(res["plant.y"][-1] - 1.0) < 0.05  # the setpoint applied


def test_what_the_tools_apply_when_called_directly(step_xy):
    """fmpy without parameter_set and ecos without a set name: nothing (the FMUs' own start values, so the
    vehicle stays at the origin); libcosim: the inline bindings."""
    from fmpy.ssp.simulation import simulate_ssp

    from cosim.interop.ssp_run import run_ssp_libcosim

    raw = simulate_ssp(str(step_xy), stop_time=0.5, step_size=1e-3)
    assert np.max(np.abs(raw["plant.x"])) == 0.0 and np.max(np.abs(raw["pd.u2"])) == 0.0
    eco = ecos_module.run_ssp_ecos(step_xy, stop_time=0.5, parameter_set=None)
    assert np.max(np.abs(eco["plant.x"])) == 0.0
    lib = run_ssp_libcosim(step_xy, stop_time=0.5)
    assert np.max(np.abs(lib["plant.x"])) > 1e-3


def test_fmpy_row_labels_are_relabelled_explicitly(step_xy, master_jacobi):
    """fmpy labels the row after step k with that step's start time (a shift of h, accumulated in floats):
    the engine says so and relabels t0 + k h; without the relabelling the rows are one step early."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    raw = simulate_ssp(str(step_xy), stop_time=DURATION - 5e-4, step_size=1e-3,
                       parameter_set=read_ssv(str(step_xy), "resources/default.ssv"))
    assert raw["time"][0] == 0.0 and raw["plant.x"][-1] == master_jacobi["plant.x"][-1]
    with load_ssp(step_xy) as system:
        res = ENGINES["fmpy"].run(system)
    assert "start time" in res.metadata["relabelled"] and res.time[0] == 1e-3
    np.testing.assert_allclose(res.time - raw["time"], 1e-3, rtol=0, atol=1e-12)


def _hide(monkeypatch, *modules, tbb=False):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in modules else real(name, *a))
    if tbb:
        files = metadata.files

        def no_tbb(name):
            if name == "tbb":
                raise metadata.PackageNotFoundError(name)
            return files(name)
        monkeypatch.setattr(ecos_module.metadata, "files", no_tbb)
    monkeypatch.setattr(ecos_module, "_LOADED", {})


def test_an_unavailable_engine_names_the_first_missing_requirement(monkeypatch, step_xy, capsys):
    from quadcosim.cli import main

    _hide(monkeypatch, "ecospy", tbb=True)  # both missing: ecospy is named first, with the extra
    why = "the ecos engine needs ecospy (pip install 'quadcosim[ecos]')"
    assert ENGINES["ecos"].unavailable() == why
    assert ENGINES["ecos-cli"].unavailable() == why.replace("ecos engine", "ecos-cli engine")
    with load_ssp(step_xy) as system, pytest.raises(EngineUnavailable, match=r"needs ecospy \(pip install"):
        ENGINES["ecos"].run(system)
    with pytest.raises(ecos_module.EcosUnavailable, match="needs ecospy"):
        ecos_module.ecospy()
    assert main(["run-ssp", str(step_xy), "--engine", "ecos"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0] and "Traceback" not in err[0]
    monkeypatch.undo()
    _hide(monkeypatch, tbb=True)  # ecospy present, tbb missing: tbb named
    assert ENGINES["ecos"].unavailable() == "the ecos engine needs the 'tbb' package (pip install 'quadcosim[ecos]')"
    with pytest.raises(ecos_module.EcosUnavailable, match=r"needs the 'tbb' package \(pip install 'quadcosim"):
        ecos_module.ecospy()
    monkeypatch.undo()
    _hide(monkeypatch, "libcosimpy")
    assert ENGINES["libcosim"].unavailable() == "the libcosim engine needs libcosimpy (pip install 'quadcosim[cosim]')"
    assert main(["run-ssp", "--engine", "list"]) == 0
    assert "libcosim  jacobi              NOT AVAILABLE: the libcosim engine needs libcosimpy" in capsys.readouterr().out


def test_gauss_seidel_and_loop_are_refused_by_the_other_engines(step_xy):
    with load_ssp(step_xy) as system:
        for name in ("libcosim", "ecos", "ecos-cli", "fmpy", "toolbox"):
            with pytest.raises(SSPError, match=f"--exchange gauss-seidel: the {name} engine exchanges in jacobi"):
                ENGINES[name].run(system, exchange="gauss-seidel")
            with pytest.raises(SSPError, match="--loop python: only the master has this option"):
                ENGINES[name].run(system, loop="python")
        assert set(PLANT_OUTPUTS) <= {c.split(".")[1] for c in ENGINES["master"].run(system, stop_time=0.01).names}


def test_another_tools_own_failure_is_one_line(step_xy, tmp_path, monkeypatch, capsys):
    """fmpy raises a bare Exception for an FMU it cannot load (a 0-byte binary here): the engine turns it into one
    SimulationError line naming the package, the engine and fmpy's message; the CLI prints it without a
    traceback."""
    import fmpy.ssp.simulation as fmpy_ssp

    from quadcosim.cli import main

    def broken(*a, **k):
        raise Exception("Cannot load binaries/linux64/PlanarQuadrotorNative.so: file too short\nmore")
    monkeypatch.setattr(fmpy_ssp, "simulate_ssp", broken)
    with load_ssp(step_xy) as system, pytest.raises(Exception) as info:
        ENGINES["fmpy"].run(system)
    assert type(info.value).__name__ == "SimulationError"
    assert str(info.value).endswith("the fmpy engine failed: Exception: Cannot load binaries/linux64/"
                                    "PlanarQuadrotorNative.so: file too short")
    code = main(["run-ssp", str(step_xy), "--engine", "fmpy"])
    err = capsys.readouterr().err
    assert code != 0 and "Traceback" not in err and "the fmpy engine failed" in err
