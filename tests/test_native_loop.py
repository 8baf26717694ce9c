"""The whole closed loop without Python (docs/decisions.md, "Without Python"): the native PD controller FMU, robust sample
instants in both PD FMUs, a plain C host running native plant + native controller.

References are independent of the code under test: the in-process block (controllers.pd.CascadedPD
on controllers.pd_law.PDLaw) and the project's master (cosim.master.run_scenario, integer time).
"""

from __future__ import annotations

import random
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
import yaml
from fmpy.validation import validate_fmu

from controllers.native_build import PD_IDENTIFIER, build_native_pd_fmu
from controllers.native_host import compile_host, run_closed_loop
from controllers.pd import PD_INPUTS, CascadedPD
from controllers.pd_law import PDLaw
from cosim.blocks import build_blocks
from cosim.interop.ssp_export import pd_fmu_parameters
from cosim.master import plant_fmu_path, run_scenario
from cosim.scenario import load_scenario
from fmikit.errors import SimulationError
from fmikit.runtime import FMUInstance
from fmu_plant.plant_fmu import PLANT_OUTPUTS, PlantFMU, plant_parameters

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
#: the paper's closed-loop scenarios on an FMU plant
PAPER_PD = ("step_x", "step_y", "step_xy", "recover_phi_1", "recover_phi_-0.5", "table3_xy_nonlinear")


@pytest.fixture(scope="session")
def native_pd_fmu(tmp_path_factory):
    return build_native_pd_fmu(tmp_path_factory.mktemp("native_pd") / f"{PD_IDENTIFIER}.fmu")


@pytest.fixture(scope="session")
def host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("c_host"))


def _scenario(base, **changes):
    doc = yaml.safe_load((PAPER / f"{base}.yaml").read_text())
    doc["plant"] = {**doc.get("plant", {}), "fmu": "native"}
    doc.update(changes)
    return load_scenario(doc)


def _controller_values(sc):
    pd = next(b for b in build_blocks(sc) if isinstance(b, CascadedPD))
    schedule, initial = sc.setpoint_schedule()
    x_des, y_des = schedule[0][1:] if schedule else initial
    return {**pd_fmu_parameters(pd), "x_des": x_des, "y_des": y_des}


def _plant_values(sc):
    return plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), sc.plant.integrator,
                            sc.plant.max_substep)


def _pd(fmu, **params):
    return FMUInstance(fmu, instance_name="pd", inputs=PD_INPUTS, outputs=("u1", "u2"), parameters=params)


# ----------------------------------------------------------------- the native PD FMU
def test_native_pd_fmu_validates_and_needs_no_python(native_pd_fmu):
    assert not validate_fmu(str(native_pd_fmu))
    with zipfile.ZipFile(native_pd_fmu) as z:
        names = z.namelist()
        md = ET.fromstring(z.read("modelDescription.xml"))
        bd = ET.fromstring(z.read("sources/buildDescription.xml"))
    assert not any(n.startswith("resources/") for n in names)
    assert md.find("CoSimulation").get("needsExecutionTool") == "false"
    assert [e.get("name") for e in bd.iter("Library")] == ["m"]


def test_native_pd_fmu_has_the_pythonfmu_interface(native_pd_fmu, pd_fmu):
    def variables(fmu):
        with zipfile.ZipFile(fmu) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        out = {}
        for sv in root.find("ModelVariables"):
            typ = next(iter(sv))
            start = typ.get("start")
            out[sv.get("name")] = (sv.get("valueReference"), sv.get("causality"), sv.get("variability"),
                                   sv.get("initial"), sv.get("description"), typ.tag, typ.get("unit"),
                                   float(start) if typ.tag == "Real" else start)
        return out, root.find("ModelStructure")

    native, ns = variables(native_pd_fmu)
    python, ps = variables(pd_fmu)
    assert native.keys() == python.keys()
    for name in python:
        n, p = native[name], python[name]
        assert n[:7] == p[:7], name
        # pythonfmu prints 0.56 as 0.5600000000000001: the same start within one ulp
        assert n[7] == p[7] if isinstance(p[7], str) else abs(n[7] - p[7]) <= 2e-16 * abs(p[7]), name
    assert ET.tostring(ns) == ET.tostring(ps)


