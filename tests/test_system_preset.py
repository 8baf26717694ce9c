"""The quadrotor scenarios as systems (docs/decisions.md, "Systems and registries"): :func:`cosim.system.preset.scenario_system` translates a scenario
file into the general System (the plant FMU or linear plant and the scenario's blocks as components, the name
routing as connections) and :func:`cosim.system.run.run_system` runs it to the very numbers of
:func:`cosim.master.run_scenario`, bit for bit, for every kind of plant, controller, setpoint and disturbance
of the committed scenarios (the MPC's solve times are wall-clock measurements and differ run to run)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ["paper/step_xy.yaml", "paper/step_xy_linear.yaml", "paper/table3_xy_nonlinear.yaml",
             "paper/open_loop_thrust_sine.yaml", "thrust_limited_step.yaml", "wind_gust_hover.yaml",
             "waypoints.yaml", "open_loop_table.yaml", "controllers/lqr_circle.yaml",
             "controllers/mpc_step_xy.yaml", "controllers/pid_heavy_hover.yaml"]
CLOCKS = ("mpc_solve_time", "mpc_solve_cpu_time")


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_scenario_run_as_its_system_gives_the_same_numbers(name):
    from cosim.master import run_scenario
    from cosim.scenario import load_scenario
    from cosim.system.preset import run_scenario_system, scenario_system

    sc = load_scenario(ROOT / "scenarios" / name)
    if sc.duration > 3.0:
        try:
            sc = sc.with_changes({"duration": 3.0})
        except Exception:  # a setpoint step after 3 s: the whole run
            pass
    system = scenario_system(sc)
    assert system.order[-1] == "plant" and all(c.kind == "block" for c in system.components[:-1])
    assert all(c.src != c.dst for c in system.connections)
    a, b = run_scenario(sc), run_scenario_system(sc)
    assert a.names == b.names and a.complete and b.complete
    np.testing.assert_array_equal(a.time, b.time)
    for n in a.names:
        if n not in CLOCKS:
            np.testing.assert_array_equal(a[n], b[n], err_msg=n)


def test_the_translation_is_plain_data():
    import pickle

    from cosim.system.preset import scenario_system

    system = scenario_system(ROOT / "scenarios" / "thrust_limited_step.yaml")
    assert pickle.loads(pickle.dumps(system)) == system
    plant = system.component("plant")
    assert plant.kind == "fmu" and plant.parameters["integrator"] == "rk4" and "m" in plant.parameters
    assert "pd.u1_cmd -> motors.u1_cmd" in {str(c) for c in system.connections}
    assert "motors.u1 -> plant.u1" in {str(c) for c in system.connections}
    assert system.record[:8] == ("plant.x", "plant.y", "plant.phi", "plant.vx", "plant.vy", "plant.omega",
                                 "motors.u1", "motors.u2")
