"""The cascaded PD controller as its own FMI 2.0 co-simulation FMU (pythonfmu).

Its behaviour is the in-process block's own code (copied verbatim into the FMU), so the
FMU and :class:`controllers.pd.CascadedPD` give bit-identical outputs for the same inputs.
"""

from __future__ import annotations

import random
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from controllers.fmu_build import PACKAGE, PACKAGE_MODULES, SLAVE_SUPPORT
from controllers.pd import PD_INPUTS, CascadedPD
from controllers.pd_law import PDLaw
from fmikit.errors import SimulationError
from fmikit.runtime import FMUInstance

CONTROLLERS = Path(__file__).resolve().parents[1] / "controllers"


def _pd(pd_fmu, **params):
    return FMUInstance(pd_fmu, instance_name="pd", inputs=PD_INPUTS, outputs=("u1", "u2"), parameters=params)


def _random_inputs(rng):
    return [rng.uniform(-1.5, 1.5) for _ in PD_INPUTS]


def test_pd_fmu_validates(pd_fmu):
    assert not validate_fmu(str(pd_fmu))


def test_pd_fmu_carries_the_block_code_verbatim(pd_fmu):
    with zipfile.ZipFile(pd_fmu) as z:
        for name in PACKAGE_MODULES:
            assert z.read(f"resources/{PACKAGE}/{name}") == (CONTROLLERS / name).read_bytes()
        assert z.read(f"resources/{PACKAGE}/{SLAVE_SUPPORT.name}") == SLAVE_SUPPORT.read_bytes()


@pytest.mark.parametrize("config", [
    {},
    {"phidot_des": "analytic"},
    {"x_loop_sign": "printed", "kp1": 5.0, "kd3": 0.01},
    {"first_sample": "zero", "m": 0.2, "g": 9.81},
    {"sample_period": 0.004},
])
def test_pd_fmu_equals_in_process_block(pd_fmu, config):
    h = 1e-3
    law_kw = {k: v for k, v in config.items() if k != "first_sample"}
    block = CascadedPD(PDLaw(**law_kw), first_sample=config.get("first_sample", "compute"))
    block.reset(0.0)
    rng = random.Random(7)
    ts = config.get("sample_period", h)
    every = round(ts / h)
    held = (0.0, 0.0)
    n_diff = 0
    with _pd(pd_fmu, **config) as fmu:
        for k in range(600):
            u = _random_inputs(rng)
            got = fmu.step(u, k * h, h)
            if k % every == 0:
                held = tuple(block.step(k * h, u))
            assert tuple(got) == held, f"step {k}: FMU {got} != block {held}"
            n_diff += got[1] != 0.0
    assert n_diff > 100  # the outputs really vary


def test_pd_fmu_tunable_gain_reaches_the_running_law(pd_fmu):
    u = [1.0, 1.0, 0.0, 0.5, 0.0, 0.0, 0.1, 0.0]
    with _pd(pd_fmu) as fmu:
        a = fmu.step(u, 0.0, 1e-3)
        fmu.set({"kp1": 10.0})
        b = fmu.step(u, 1e-3, 1e-3)
    law = PDLaw()
    ra = law(*u)
    law.kp1 = 10.0
    rb = law(*u)
    assert tuple(a) == ra and tuple(b) == rb and b[0] != a[0]


def test_pd_fmu_state_round_trips(pd_fmu):
    rng = random.Random(3)
    seq = [_random_inputs(rng) for _ in range(20)]
    with _pd(pd_fmu) as fmu:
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


@pytest.mark.parametrize("params, message", [
    ({"kp1": float("inf")}, "kp1: must be finite"),
    ({"m": -1.0}, "m: must be > 0"),
    ({"phidot_des": "exact"}, "phidot_des = 'exact' must be one of finite_difference, analytic"),
    ({"sample_period": 0.0}, "sample_period: must be > 0"),
])
def test_pd_fmu_bad_parameter_is_an_error_naming_it(pd_fmu, params, message):
    with _pd(pd_fmu, **params) as fmu:
        with pytest.raises(SimulationError, match=message):
            fmu.step([0.0] * 8, 0.0, 1e-3)


def test_pd_fmu_bad_input_and_bad_step(pd_fmu):
    with _pd(pd_fmu) as fmu:
        fmu.step([0.0] * 8, 0.0, 1e-3)
        with pytest.raises(SimulationError, match="input vy = nan is not finite"):
            fmu.step([0.0] * 6 + [float("nan"), 0.0], 1e-3, 1e-3)
    with _pd(pd_fmu, sample_period=0.002) as fmu:
        with pytest.raises(SimulationError, match="jumps over the sample instant"):
            fmu.step([0.0] * 8, 0.0, 0.003)