@pytest.mark.parametrize("config", [
    {},
    {"phidot_des": "analytic"},
    {"x_loop_sign": "printed", "kp1": 5.0, "kd3": 0.01},
    {"first_sample": "zero", "m": 0.2, "g": 9.81},
    {"sample_period": 0.004, "phidot_des": "analytic", "x_loop_sign": "printed"},
])
def test_native_pd_fmu_bit_equal_to_the_block_on_random_inputs(native_pd_fmu, config):
    h = 1e-3
    law_kw = {k: v for k, v in config.items() if k != "first_sample"}
    block = CascadedPD(PDLaw(**law_kw), first_sample=config.get("first_sample", "compute"))
    block.reset(0.0)
    rng = random.Random(11)
    every = round(config.get("sample_period", h) / h)
    held, varied = (0.0, 0.0), 0
    with _pd(native_pd_fmu, **config) as fmu:
        for k in range(1000):
            u = [rng.uniform(-2.0, 2.0) for _ in PD_INPUTS]
            got = fmu.step(u, k * h, h)
            if k % every == 0:
                held = tuple(block.step(k * h, u))
            assert tuple(got) == held, f"step {k}: native {got} != block {held}"
            varied += got[1] != 0.0
    assert varied > 200


@pytest.mark.parametrize("name", PAPER_PD)
def test_c_host_native_loop_bit_equal_to_master_on_paper_scenarios(host, native_pd_fmu, tmp_path, name):
    """Native plant + native PD in a plain C host (no Python in the process) == the project's master
    with the in-process block: the law's C code has not drifted from controllers/pd_law.py."""
    sc = _scenario(name)
    ref = run_scenario(sc)
    steps = round(sc.duration / sc.communication_step)
    proc, rows, _ = run_closed_loop(host, plant_fmu_path("native"), native_pd_fmu, steps, sc.communication_step,
                                    tmp_path, _plant_values(sc), _controller_values(sc))
    assert proc.returncode == 0, proc.stderr
    for i, n in enumerate(PLANT_OUTPUTS):
        assert np.array_equal(rows[:, 1 + i], np.asarray(ref[n])[1:]), n
    assert np.array_equal(rows[:, 7], np.asarray(ref["u1"])[:-1])
    assert np.array_equal(rows[:, 8], np.asarray(ref["u2"])[:-1])
    assert np.ptp(rows[:, 7]) + np.ptp(rows[:, 8]) > 1e-3  # the law really acted


def test_c_host_step_xy_10s_matches_master_to_1e_9(host, native_pd_fmu, tmp_path):
    sc = _scenario("step_xy")
    ref = run_scenario(sc)
    proc, rows, seconds = run_closed_loop(host, plant_fmu_path("native"), native_pd_fmu, 10000, 1e-3, tmp_path,
                                          _plant_values(sc), _controller_values(sc))
    assert proc.returncode == 0, proc.stderr
    assert rows.shape == (10000, 9) and abs(rows[-1, 0] - 10.0) < 1e-12
    err = max(np.max(np.abs(rows[:, 1 + i] - np.asarray(ref[n])[1:])) for i, n in enumerate(PLANT_OUTPUTS))
    assert err <= 1e-9
    assert abs(rows[-1, 1] - 1.0) < 0.05 and abs(rows[-1, 2] - 1.0) < 0.05  # the setpoint was applied
    assert seconds > 0.0


# ------------------------------------------------------------------ robust sample instants
def _gust_scenario(duration=60.0):
    return _scenario("step_xy", duration=duration, name="step_xy_gust",
                     disturbances=[{"signal": "wind_fx", "type": "gust", "start": 20.0, "end": 21.0, "value": 0.1}])


def _float_time_master(plant_fmu, pd_fmu, sc, wind):
    """A master that accumulates t += h in floats (as fmpy's simulate_ssp and ecos do)."""
    h = sc.communication_step
    steps = round(sc.duration / h)
    u = np.empty((steps, 2))
    t = 0.0
    with PlantFMU(plant_fmu, params=sc.plant_params(), x0=sc.initial_state.as_tuple(),
                  integrator=sc.plant.integrator) as plant, _pd(pd_fmu, **_controller_values(sc)) as pd:
        y = plant.outputs()
        x_des, y_des = _controller_values(sc)["x_des"], _controller_values(sc)["y_des"]
        for k in range(steps):
            u[k] = pd.step([x_des, y_des, *y], t, h)
            y = plant.step([u[k][0], u[k][1], wind[k], 0.0, 0.0], t, h)
            t += h
    assert t != steps * h  # the time really drifted from the grid
    return u


