"""The controller benchmark runs on the native plant FMU because its records are those of the pythonfmu plant FMU,
bit for bit (the same RK4 on the same generated equations), at a fraction of the CPU time."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.e2e

TIMINGS = ("solve_times", "solve_cpu_times")


@pytest.mark.parametrize("controller", ["PD", "PID", "LQR", "MPC", "PPO", "PPO-track"])
def test_the_native_plant_gives_the_records_of_the_pythonfmu_plant(controller):
    from cosim.studies import controllers_benchmark as cb

    assert cb.PLANT_FMU == "native"
    eps = cb.episodes(n=1)
    for set_name in ("wind_gusts", "mass_inertia"):  # disturbances, then plant parameters off nominal
        for sc in cb.random_scenarios(set_name, controller, eps):
            assert sc["plant"]["fmu"] == "native"
            python = {**sc, "plant": {**sc["plant"], "fmu": "python"}}
            a, b = cb.random_record(sc), cb.random_record(python)
            assert {k: v for k, v in a.items() if k not in TIMINGS} == \
                {k: v for k, v in b.items() if k not in TIMINGS}, (set_name, sc["name"])
            assert len(a["solve_times"]) == len(b["solve_times"])
    for sc in (cb.step_scenario(controller), cb.tracking_scenario("circle", controller)):
        assert sc["plant"] == {"fmu": "native"}
