"""The native FMI 3.0 FMU (Co-Simulation and Model Exchange) from the same generated C.

It must be the FMI 2.0 native FMU in FMI 3.0 form: bit-identical co-simulation over the paper
scenarios, the same derivatives, directional and adjoint derivatives equal to hand-written Jacobians,
the same checks on serialised states, and it must run in a plain C host and in fmpy's own engine.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmu_plant import PlantParams, SimulationError
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, PlantFMU

P = PlantParams()
STATES = list(PLANT_OUTPUTS)
DERS = [f"der({n})" for n in STATES]
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fmi3_fmu(tmp_path_factory):
    from fmu_plant.native_fmi3 import build_native_fmi3_fmu

    return build_native_fmi3_fmu(tmp_path_factory.mktemp("fmi3") / "PlanarQuadrotorNative3.fmu")


def _md(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _table(n, h=1e-3):
    t = np.arange(n) * h
    return np.column_stack([P.hover_thrust * (1 + 0.05 * np.sin(1.3 * t)), 2e-5 * np.sin(0.7 * t),
                            0.01 * np.cos(0.4 * t), -0.005 * np.ones(n), 1e-6 * np.sin(2.1 * t)])


def jacobians(s, u):
    """d rhs / d (state, inputs) of the paper's equations, by hand."""
    phi, u1 = s[2], u[0]
    A, B = np.zeros((6, 6)), np.zeros((6, 5))
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    A[3, 2], A[4, 2] = -u1 * math.cos(phi) / P.m, -u1 * math.sin(phi) / P.m
    B[3, 0], B[3, 2] = -math.sin(phi) / P.m, 1.0 / P.m
    B[4, 0], B[4, 3] = math.cos(phi) / P.m, 1.0 / P.m
    B[5, 1] = B[5, 4] = 1.0 / P.J
    return np.hstack([A, B])


# ------------------------------------------------------------------ description
def test_fmi3_description_validates_and_mirrors_the_fmi2_interface(fmi3_fmu, native_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmi3_fmu)) == []
    r3, r2 = _md(fmi3_fmu), _md(native_fmu)
    assert r3.get("fmiVersion") == "3.0" and r3.get("instantiationToken")
    for tag in ("ModelExchange", "CoSimulation"):
        el = r3.find(tag)
        assert el.get("modelIdentifier") == "PlanarQuadrotorNative3"
        assert el.get("providesDirectionalDerivatives") == el.get("providesAdjointDerivatives") == "true"
        assert el.get("canGetAndSetFMUState") == el.get("canSerializeFMUState") == "true"
    v3 = {v.get("name"): v for v in r3.find("ModelVariables")}
    assert v3["time"].get("causality") == "independent"
    for sv in r2.find("ModelVariables"):  # same names, value references, causality, units, start values
        v, real = v3[sv.get("name")], sv.find("Real")
        assert v.tag == ("Float64" if real is not None else "String")
        for a in ("valueReference", "causality", "variability", "initial", "description"):
            assert v.get(a) == sv.get(a), (sv.get("name"), a)
        if real is not None:
            assert (v.get("unit"), v.get("start")) == (real.get("unit"), real.get("start"))
    for i, d in enumerate(DERS):  # FMI 3: derivative= is the state's value reference
        assert v3[d].get("derivative") == v3[STATES[i]].get("valueReference")
    ders = {u.get("valueReference"): u.get("dependencies") for u in r3.find("ModelStructure")
            if u.tag == "ContinuousStateDerivative"}
    vr = {n: v.get("valueReference") for n, v in v3.items()}
    assert ders[vr["der(vx)"]].split() == [vr["phi"], vr["u1"], vr["wind_fx"]]
    with zipfile.ZipFile(fmi3_fmu) as z:
        names = set(z.namelist())
        build = ET.fromstring(z.read("sources/buildDescription.xml"))
    assert "binaries/x86_64-linux/PlanarQuadrotorNative3.so" in names
    assert [f.get("name") for f in build.iter("SourceFile")] == ["planar_quadrotor.c", "fmi3_glue.c", "qc_glue.c"]
    assert {"sources/qc_model.h", "sources/plant_generated.h", "sources/fmu_variables.h"} <= names


