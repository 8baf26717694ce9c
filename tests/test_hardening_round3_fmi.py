"""Third hardening round, the FMUs as other tools meet them: the pythonfmu FMUs refuse setting an output, or a
fixed parameter after initialisation (FMI 2.0 co-simulation allows inputs and tunable parameters only), with an
error logged and the next step failing; every modelDescription writes each start value as the shortest decimal
that reads back as the same double (not pythonfmu's %.16g: 9.800000000000001); every FMU of the project has the
same default experiment."""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from fmikit.errors import SimulationError

ROOT = Path(__file__).resolve().parents[1]


def _md(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.fixture(scope="module")
def policy_fmu(tmp_path_factory):
    from controllers.policy_fmu import ensure_policy_fmu

    return ensure_policy_fmu(ROOT / "results" / "ppo" / "policy", tmp_path_factory.mktemp("policy"))


def _shortest(text: str) -> str:
    r = repr(float(text))
    return r[:-2] if r.endswith(".0") else r


@pytest.mark.parametrize("which", ["plant_fmu", "native_fmu", "pd_fmu"])
def test_start_values_are_the_shortest_round_trip_decimal(request, which):
    md = _md(request.getfixturevalue(which))
    starts = {sv.get("name"): sv.find("Real").get("start") for sv in md.iter("ScalarVariable")
              if sv.find("Real") is not None and sv.find("Real").get("start") is not None}
    assert starts, "no Real start values"
    noisy = {n: s for n, s in starts.items() if len(s.lstrip("-")) > len(_shortest(s).lstrip("-"))}
    assert not noisy, f"start values with float noise: {noisy}"
    for name, text in (("g", "9.8"), ("L", "0.086")):  # pythonfmu wrote 9.800000000000001, 0.08599999999999999
        assert starts.get(name, text) == text


def test_every_fmu_has_the_same_default_experiment(plant_fmu, native_fmu, pd_fmu, policy_fmu):
    seen = {}
    for fmu in (plant_fmu, native_fmu, pd_fmu, policy_fmu):
        de = _md(fmu).find("DefaultExperiment")
        seen[Path(fmu).name] = tuple(float(de.get(k)) for k in ("startTime", "stopTime", "stepSize"))
    assert len(set(seen.values())) == 1, seen


def _plant(plant_fmu):
    from fmikit.runtime import FMUInstance

    return FMUInstance(plant_fmu, inputs=("u1", "u2"), outputs=("x", "y"), parameters={"x0": 0.5})


@pytest.mark.parametrize("name, value, match", [("x", 1.0, "output x cannot be set"),
                                                ("x0", 2.0, "x0 is fixed"),
                                                ("max_substep", 1e-4, "max_substep is fixed")])
def test_setting_an_output_or_a_fixed_parameter_after_initialisation_is_refused(plant_fmu, name, value, match):
    fmu = _plant(plant_fmu)
    try:
        before = fmu.get([name])[0]
        try:
            fmu.set({name: value})
            fmu.step([1.764, 0.0], 0.0, 1e-3)
        except SimulationError as e:
            err = str(e) + " ".join(m for _, _, m in fmu.log)
        else:
            err = None
        assert err is not None and match in err, (err, fmu.log)
        assert fmu.get([name])[0] == pytest.approx(before) or name == "x"
    finally:
        fmu.close()


def test_tunable_parameters_and_inputs_can_still_be_set(plant_fmu):
    fmu = _plant(plant_fmu)
    try:
        fmu.set({"m": 0.2})
        out = fmu.step([1.764, 0.0], 0.0, 1e-3)
        assert out[0] == pytest.approx(0.5)  # x0 = 0.5 was set before initialisation
        assert fmu.get(["m"])[0] == 0.2
    finally:
        fmu.close()


@pytest.mark.parametrize("kw, fragment", [({"max_substep": 0.0}, "max_substep = 0.0"),
                                         ({"integrator": "rk45"}, "integrator = 'rk45'")])
def test_fixed_parameters_set_before_initialisation_are_still_checked(plant_fmu, kw, fragment):
    from fmu_plant.plant_fmu import PlantFMU

    with pytest.raises(SimulationError, match=fragment):
        fmu = PlantFMU(plant_fmu, **kw)
        try:
            fmu.step([1.764, 0.0, 0.0, 0.0, 0.0], 0.0, 1e-3)
        finally:
            fmu.close()
