"""The quadrotor scenarios are a preset of the system engine (docs/decisions.md, "Systems and registries"):
:func:`cosim.master.run_scenario` translates a scenario file into its System
(:func:`cosim.system.preset.scenario_system`: the plant FMU or linear plant and the scenario's blocks as
components, the name routing as connections) and runs it on :meth:`cosim.master.Master.of_units`, the engine
every system runs on. Its numbers, columns and metadata are those of the engine's plant-and-blocks form
(``Master(plant, blocks)``, the form every scenario ran in before), bit for bit, for every kind of plant,
controller, setpoint and disturbance of the committed scenarios, in the Python and the compiled loop (the
MPC's solve times are wall-clock measurements and differ run to run)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ["paper/step_xy.yaml", "paper/step_xy_linear.yaml", "paper/table3_xy_nonlinear.yaml",
             "paper/open_loop_thrust_sine.yaml", "thrust_limited_step.yaml", "wind_gust_hover.yaml",
             "waypoints.yaml", "open_loop_table.yaml", "controllers/lqr_circle.yaml",
             "controllers/mpc_step_xy.yaml", "controllers/pid_heavy_hover.yaml", "native:paper/step_xy.yaml",
             "native:thrust_limited_step.yaml", "native3:paper/recover_phi_1.yaml"]
CLOCKS = ("mpc_solve_time", "mpc_solve_cpu_time")
VOLATILE = ("wall_time_s", "started_utc")


def _plant_and_blocks(sc):
    """The scenario run as it was before the preset: ``Master(plant, blocks)`` with the plant FMU (the
    process's pooled instance) or the linear plant."""
    from cosim.blocks import build_blocks
    from cosim.master import Master, plant_fmu_path
    from cosim.plants import LinearPlant, acquire_plant

    blocks = build_blocks(sc)
    if sc.plant.kind == "linear":
        method = "exact" if sc.plant.linear_method == "exact" else sc.plant.integrator
        plant, release = LinearPlant(sc.plant_params(), sc.initial_state.as_tuple(), method=method,
                                     max_substep=sc.plant.max_substep), None
    else:
        plant, release = acquire_plant(plant_fmu_path(sc.plant.fmu_kind), sc.plant_params(),
                                       sc.initial_state.as_tuple(), sc.plant.integrator, sc.plant.max_substep)
    try:
        return Master(plant, blocks, sc.communication_step, sc.n_steps, record_every=sc.record_every,
                      record=sc.output.signals).run()
    finally:
        if release is not None:
            release(plant, True)


def _load(name):
    from cosim.scenario import load_scenario

    kind, _, name = name.rpartition(":")
    doc = yaml.safe_load((ROOT / "scenarios" / name).read_text())
    if kind:
        doc["plant"].update({"fmu": "native", "fmi": 3 if kind == "native3" else 2})
    sc = load_scenario(doc, base_dir=(ROOT / "scenarios" / name).parent)
    if sc.duration > 3.0:
        try:
            sc = sc.with_changes({"duration": 3.0})
        except Exception:  # a setpoint step after 3 s: the whole run
            pass
    return sc


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_scenario_runs_as_its_system_with_the_numbers_of_the_plant_and_blocks_form(name):
    from cosim.master import run_scenario
    from cosim.system.preset import scenario_system

    sc = _load(name)
    system = scenario_system(sc)
    assert system.order[-1] == "plant" and all(c.kind == "block" for c in system.components[:-1])
    assert all(c.src != c.dst for c in system.connections)
    a, b = run_scenario(sc), _plant_and_blocks(sc)
    assert a.names == b.names and a.complete and b.complete
    assert a.metadata["loop"] == b.metadata["loop"] == ("compiled" if name.startswith("native") else "python")
    assert a.metadata.get("loop_reason") == b.metadata.get("loop_reason")
    np.testing.assert_array_equal(a.time, b.time)
    for n in a.names:
        if n not in CLOCKS:
            assert a[n].tobytes() == b[n].tobytes(), n
    engine = {k: v for k, v in b.metadata.items() if k not in VOLATILE}
    assert {k: a.metadata[k] for k in engine} == engine  # the engine's metadata, and the scenario's besides
    assert "exchange" not in a.metadata and a.metadata["scenario_name"] == sc.name


def test_a_failing_scenario_fails_as_in_the_plant_and_blocks_form():
    """The plant's input made non-finite by the controller: the same message (``plant input u1``), time,
    signal and partial result."""
    from cosim.master import run_scenario
    from fmikit.errors import SimulationError

    sc = _load("native:paper/step_xy.yaml").with_changes({"controller.gains.kp_y": 1e308,
                                                         "controller.gains.kd_y": 1e308,
                                                         "initial_state.y": -10.0, "initial_state.vy": -10.0,
                                                         "duration": 0.01})
    errors = []
    for run in (run_scenario, _plant_and_blocks):
        with pytest.raises(SimulationError) as info:
            run(sc)
        errors.append(info.value)
    a, b = errors
    assert "plant input u1" in str(a) and str(a) == str(b) and a.time == b.time and a.signal == b.signal == "u1"
    for n in a.result.names:
        assert a.result[n].tobytes() == b.result[n].tobytes(), n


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