def test_the_build_is_reproducible(fmi3_fmu, tmp_path):
    from fmu_plant.native_fmi3 import build_native_fmi3_fmu

    again = build_native_fmi3_fmu(tmp_path / "again.fmu")
    assert again.read_bytes() == Path(fmi3_fmu).read_bytes()


# ---------------------------------------------------------------- co-simulation
@pytest.mark.parametrize("integrator,max_substep", [("rk4", 1e-3), ("rk4", 2.5e-4), ("euler", 1e-3)])
def test_fmi3_cs_is_bit_identical_to_fmi2_cs(fmi3_fmu, native_fmu, integrator, max_substep):
    table = _table(3000)
    runs = []
    for fmu in (native_fmu, fmi3_fmu):
        with PlantFMU(fmu, params=P, x0=[0.1, 1.0, 0.05, 0, 0, 0], integrator=integrator,
                      max_substep=max_substep) as p:
            runs.append(np.array([p.step(table[k], k * 1e-3, 1e-3) for k in range(len(table))]))
    assert np.array_equal(runs[0], runs[1])
    assert np.abs(runs[0][-1] - runs[0][0]).max() > 0.01  # it moved


def test_paper_scenarios_give_identical_results_and_metrics_with_fmi3(fmi3_fmu, native_fmu):
    from cosim.master import run_scenario
    from cosim.metrics import compute_metrics
    from cosim.scenario import load_scenario

    ran = 0
    for path in sorted((REPO / "scenarios" / "paper").glob("*.yaml")):
        sc = load_scenario(path)
        if sc.plant.kind != "fmu":
            continue
        results = []
        for fmi, fmu in ((2, native_fmu), (3, fmi3_fmu)):
            d = sc.to_dict()
            d["plant"] = {**d.get("plant", {}), "fmu": "native", "fmi": fmi}
            s = load_scenario(d, base_dir=path.parent, source=str(path))
            results.append((run_scenario(s, fmu_path=fmu), s))
        (r2, s2), (r3, s3) = results
        assert r2.names == r3.names
        for name in r2.names:
            assert np.array_equal(np.asarray(r2.columns[name]), np.asarray(r3.columns[name])), (path.name, name)
        assert compute_metrics(r2, s2) == compute_metrics(r3, s3), path.name
        ran += 1
    assert ran >= 6


def test_fmi3_python_fmu_is_refused_in_scenarios():
    from cosim.scenario import load_scenario
    from fmikit.errors import ScenarioError

    with pytest.raises(ScenarioError, match="plant.fmi"):
        load_scenario({"name": "x", "duration": 1.0, "plant": {"fmi": 3}, "controller": {"type": "pd"}})
    sc = load_scenario({"name": "x", "duration": 1.0, "plant": {"fmu": "native", "fmi": 3},
                        "controller": {"type": "pd"}})
    assert sc.plant.fmi == 3


def test_errors_are_the_fmi2_fmus_with_fmi3_names(fmi3_fmu, native_fmu):
    messages = []
    for fmu in (native_fmu, fmi3_fmu):
        with PlantFMU(fmu, params=P) as p:
            with pytest.raises(SimulationError) as e:
                p.set({"m": -1.0})
            messages.append(str(e.value).split(": ", 1)[1])
            with pytest.raises(SimulationError, match="stays failed until fmi[23]Reset"):
                p.step([1.0, 0, 0, 0, 0], 0.0, 1e-3)
        with PlantFMU(fmu, params=P) as p:
            with pytest.raises(SimulationError, match="communication step size = -0.001 must be finite and > 0"):
                p.step([1.0, 0, 0, 0, 0], 0.0, -1e-3)
    assert messages[0].replace("fmi2SetReal", "X") == messages[1].replace("fmi3SetFloat64", "X")
    assert "parameter m: must be > 0 kg, got -1.0; value refused" in messages[1]