@pytest.mark.parametrize("which", ["native", "pythonfmu"])
def test_pd_fmus_run_60s_of_float_accumulated_time(native_pd_fmu, pd_fmu, which):
    sc = _gust_scenario()
    ref = run_scenario(sc)
    wind = np.asarray(ref["wind_fx"])
    u = _float_time_master(plant_fmu_path("native"), native_pd_fmu if which == "native" else pd_fmu, sc, wind)
    np.testing.assert_allclose(u[:, 0], np.asarray(ref["u1"])[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(u[:, 1], np.asarray(ref["u2"])[:-1], rtol=0, atol=1e-9)
    # no frozen sample after t = 8 s: every sample of 8..12 s moves, and the law answers the gust at 20 s
    assert np.count_nonzero(np.diff(u[8000:12000, 1])) > 3900
    assert np.ptp(u[20000:22000, 1]) > 1e-3


def test_c_host_float_time_60s(host, native_pd_fmu, tmp_path):
    sc = _scenario("step_xy", duration=60.0)
    ref = run_scenario(sc)
    proc, rows, _ = run_closed_loop(host, plant_fmu_path("native"), native_pd_fmu, 60000, 1e-3, tmp_path,
                                    _plant_values(sc), _controller_values(sc), accumulate=True)
    assert proc.returncode == 0, proc.stderr
    assert rows[-1, 0] != 60.0  # float-accumulated time
    np.testing.assert_allclose(rows[:, 8], np.asarray(ref["u2"])[:-1], rtol=0, atol=1e-9)
    assert np.count_nonzero(np.diff(rows[8000:12000, 8])) > 3900


@pytest.mark.parametrize("which", ["native", "pythonfmu"])
def test_a_skipped_sample_is_an_error_with_a_message(native_pd_fmu, pd_fmu, which):
    fmu = native_pd_fmu if which == "native" else pd_fmu
    with _pd(fmu) as pd:
        pd.step([0.0] * 8, 0.0, 1e-3)
        with pytest.raises(SimulationError, match=r"sample instant t = 0\.001 was skipped"):
            pd.step([0.0] * 8, 2e-3, 1e-3)
    with _pd(fmu, sample_period=0.002) as pd:
        with pytest.raises(SimulationError, match="jumps over the sample instant"):
            pd.step([0.0] * 8, 0.0, 0.003)
    with _pd(fmu) as pd:  # 1e-5 sample periods off the grid is not a sample instant
        pd.step([0.0] * 8, 0.0, 1e-3)
        with pytest.raises(SimulationError, match="was skipped"):
            pd.step([0.0] * 8, 1e-3 + 1e-8, 1e-3)


def test_native_pd_fmu_refuses_bad_values_and_round_trips_state(native_pd_fmu):
    for params, message in [({"kp1": float("inf")}, "kp1: must be finite"), ({"m": -1.0}, "m: must be > 0"),
                            ({"phidot_des": "exact"}, "phidot_des = 'exact' must be one of finite_difference"),
                            ({"sample_period": 0.0}, "sample_period: must be > 0")]:
        with pytest.raises(SimulationError, match=message):  # refused by fmi2SetReal/fmi2SetString itself
            with _pd(native_pd_fmu, **params) as fmu:
                fmu.step([0.0] * 8, 0.0, 1e-3)
    rng = random.Random(3)
    seq = [[rng.uniform(-1, 1) for _ in PD_INPUTS] for _ in range(20)]
    with _pd(native_pd_fmu) as fmu:
        for k in range(10):
            fmu.step(seq[k], k * 1e-3, 1e-3)
        state = fmu.get_state()
        blob = fmu.serialize_state(state)
        first = [fmu.step(seq[k], k * 1e-3, 1e-3) for k in range(10, 20)]
        fmu.set_state(state)
        again = [fmu.step(seq[k], k * 1e-3, 1e-3) for k in range(10, 20)]
        fmu.set_state(fmu.deserialize_state(blob))
        third = [fmu.step(seq[k], k * 1e-3, 1e-3) for k in range(10, 20)]
        fmu.free_state(state)
    assert first == again == third


# ------------------------------------------------------------------------- the policy FMU
POLICY = ROOT / "results" / "ppo" / "policy"


@pytest.fixture(scope="session")
def policy_fmu(tmp_path_factory):
    from controllers.policy_fmu import export_policy_fmu

    return export_policy_fmu(POLICY, tmp_path_factory.mktemp("policy_fmu") / "ppo.fmu")


def _policy_scenario(x0=(0.0,) * 6, goal=(1.0, 1.0), duration=5.0):
    return load_scenario({"name": "policy_step", "duration": duration, "communication_step": 0.001,
                          "plant": {"kind": "fmu", "fmu": "native", "integrator": "rk4", "max_substep": 0.001},
                          "initial_state": dict(zip(PLANT_OUTPUTS, x0)),
                          "controller": {"type": "policy", "policy": str(POLICY)},
                          "setpoint": {"x": goal[0], "y": goal[1]}})


def test_policy_fmu_validates_and_embeds_the_policy(policy_fmu):
    from controllers.policy import load_policy

    assert not validate_fmu(str(policy_fmu))
    pol = load_policy(POLICY)
    with zipfile.ZipFile(policy_fmu) as z:
        header = z.read("sources/policy_data.h").decode()
        md = ET.fromstring(z.read("modelDescription.xml"))
    assert not any(n.startswith("resources/") for n in z.namelist())
    names = [sv.get("name") for sv in md.find("ModelVariables")]
    assert names == [*PD_INPUTS, "u1", "u2", "F1", "F2"]
    assert f"#define QC_SAMPLE_PERIOD {pol.sample_period!r}" in header
    w0 = pol.mlp.weights[0].ravel()
    assert ", ".join(repr(float(v)) for v in w0[:5]) in header


def test_c_host_policy_loop_matches_the_in_process_policy(host, policy_fmu, tmp_path):
    sc = _policy_scenario()
    ref = run_scenario(sc)
    proc, rows, _ = run_closed_loop(host, plant_fmu_path("native"), policy_fmu, 5000, 1e-3, tmp_path,
                                    _plant_values(sc), {"x_des": 1.0, "y_des": 1.0})
    assert proc.returncode == 0, proc.stderr
    for i, n in enumerate(PLANT_OUTPUTS):
        np.testing.assert_allclose(rows[:, 1 + i], np.asarray(ref[n])[1:], rtol=0, atol=1e-6, err_msg=n)
    np.testing.assert_allclose(rows[:, 7:9], np.column_stack([ref["u1"], ref["u2"]])[:-1], rtol=0, atol=1e-6)
    assert np.hypot(rows[-1, 1] - 1.0, rows[-1, 2] - 1.0) < 0.05  # it flew to the goal


def test_policy_fmu_equals_the_policy_block_on_the_100_evaluation_episodes(host, policy_fmu, tmp_path):
    """Every sample of the committed evaluation's 100 random-goal episodes (results/ppo/evaluation.json):
    the FMU's outputs in the C host equal PolicyBlock's for the same measured states to 1e-6."""
    import json

    from controllers.policy import PolicyBlock

    episodes = json.loads((ROOT / "results" / "ppo" / "evaluation.json").read_text())["random_goal"]["ppo"][
        "per_episode"]
    assert len(episodes) == 100
    block = PolicyBlock(POLICY)
    every = round(block.sample_period / 1e-3)
    worst, samples = 0.0, 0
    for ep in episodes:
        sc = _policy_scenario(ep["initial_state"], ep["goal"])
        proc, rows, _ = run_closed_loop(host, plant_fmu_path("native"), policy_fmu, 5000, 1e-3,
                                        tmp_path / str(ep["episode"]), {**_plant_values(sc), "m": ep["mass"]},
                                        {"x_des": ep["goal"][0], "y_des": ep["goal"][1]})
        assert proc.returncode == 0, proc.stderr
        states = np.vstack([ep["initial_state"], rows[:-1, 1:7]])  # the state at t_k, before step k
        block.reset(0.0)
        for k in range(0, 5000, every):
            u = block.step(k * 1e-3, [*ep["goal"], *states[k]])
            worst = max(worst, abs(u[0] - rows[k, 7]), abs(u[1] - rows[k, 8]))
            samples += 1
    assert samples == 100 * 250
    assert worst <= 1e-6, worst


# --------------------------------------------------------------- rebuilt elsewhere: libm
def test_fmpy_rebuild_links_libm_and_loads_in_the_plain_c_host(host, native_pd_fmu, tmp_path):
    """The native FMUs rebuilt from their sources/ by fmpy's CMake build with the documented option link
    libm and run in the C host (which links no libm itself); fmpy's plain build leaves sin undefined."""
    import subprocess

    from controllers.native_build import rebuild_with_fmpy

    plant = rebuild_with_fmpy(plant_fmu_path("native"), tmp_path / "plant" / "PlanarQuadrotorNative.fmu")
    pd = rebuild_with_fmpy(native_pd_fmu, tmp_path / "pd" / "PDControllerNative.fmu")
    for fmu in (plant, pd):
        with zipfile.ZipFile(fmu) as z:
            assert any(n.startswith("binaries/linux64/") for n in z.namelist())
    sc = _scenario("step_xy")
    ref = run_scenario(sc)
    proc, rows, _ = run_closed_loop(host, plant, pd, 10000, 1e-3, tmp_path / "run", _plant_values(sc),
                                    _controller_values(sc))
    assert proc.returncode == 0, proc.stderr
    assert max(np.max(np.abs(rows[:, 1 + i] - np.asarray(ref[n])[1:])) for i, n in enumerate(PLANT_OUTPUTS)) <= 1e-9
    nm = subprocess.run(["nm", "-D", str(host)], capture_output=True, text=True).stdout
    assert " U sin" not in nm and " U cos" not in nm  # the host itself brings no libm
