"""The native (C) FMU of the plant, generated from the same definition as the pythonfmu one."""

from __future__ import annotations

import math
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from fmu_plant import PlantParams, SimulationError
from fmu_plant.core.integrators import INTEGRATORS, integrate
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, PlantFMU

P = PlantParams()
DT = 1e-3


def _md(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _inputs(n, h=DT):
    """Thrust near hover, a small moment and a little wind: a trajectory that moves in every state."""
    t = np.arange(n) * h
    return np.column_stack([
        P.hover_thrust * (1.0 + 0.05 * np.sin(1.3 * t)),
        2e-5 * np.sin(0.7 * t),
        0.01 * np.cos(0.4 * t),
        -0.005 * np.ones(n),
        1e-6 * np.sin(2.1 * t),
    ])


def _text(value):
    return value.decode() if isinstance(value, bytes) else value


def _run(fmu_path, table, h=DT, **kw):
    with PlantFMU(fmu_path, **kw) as fmu:
        return np.array([fmu.step(table[k], k * h, h) for k in range(len(table))])


# --------------------------------------------------------------------- the FMU
def test_native_fmu_validates(native_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(native_fmu)) == []


def test_interface_is_the_pythonfmu_ones(native_fmu, plant_fmu):
    nat, py = _md(native_fmu), _md(plant_fmu)
    nat_vars, py_vars = list(nat.find("ModelVariables")), list(py.find("ModelVariables"))
    assert len(py_vars) == 23 and len(nat_vars) == 23 + 6  # + der(x) ... der(omega) for Model Exchange
    for a, b in zip(nat_vars, py_vars):  # names, value refs, causality, variability, descriptions, ...
        assert a.attrib == b.attrib
        assert [(c.tag, c.attrib) for c in a] == [(c.tag, c.attrib) for c in b]  # ... units and start values
    assert [v.get("name") for v in nat_vars[23:]] == [f"der({n})" for n in PLANT_OUTPUTS]
    assert [v.find("Real").get("derivative") for v in nat_vars[23:]] == ["1", "2", "3", "4", "5", "6"]

    def canon(e):
        return [(c.tag, c.attrib, canon(c)) for c in e]

    for tag in ("LogCategories", "DefaultExperiment", "ModelStructure/Outputs"):
        assert canon(nat.find(tag)) == canon(py.find(tag)), tag
    assert canon(nat.find("ModelStructure/InitialUnknowns"))[:6] == canon(py.find("ModelStructure/InitialUnknowns"))
    assert set(map(str, canon(py.find("UnitDefinitions")))) <= set(map(str, canon(nat.find("UnitDefinitions"))))
    cs = nat.find("CoSimulation")
    assert cs.get("modelIdentifier") == "PlanarQuadrotorNative"
    assert cs.get("needsExecutionTool") == "false"
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate", "canHandleVariableCommunicationStepSize"):
        assert cs.get(flag) == "true"
    listed = [f.get("name") for f in cs.find("SourceFiles")]
    with zipfile.ZipFile(native_fmu) as z:
        names = set(z.namelist())
    assert listed == ["planar_quadrotor.c", "fmi2_glue.c", "qc_glue.c"]  # the model and the shared FMI glue
    assert {f"sources/{n}" for n in listed} <= names
    assert "binaries/linux64/PlanarQuadrotorNative.so" in names
    assert not any(n.startswith("resources/") for n in names)  # nothing for a Python interpreter


def test_trajectory_equals_pythonfmu_and_direct_call(native_fmu, plant_fmu):
    table = _inputs(2000)
    for integrator, max_substep in (("rk4", 1e-3), ("rk4", 2.5e-4), ("euler", 1e-3)):
        kw = dict(params=P.replace(m=0.2), x0=[0.1, -0.2, 0.05, 0.0, 0.3, -0.1], integrator=integrator,
                  max_substep=max_substep)
        nat, py = _run(native_fmu, table, **kw), _run(plant_fmu, table, **kw)
        assert np.ptp(nat, axis=0).min() > 1e-4  # every state moves
        assert np.abs(nat - py).max() <= 1e-12, integrator
        # same floating-point operations in the same order as integrators.py: bit-identical
        np.testing.assert_array_equal(nat, py)
    # variable communication step sizes, sub-steps, against the pure-Python integrator called directly
    rng = np.random.default_rng(8)
    hs = rng.uniform(1e-4, 7e-3, 300)
    table = _inputs(len(hs))
    with PlantFMU(native_fmu, params=P, max_substep=1e-3) as fmu:
        t, s = 0.0, (0.0,) * 6
        for h, u in zip(hs, table):
            y = fmu.step(u, t, h)
            s = integrate(s, tuple(u), P.as_tuple(), h, 1e-3, "rk4")
            t += h
        np.testing.assert_array_equal(y, s)
        assert _text(fmu.get_string("integrator")) == "rk4"


def test_every_python_integrator_exists_natively_with_the_same_substep_rule(native_fmu):
    u = (2.0, 1e-4, 0.01, -0.02, 1e-6)
    h = sum([1e-3] * 10)  # 0.010000000000000002: ten sub-steps only thanks to the 1e-9 slack of substeps()
    for name in INTEGRATORS:
        with PlantFMU(native_fmu, params=P, integrator=name) as fmu:
            y = fmu.step(u, 0.0, h)
            assert _text(fmu.get_string("integrator")) == name
        np.testing.assert_array_equal(y, integrate((0.0,) * 6, u, P.as_tuple(), h, 1e-3, name))


def test_start_values_parameters_and_reset(native_fmu):
    x0 = [0.5, 1.0, -0.3, 0.2, -0.1, 0.05]
    with PlantFMU(native_fmu, x0=x0) as fmu:
        assert fmu.outputs() == x0
        assert fmu.get(["m", "g", "L", "J", "max_substep"]) == [0.18, 9.8, 0.086, 2.5e-4, 1e-3]
        fmu.step([P.hover_thrust, 0, 0, 0, 0], 0.0, DT)
        fmu.set({"m": 0.3})  # tunable: takes effect in the next step
        y = fmu.step([P.hover_thrust, 0, 0, 0, 0], DT, DT)
        fmu.reset({"y0": 2.0, "m": 0.2})
        assert fmu.outputs() == [0.0, 2.0, 0.0, 0.0, 0.0, 0.0]
        assert fmu.get(["m"]) == [0.2]
    s = integrate(tuple(x0), (P.hover_thrust, 0, 0, 0, 0), P.as_tuple(), DT)
    s = integrate(s, (P.hover_thrust, 0, 0, 0, 0), P.replace(m=0.3).as_tuple(), DT)
    assert np.abs(np.array(y) - s).max() <= 1e-12


def test_two_instances_are_independent(native_fmu):
    u = [2.0, 0.0, 0.0, 0.0, 0.0]
    with PlantFMU(native_fmu, params=P, instance_name="heavy") as heavy, \
            PlantFMU(native_fmu, params=P.replace(m=0.12), instance_name="light") as light:
        for k in range(1000):
            yh = heavy.step(u, k * DT, DT)
            yl = light.step(u, k * DT, DT)
    assert yh[1] == pytest.approx((2.0 / 0.18 - 9.8) / 2, rel=1e-9)
    assert yl[1] == pytest.approx((2.0 / 0.12 - 9.8) / 2, rel=1e-9)


# ------------------------------------------------------------------ bad values
@pytest.mark.parametrize(
    "name, value, fragment",
    [("m", -1.0, "parameter m: must be > 0 kg, got -1.0"), ("m", 0.0, "parameter m: must be > 0 kg, got 0.0"),
     ("J", 0.0, "parameter J: must be > 0 kg.m2, got 0.0"), ("L", -0.086, "parameter L: must be > 0 m, got -0.086"),
     ("m", float("nan"), "parameter m: must be finite, got nan"),
     ("J", float("inf"), "parameter J: must be finite, got inf"),
     ("L", float("-inf"), "parameter L: must be finite, got -inf"),
     ("g", -9.8, "parameter g: must be >= 0 m/s2, got -9.8"),
     ("u1", float("nan"), "input u1 = nan is not finite"), ("u2", float("inf"), "input u2 = inf is not finite"),
     ("wind_fx", float("-inf"), "input wind_fx = -inf"), ("torque_dist", float("nan"), "input torque_dist = nan"),
     ("phi0", float("nan"), "parameter phi0 = nan is not finite"),
     ("max_substep", 0.0, "parameter max_substep: must be > 0 s, got 0.0"),
     ("integrator", "rk45", "parameter integrator = 'rk45' must be one of rk4, euler")],
)
def test_bad_values_give_fmi2error_with_message(native_fmu, name, value, fragment):
    fmu = PlantFMU(native_fmu, params=P, instance_name=f"bad_{name}")
    try:
        fmu.step([1.0, 0.0, 0.0, 0.0, 0.0], 0.0, DT)
        before = fmu.outputs()
        with pytest.raises(SimulationError, match="returned ERROR") as e:
            fmu.reset({name: value})  # every parameter may be set again after fmi2Reset
        assert fragment in str(e.value)
        assert any(st == "ERROR" and fragment in msg for st, _, msg in fmu.log), fmu.log
        with pytest.raises(SimulationError, match="stays failed"):
            fmu.step([1.0, 0.0, 0.0, 0.0, 0.0], 0.0, DT)
        assert before != [0.0] * 6 and fmu.outputs() == [0.0] * 6  # reset done, the bad value refused
        assert math.isfinite(sum(fmu.get(["m", "g", "L", "J", "max_substep", "u1", "u2", "phi0"])))
        fmu.reset()  # and fmi2Reset recovers
        assert fmu.step([P.hover_thrust, 0, 0, 0, 0], 0.0, DT) == [0.0] * 6
    finally:
        fmu.close()  # the instance can still be freed


def test_non_finite_state_is_an_error_like_pythonfmu(native_fmu, plant_fmu):
    messages = []
    for path in (native_fmu, plant_fmu):
        with PlantFMU(path, params=P) as fmu:
            with pytest.raises(SimulationError, match=r"state y became non-finite \(inf\)") as e:
                fmu.step([1e308, 0.0, 0.0, 0.0, 0.0], 0.0, 1.0)
            messages.append(str(e.value).split(": ", 2)[-1])
            assert fmu.outputs() == [0.0] * 6  # kept at its last finite value
            with pytest.raises(SimulationError, match="stays failed"):
                fmu.step([1.0, 0.0, 0.0, 0.0, 0.0], 1.0, DT)
    assert messages[0] == messages[1]  # the very same message as the pythonfmu FMU's


def test_misuse_is_refused_not_crashing(native_fmu):
    with PlantFMU(native_fmu, params=P) as fmu:
        with pytest.raises(SimulationError, match="output x cannot be set"):
            fmu.set({"x": 1.0})
    with PlantFMU(native_fmu, params=P) as fmu:
        with pytest.raises(SimulationError, match="x0 is fixed and cannot be set after initialization"):
            fmu.set({"x0": 1.0})
    with PlantFMU(native_fmu, params=P) as fmu:
        with pytest.raises(SimulationError, match="communication step size = -0.001 must be finite and > 0"):
            fmu.step([1.0, 0, 0, 0, 0], 0.0, -1e-3)
    with PlantFMU(native_fmu, params=P, max_substep=1e-9) as fmu:
        with pytest.raises(SimulationError, match="needs more than 1000000 sub-steps"):
            fmu.step([1.0, 0, 0, 0, 0], 0.0, 1.0)
    with pytest.raises(SimulationError, match="non-finite|not finite"):
        PlantFMU(native_fmu, x0=[0.0, float("inf"), 0, 0, 0, 0])  # fails in initialisation, instance freed


# ------------------------------------------------------------------- FMU state
def test_state_save_restore_and_serialise(native_fmu):
    table = _inputs(800)
    with PlantFMU(native_fmu, params=P) as fmu:
        for k in range(300):
            fmu.step(table[k], k * DT, DT)
        saved = fmu.get_state()
        blob = fmu.serialize_state(saved)
        a = np.array([fmu.step(table[k], k * DT, DT) for k in range(300, 800)])
        fmu.set_state(saved)
        b = np.array([fmu.step(table[k], k * DT, DT) for k in range(300, 800)])
        fmu.free_state(saved)
        fmu.set_state(fmu.deserialize_state(blob))
        c = np.array([fmu.step(table[k], k * DT, DT) for k in range(300, 800)])
        with pytest.raises(SimulationError, match="not a state of this FMU"):
            fmu.deserialize_state(b"X" + bytes(blob)[1:])
        with pytest.raises(SimulationError, match="is not a serialized PlanarQuadrotorNative state"):
            fmu.deserialize_state(bytes(blob)[:-8])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    with PlantFMU(native_fmu, params=P, instance_name="other") as other:  # a state moves between instances
        other.set_state(other.deserialize_state(blob))
        d = np.array([other.step(table[k], k * DT, DT) for k in range(300, 800)])
    np.testing.assert_array_equal(a, d)
    assert np.abs(a - _run(native_fmu, table, params=P)[300:]).max() == 0.0


def test_state_carries_failure_and_restoring_a_good_state_recovers(native_fmu):
    with PlantFMU(native_fmu, params=P) as fmu:
        good = fmu.get_state()
        with pytest.raises(SimulationError):
            fmu.step([float("nan"), 0, 0, 0, 0], 0.0, DT)
        bad = fmu.serialize_state(fmu.get_state())
        fmu.set_state(good)
        assert fmu.step([P.hover_thrust, 0, 0, 0, 0], 0.0, DT) == [0.0] * 6
        fmu.set_state(fmu.deserialize_state(bad))
        with pytest.raises(SimulationError, match="stays failed.*input u1 = nan|input u1 = nan.*stays failed"):
            fmu.step([1.0, 0, 0, 0, 0], 0.0, DT)


# ---------------------------------------------------------- plain C host program
@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    from fmu_plant.example_host import compile_example_host

    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    return compile_example_host(tmp_path_factory.mktemp("host"))


def test_plain_c_host_trajectory_equals_pythonfmu(c_host, native_fmu, plant_fmu, tmp_path):
    from fmu_plant.example_host import run_example_host

    n = 10_000  # 10 s at 1 ms
    table = _inputs(n)
    proc, got, seconds = run_example_host(c_host, native_fmu, table, DT, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "stepped 10000 steps of 0.001 s" in proc.stdout and seconds > 0
    ref = _run(plant_fmu, table, params=P)
    assert got.shape == ref.shape == (n, 6)
    assert np.abs(ref[:, :3]).max(axis=0).min() > 0.1  # x, y and phi all move
    assert np.abs(got - ref).max() <= 1e-12


# ------------------------------------------------------------ other FMI masters
def test_libcosim_runs_the_native_fmu(native_fmu, plant_fmu):
    pytest.importorskip("libcosimpy")
    from cosim.interop.libcosim import run_fmu_open_loop  # quiet: libcosim logs at ERROR only

    table = _inputs(2000)
    start = {"m": 0.2, "y0": 1.0, "phi0": 0.05, "omega0": -0.1}
    res = run_fmu_open_loop(native_fmu, {n: table[:, i] for i, n in enumerate(PLANT_INPUTS)}, DT,
                            PLANT_OUTPUTS, start_values=start, instance="plant")
    got = np.column_stack([res[n] for n in PLANT_OUTPUTS])
    # inputs are overridden before each step, so there is no one-step connection lag to undo here
    ref = _run(plant_fmu, table, params=P.replace(m=0.2), x0=[0.0, 1.0, 0.05, 0.0, 0.0, -0.1])
    assert np.ptp(got[:, 2]) > 1e-3
    assert np.abs(got - ref).max() <= 1e-12


def test_libcosim_connects_native_instances_with_a_one_step_lag(native_fmu):
    """Two native plants in libcosim, A.vx -> B.wind_fx: libcosim's fixed-step algorithm is Jacobi,
    so during step k instance B sees A's output from before step k (its initial value at k = 0)."""
    pytest.importorskip("libcosimpy")
    from cosim.interop.libcosim import LibcosimSystem

    n = 500
    table = _inputs(n)
    system = LibcosimSystem.from_step_size(DT)  # libcosim's log output turned down to ERROR
    system.add_fmu(native_fmu, "A")
    system.add_fmu(native_fmu, "B")
    system.set_start("A", {"phi0": 0.1, "vx0": 0.3})
    system.connect(("A", "vx"), ("B", "wind_fx"))
    drive_a = system.override("A", list(PLANT_INPUTS))
    drive_b = system.override("B", ["u1"])
    res = system.run(n, {"A": ["x", "vx"], "B": ["x"]},
                     before_step=lambda k, t: (drive_a(table[k]), drive_b([P.hover_thrust])))
    xa, xb = [], []
    with PlantFMU(native_fmu, x0=[0, 0, 0.1, 0.3, 0, 0]) as a, PlantFMU(native_fmu, instance_name="b") as b:
        lagged = a.outputs()[3]
        for k in range(n):
            ya = a.step(table[k], k * DT, DT)
            xb.append(b.step([P.hover_thrust, 0.0, lagged, 0.0, 0.0], k * DT, DT)[0])
            xa.append(ya[0])
            lagged = ya[3]
    assert np.ptp(xb) > 0.05  # the connection carries a real signal
    assert np.abs(res["A.x"] - xa).max() <= 1e-12
    assert np.abs(res["B.x"] - xb).max() <= 1e-12


def test_fmpy_compile_rebuilds_the_binary_from_the_sources(native_fmu, c_host, tmp_path):
    """The sources inside the FMU are complete: fmpy (CMake) compiles them into a working binary.

    fmpy's CMake project links no libm; a Python host has it loaded anyway, a plain C host needs
    it linked (docs/which-fmu.md), hence CMAKE_C_STANDARD_LIBRARIES=-lm here.
    """
    if shutil.which("cmake") is None or subprocess.run(["cmake", "--version"], capture_output=True).returncode:
        pytest.skip("cmake is not available")
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive

    from fmu_plant.example_host import run_example_host

    d = tmp_path / "unzipped"
    with zipfile.ZipFile(native_fmu) as z:
        z.extractall(d)
    shutil.rmtree(d / "binaries")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(d, build_dir=tmp_path / "cmake",
                          cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"})
    assert (d / "binaries" / "linux64" / "PlanarQuadrotorNative.so").exists()
    table = _inputs(1000)
    ref = _run(native_fmu, table, params=P)
    assert np.abs(_run(d, table, params=P) - ref).max() <= 1e-12  # in fmpy
    create_zip_archive(str(tmp_path / "recompiled.fmu"), str(d))
    (tmp_path / "host").mkdir()
    proc, out, _ = run_example_host(c_host, tmp_path / "recompiled.fmu", table, DT, tmp_path / "host")
    assert proc.returncode == 0, proc.stderr
    assert np.abs(out - ref).max() <= 1e-12  # and in the plain C host


# --------------------------------------------------------------- reproducibility
def test_generated_c_physics_is_current_and_the_check_can_fail(tmp_path, monkeypatch, capsys):
    from fmu_plant import codegen

    assert codegen.write(check=True) == []
    assert codegen.main(["--check"]) == 0
    stale = tmp_path / "plant_generated.h"
    stale.write_text(codegen.C_TARGET.read_text().replace("u1*sin(phi)", "u1*phi"))  # a hand edit
    monkeypatch.setattr(codegen, "C_TARGET", stale)
    before = stale.read_bytes()
    assert codegen.write(check=True) == [stale]
    assert codegen.main(["--check"]) == 1
    assert stale.read_bytes() == before  # --check does not write
    assert "stale" in capsys.readouterr().out


def test_native_sources_regenerate_byte_identically(native_fmu, tmp_path):
    from fmu_plant import codegen
    from fmu_plant.build import sha256
    from fmu_plant.native_build import build_native_fmu, native_sources, python_model_description

    md, sources, guid = native_sources(python_model_description())
    with zipfile.ZipFile(native_fmu) as z:
        inside = {n[len("sources/"):]: z.read(n) for n in z.namelist() if n.startswith("sources/")}
        md_inside = ET.fromstring(z.read("modelDescription.xml"))
    assert inside == sources  # regenerated now from the one definition: byte-identical
    assert inside["plant_generated.h"] == codegen.c_source().encode()
    assert md_inside.get("guid") == guid and f'"{guid}"'.encode() in inside["fmu_variables.h"]
    assert sha256(build_native_fmu(tmp_path / "again.fmu")) == sha256(native_fmu)


def test_variable_table_follows_the_pythonfmu_description():
    """The C table is derived from the description, not written by hand: change it and the table follows."""
    from fmikit.errors import FMUBuildError
    from fmu_plant.native_build import native_model_description, python_model_description, variables_header

    md = python_model_description()
    header = variables_header(native_model_description(md), "{g}")
    assert "0.18, 9.8, 0.086, 0.00025" in header and "QC_POSITIVE, QC_NONNEGATIVE, QC_POSITIVE" in header
    heavier = md.replace(b'<Real start="0.18" unit="kg"', b'<Real start="0.25" unit="kg"')
    assert heavier != md
    assert "0.25, 9.8, 0.086" in variables_header(native_model_description(heavier), "{g}")
    renamed = md.replace(b'name="max_substep"', b'name="max_step"')
    with pytest.raises(FMUBuildError, match="max_substep"):
        variables_header(native_model_description(renamed), "{g}")


def test_a_failed_state_holds_no_stack_bytes(native_fmu):
    """The failure message is part of the serialized state: after its text the buffer is zeros."""
    with PlantFMU(native_fmu) as fmu:
        with pytest.raises(SimulationError):
            fmu.set({"m": -1.0})
            fmu.step([P.hover_thrust, 0, 0, 0, 0], 0.0, DT)
        blob = bytes(fmu.serialize_state(fmu.get_state()))
    text = b"parameter m: must be > 0 kg, got -1.0"
    at = blob.find(text)
    assert at >= 0
    end = blob.index(b"\0", at)
    assert blob[end:at + 512] == bytes(at + 512 - end)  # QC_MSG_LEN = 512 bytes of fail_msg