def test_state_get_set_serialise_and_corrupt_bytes_refused(fmi3_fmu):
    table = _table(600)
    with PlantFMU(fmi3_fmu, params=P) as p:
        for k in range(300):
            p.step(table[k], k * 1e-3, 1e-3)
        state = p.get_state()
        data = p.serialize_state(state)
        first = [p.step(table[k], k * 1e-3, 1e-3) for k in range(300, 600)]
        p.set_state(p.deserialize_state(data))
        again = [p.step(table[k], k * 1e-3, 1e-3) for k in range(300, 600)]
        assert first == again
        bad = bytearray(data)
        bad[-600] ^= 1
        with pytest.raises(SimulationError, match="fmi3DeserializeFMUState: checksum mismatch"):
            p.deserialize_state(bytes(bad))
        with pytest.raises(SimulationError, match="is not a serialized PlanarQuadrotorNative3 state"):
            p.deserialize_state(data[:-1])
        p.free_state(state)


# -------------------------------------------------------------- model exchange
def _fmu3(fmu, kind):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    md = read_model_description(str(fmu))
    inst = (FMU3Model if kind == "ME" else FMU3Slave)(guid=md.guid, unzipDirectory=extract(str(fmu)),
                                                        modelIdentifier="PlanarQuadrotorNative3", instanceName="t")
    inst.instantiate()
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    return inst, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.parametrize("kind", ["ME", "CS"])
def test_directional_and_adjoint_derivatives_equal_the_hand_jacobian(fmi3_fmu, kind):
    rng = np.random.default_rng(30)
    inst, vr = _fmu3(fmi3_fmu, kind)
    unknowns = [vr[d] for d in DERS]
    knowns = [vr[n] for n in STATES + list(PLANT_INPUTS)]
    try:
        if kind == "ME":
            inst.enterContinuousTimeMode()
        for _ in range(10):
            s = rng.uniform(-3, 3, 6)
            u = np.concatenate([rng.uniform(0, 5, 1), rng.uniform(-1, 1, 4)])
            if kind == "ME":
                inst.setContinuousStates((ctypes.c_double * 6)(*s), 6)
            else:  # CS: the states are outputs, set as start values x0.. before initialization
                inst.reset()
                inst.setFloat64([vr[n + "0"] for n in STATES], list(s))
                inst.enterInitializationMode()
                inst.exitInitializationMode()
            inst.setFloat64([vr[n] for n in PLANT_INPUTS], list(u))
            jac = jacobians(s, u)
            full = np.array([inst.getDirectionalDerivative(unknowns, [k], [1.0]) for k in knowns]).T
            assert np.max(np.abs(full - jac)) <= 1e-12
            seed = rng.normal(size=6)
            adj = inst.getAdjointDerivative(unknowns, knowns, list(seed), len(knowns))  # (fmpy defaults to nUnknowns)
            assert np.max(np.abs(np.array(adj) - jac.T @ seed)) <= 1e-12
    finally:
        inst.terminate()
        inst.freeInstance()


def test_me_cvode_fmi3_equals_fmi2(fmi3_fmu, native_fmu):
    """fmpy's CVode on both ME FMUs: the same right-hand side gives the same trajectory."""
    import fmpy

    dt = np.dtype([("time", np.float64), ("u1", np.float64), ("u2", np.float64)])
    inp = np.array([(0.0, P.hover_thrust, 0.0), (0.5, P.hover_thrust, 0.0), (0.5, P.hover_thrust, 2e-5),
                    (2.0, P.hover_thrust, 2e-5)], dtype=dt)
    res = [fmpy.simulate_fmu(str(f), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                             stop_time=2.0, output_interval=0.01, input=inp, output=STATES, validate=False)
           for f in (native_fmu, fmi3_fmu)]
    for n in STATES:
        assert np.max(np.abs(res[0][n] - res[1][n])) <= 1e-12, n
    assert abs(res[1]["phi"][-1] - 0.5 * 2e-5 / P.J * 1.5 ** 2) < 1e-9
    # fmpy's CS engine (an independent FMI 3.0 host) too
    cs = fmpy.simulate_fmu(str(fmi3_fmu), fmi_type="CoSimulation", stop_time=2.0, step_size=1e-3,
                           output_interval=1e-3, input=inp, output=STATES)
    assert abs(cs["phi"][-1] - res[1]["phi"][-1]) < 1e-6


# -------------------------------------------------------------- plain C host
HOST_C = r"""/* Plain FMI 3.0 host: CS run of N steps, then an explicit-Euler ME run of N steps, outputs printed. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi3FunctionTypes.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status st, fmi3String cat, fmi3String msg) {
    (void)env; fprintf(stderr, "[%d %s] %s\n", (int)st, cat, msg);
}
#define GET(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 3; }

int main(int argc, char **argv) {
    if (argc != 6) { fprintf(stderr, "usage: host LIB TOKEN STEPS H U1\n"); return 1; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 2; }
    long n = atol(argv[3]); double h = atof(argv[4]); double u[5] = {atof(argv[5]), 1e-5, 0.01, 0.0, 0.0};
    GET(fmi3InstantiateCoSimulation) GET(fmi3InstantiateModelExchange) GET(fmi3EnterInitializationMode)
    GET(fmi3ExitInitializationMode) GET(fmi3SetFloat64) GET(fmi3GetFloat64) GET(fmi3SetString) GET(fmi3DoStep)
    GET(fmi3EnterContinuousTimeMode) GET(fmi3SetTime) GET(fmi3GetContinuousStates) GET(fmi3SetContinuousStates)
    GET(fmi3GetContinuousStateDerivatives) GET(fmi3CompletedIntegratorStep) GET(fmi3Terminate) GET(fmi3FreeInstance)
    const fmi3ValueReference uvr[5] = {6, 7, 8, 9, 10}, yvr[6] = {0, 1, 2, 3, 4, 5}, ivr = 22;
    const fmi3String euler = "euler";
    double y[6], x[6], dx[6];
    fmi3Boolean ev, term, early; double last;
    fmi3Instance cs = fmi3InstantiateCoSimulation("cs", argv[2], "", 0, 0, 0, 0, NULL, 0, NULL, logger, NULL);
    if (!cs) return 4;
    fmi3SetString(cs, &ivr, 1, &euler, 1);
    if (fmi3EnterInitializationMode(cs, 0, 0.0, 0.0, 0, 0.0) || fmi3ExitInitializationMode(cs)) return 5;
    for (long k = 0; k < n; k++)
        if (fmi3SetFloat64(cs, uvr, 5, u, 5) || fmi3DoStep(cs, k * h, h, 1, &ev, &term, &early, &last)) return 6;
    fmi3GetFloat64(cs, yvr, 6, y, 6);
    for (int i = 0; i < 6; i++) printf("%s%.17g", i ? " " : "", y[i]);
    printf("\n%.17g\n", last);
    fmi3Terminate(cs); fmi3FreeInstance(cs);
    fmi3Instance me = fmi3InstantiateModelExchange("me", argv[2], "", 0, 0, NULL, logger);
    if (!me) return 7;
    if (fmi3EnterInitializationMode(me, 0, 0.0, 0.0, 0, 0.0) || fmi3ExitInitializationMode(me) ||
        fmi3EnterContinuousTimeMode(me)) return 8;
    fmi3SetFloat64(me, uvr, 5, u, 5);
    for (long k = 0; k < n; k++) {
        fmi3GetContinuousStates(me, x, 6);
        if (fmi3GetContinuousStateDerivatives(me, dx, 6)) return 9;
        for (int i = 0; i < 6; i++) x[i] = x[i] + h * dx[i];
        fmi3SetTime(me, (k + 1) * h);
        if (fmi3SetContinuousStates(me, x, 6) || fmi3CompletedIntegratorStep(me, 1, &ev, &term)) return 10;
    }
    fmi3GetFloat64(me, yvr, 6, y, 6);
    for (int i = 0; i < 6; i++) printf("%s%.17g", i ? " " : "", y[i]);
    printf("\n");
    fmi3Terminate(me); fmi3FreeInstance(me);
    return 0;
}
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the C host is written for linux")
def test_plain_c_host_runs_the_fmi3_fmu_cs_and_me(fmi3_fmu, tmp_path):
    from fmikit.archive import safe_extract
    from fmu_plant.native_fmi3 import fmi3_include_dir

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    (tmp_path / "host.c").write_text(HOST_C)
    proc = subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Werror", "-D_POSIX_C_SOURCE=200809L", "-I",
                           str(fmi3_include_dir()), "-o", str(tmp_path / "host"), str(tmp_path / "host.c"), "-ldl"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    d = tmp_path / "fmu"
    safe_extract(fmi3_fmu, d)
    md = _md(fmi3_fmu)
    vr = {v.get("name"): int(v.get("valueReference")) for v in md.find("ModelVariables")}
    assert [vr[n] for n in PLANT_INPUTS] == [6, 7, 8, 9, 10] and [vr[n] for n in STATES] == list(range(6))
    assert vr["integrator"] == 22
    n, h, u1 = 1000, 1e-3, 1.9
    run = subprocess.run([str(tmp_path / "host"), str(d / "binaries" / "x86_64-linux" / "PlanarQuadrotorNative3.so"),
                          md.get("instantiationToken"), str(n), repr(h), repr(u1)],
                         capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"}, timeout=60)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.split("\n")
    cs, last, me = ([float(v) for v in lines[i].split()] for i in range(3))
    assert last == [pytest.approx(1.0, abs=1e-12)]
    with PlantFMU(fmi3_fmu, integrator="euler") as p:  # the default parameters, as in the host
        expected = [p.step([u1, 1e-5, 0.01, 0.0, 0.0], k * h, h) for k in range(n)][-1]
    assert cs == expected  # bit for bit
    assert me == expected  # the host's Euler on der(x) is the FMU's own Euler step, operation for operation
    assert abs(cs[1] - 0.5 * (u1 / P.m - P.g) * (n * h) ** 2) < 1e-3  # it climbed (u1 > m g), nearly uprightly


# --------------------------------------------------------- RL env and sweeps
def test_rl_env_on_the_fmi3_fmu_equals_the_fmi2_one(fmi3_fmu, native_fmu):
    from rl.env import PlanarQuadrotorEnv

    runs = []
    for fmu in (native_fmu, fmi3_fmu):
        env = PlanarQuadrotorEnv(fmu_path=fmu)
        rng = np.random.default_rng(7)
        obs, _ = env.reset(seed=5)
        rows = [obs]
        for _ in range(400):
            obs, reward, term, trunc, _info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            rows.append(np.append(obs, [reward, term, trunc]))
            if term or trunc:
                rows.append(env.reset()[0])
        env.close()
        runs.append(rows)
    assert all(np.array_equal(a, b) for a, b in zip(*runs)) and len(runs[0]) == len(runs[1])


def test_sweep_points_with_plant_fmi_3_equal_fmi_2(fmi3_fmu, native_fmu):
    from cosim.studies.run import run_point

    base = {"name": "sw", "duration": 2.0, "plant": {"fmu": "native"}, "controller": {"type": "pd"},
            "setpoint": {"x": 0.5, "y": 0.5}}
    recs = [run_point(base, {"plant.fmi": fmi}, fmu_path=fmu) for fmi, fmu in ((2, native_fmu), (3, fmi3_fmu))]
    assert recs[0]["status"] == recs[1]["status"] == "ok", recs
    assert recs[0]["metrics"] == recs[1]["metrics"] and recs[0]["metrics"]


def test_ecos_runs_the_fmi3_fmu_like_the_fmi2_one(fmi3_fmu, native_fmu):
    """An independent engine: ecos (ecospy) loads FMI 3.0 co-simulation FMUs (libcosim does not: docs/which-fmu.md)."""
    from cosim.interop.ecos import EcosUnavailable, ecospy

    try:
        eco = ecospy()
    except EcosUnavailable as e:
        pytest.skip(str(e))
    got = []
    for fmu in (native_fmu, fmi3_fmu):
        st = eco.EcosSimulationStructure()
        st.add_model("plant", str(Path(fmu).resolve()))
        with eco.EcosSimulation(step_size=1e-3, structure=st) as sim:
            sim.init()
            sim.set_real("plant::u1", 1.9)
            sim.set_real("plant::u2", 1e-5)
            sim.step(1000)
            got.append([sim.get_real(f"plant::{n}") for n in STATES])
    with PlantFMU(native_fmu) as p:
        expected = [p.step([1.9, 1e-5, 0, 0, 0], k * 1e-3, 1e-3) for k in range(1000)][-1]
    assert got[1] == got[0]
    assert np.max(np.abs(np.array(got[1]) - expected)) < 1e-12  # the same 1000 steps (ecos adds t += h)
    assert got[1][2] > 1e-3  # the moment turned it


def test_build_fmu_cli_fmi3(tmp_path, capsys, fmi3_fmu):
    from quadcosim.cli import main

    out = tmp_path / "cli3.fmu"
    assert main(["build-fmu", "--native", "--fmi", "3", "--out", str(out)]) == 0
    assert "fmpy validation: no problems" in capsys.readouterr().out
    assert out.read_bytes() == Path(fmi3_fmu).read_bytes()
    assert main(["build-fmu", "--fmi", "3", "--out", str(tmp_path / "py3.fmu")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "build-fmu: --fmi 3 builds the native FMU only: add --native"
    assert not (tmp_path / "py3.fmu").exists()


def test_fmpy_compile_rebuilds_the_fmi3_binary_from_the_sources(fmi3_fmu, tmp_path):
    """sources/ and buildDescription.xml are complete: fmpy (CMake) compiles a binary that steps the same."""
    if shutil.which("cmake") is None or subprocess.run(["cmake", "--version"], capture_output=True).returncode:
        pytest.skip("cmake is not available")
    from fmpy.build import build_platform_binary

    d = (tmp_path / "unzipped").resolve()
    with zipfile.ZipFile(fmi3_fmu) as z:
        z.extractall(d)
    shutil.rmtree(d / "binaries")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(d, build_dir=(tmp_path / "cmake").resolve(),
                          cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"})
    assert (d / "binaries" / "x86_64-linux" / "PlanarQuadrotorNative3.so").exists()
    table = _table(1000)
    runs = []
    for fmu in (fmi3_fmu, d):
        with PlantFMU(fmu, params=P) as p:
            runs.append(np.array([p.step(table[k], k * 1e-3, 1e-3) for k in range(len(table))]))
    assert np.abs(runs[0] - runs[1]).max() <= 1e-12


def test_libcosim_refuses_an_fmi3_fmu_instead_of_crashing(fmi3_fmu, native_fmu):
    """libcosimpy 0.0.6 segfaults on an FMI 3.0 FMU; the runner refuses it by name first (FMI 2.0 still loads)."""
    pytest.importorskip("libcosimpy")
    from cosim.interop.libcosim import LibcosimSystem

    system = LibcosimSystem.from_step_size(1e-3)
    assert system.add_fmu(native_fmu, "plant2") == 0
    with pytest.raises(SimulationError, match=r"fmiVersion '3\.0'; libcosim runs FMI 2\.0 FMUs only"):
        system.add_fmu(fmi3_fmu, "plant3")


def test_sweep_prepares_the_fmi3_fmu_it_varies_to(monkeypatch):
    """prepare_fmus builds, once in the parent, every plant FMU the points name (plant.fmi 3 -> native-fmi3)."""
    import cosim.master
    from cosim.studies.run import prepare_fmus
    from cosim.studies.spec import load_sweep

    monkeypatch.setattr(cosim.master, "plant_fmu_path", lambda kind="python": kind)
    base = {"name": "b", "duration": 1.0, "plant": {"fmu": "native"}, "controller": {"type": "pd"}}
    sweep = load_sweep({"name": "s", "base": base, "vary": {"plant.fmi": {"values": [2, 3]}}})
    assert prepare_fmus(sweep) == ["native", "native-fmi3"]
    sweep = load_sweep({"name": "s", "base": {**base, "plant": {"fmu": "native", "fmi": 3}},
                        "vary": {"initial_state.phi": {"values": [0.0, 0.1]}}})
    assert prepare_fmus(sweep) == ["native-fmi3"]
