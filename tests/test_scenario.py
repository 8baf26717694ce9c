"""Scenario validation: every kind of bad scenario gives its error with its key path."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from pydantic import ValidationError

from cosim.cli import SCENARIO_DIR
from cosim.scenario import Scenario, check_scenario, load_scenario
from fmikit.errors import ScenarioError
from quadcosim.cli import main

GOOD = {"name": "ok", "duration": 1.0, "controller": {"type": "pd"}, "setpoint": {"x": 1.0, "y": 1.0}}


def _with(**changes):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in GOOD.items()}
    for dotted, value in changes.items():
        node = d
        *parents, last = dotted.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        if value is _DROP:
            node.pop(last, None)
        else:
            node[last] = value
    return d


_DROP = object()


def _problems(data):
    with pytest.raises(ScenarioError) as e:
        load_scenario(data)
    return e.value.problems


def test_shipped_scenarios_are_valid():
    files = [f for sub in ("", "paper", "controllers") for f in sorted((SCENARIO_DIR / sub).glob("*.yaml"))]
    names = {f.stem for f in files}
    for required in ("step_x", "step_y", "step_xy", "step_x_linear", "step_y_linear", "step_xy_linear",
                     "recover_phi_-0.5", "recover_phi_1", "open_loop_thrust_step", "open_loop_moment_step",
                     "open_loop_thrust_sine", "table2_x_linear", "table2_y_linear", "table3_xy_nonlinear",
                     "wind_gust_hover", "thrust_limited_step", "lqr_step_xy", "mpc_figure_eight",
                     "lqr_step_xy_fmu_model"):
        assert required in names
    for f in files:
        sc = load_scenario(f)
        assert sc.name == f.stem, f  # the file name is the scenario (and result folder) name
        assert sc.source == str(f)


def test_defaults_and_derived_values():
    sc = load_scenario(GOOD)
    assert isinstance(sc, Scenario)
    assert sc.plant.kind == "fmu" and sc.plant.fmu == "python" and sc.plant.integrator == "rk4"
    assert sc.plant_params().g == 9.8
    assert sc.n_steps == 1000 and sc.sample_period == 1e-3 and sc.record_every == 1
    assert sc.setpoint_schedule() == ([(0.0, 1.0, 1.0)], (0.0, 0.0))
    with pytest.raises(ValidationError, match="frozen"):
        sc.duration = 2.0
    changed = sc.with_changes({"controller.gains.kp_x": 3.0})
    assert changed.controller.gains.kp_x == 3.0 and sc.controller.gains.kp_x == 2.5


def test_schema_defaults_are_the_papers_gains_and_params():
    """Literal copies of the paper's Table I and gains (independent of PAPER_GAINS / PAPER_VALUES)."""
    sc = load_scenario(GOOD)
    assert sc.controller.gains.law_kwargs() == {"kp1": 7.0, "kd1": 1.42, "kp2": 2.5, "kd2": 0.56,
                                                 "kp3": 0.04, "kd3": 0.008}
    g = sc.with_changes({"controller.gains.kd_phi": 0.01, "controller.gains.kp_y": 5.0}).controller.gains
    assert g.law_kwargs()["kd3"] == 0.01 and g.law_kwargs()["kp1"] == 5.0 and g.law_kwargs()["kp2"] == 2.5
    assert sc.plant.params.model_dump() == {"m": 0.18, "g": 9.8, "L": 0.086, "J": 2.5e-4}


def test_with_changes_list_items_by_key_path():
    sc = load_scenario(SCENARIO_DIR / "wind_gust_hover.yaml")
    old = sc.disturbances[0].value
    changed = sc.with_changes({"disturbances[0].value": 0.2})
    assert changed.disturbances[0].value == 0.2 and sc.disturbances[0].value == old != 0.2
    assert changed.source == sc.source and changed.base_dir == sc.base_dir
    assert sc.with_changes({"disturbances.0.value": 0.2}) == changed  # ``.0`` is the same item


@pytest.mark.parametrize(
    "changes, fragment",
    [
        ({"disturbances[5].value": 0.2}, "disturbances[5]: index out of range"),
        ({"disturbances[0]..value": 0.2}, "'disturbances[0]..value': not a key path"),
        ({"duration.value": 1.0}, "duration: is a float, cannot hold 'value'"),
        ({"disturbances[0].bogus": 1.0}, "disturbances[0].bogus: unknown key"),
    ],
)
def test_with_changes_bad_path_is_a_scenario_error_naming_it(changes, fragment):
    sc = load_scenario(SCENARIO_DIR / "wind_gust_hover.yaml")
    with pytest.raises(ScenarioError) as e:
        sc.with_changes(changes)
    assert any(fragment in p for p in e.value.problems), e.value.problems
    assert "wind_gust_hover.yaml" in str(e.value)  # the file the scenario came from


@pytest.mark.parametrize(
    "changes, expected",
    [
        ({"controller__gains": {"kp_x": "fast"}}, "controller.gains.kp_x: expected a number, got 'fast'"),
        ({"controller__gains": {"kp_x": True}}, "controller.gains.kp_x: expected a number, got True"),
        ({"controller__gains": {"kp_z": 1.0}}, "controller.gains.kp_z: unknown key (allowed: kp_y,"),
        ({"bogus": 1}, "bogus: unknown key"),
        ({"duration": _DROP}, "duration: required key missing"),
        ({"duration": -1.0}, "duration: must be > 0, got -1.0"),
        ({"duration": float("inf")}, "duration: must be a finite number, got inf"),
        ({"name": "has space"}, "name: expected a name of letters"),
        ({"plant": {"params": {"m": 0.0}}}, "plant.params.m: must be > 0, got 0.0"),
        ({"plant": {"params": {"g": -9.8}}}, "plant.params.g: must be >= 0, got -9.8"),
        ({"plant": {"integrator": "rk45"}}, "plant.integrator: expected one of 'rk4' or 'euler', got 'rk45'"),
        ({"plant": {"kind": "linear", "fmu": "native"}}, "plant.fmu: only for kind fmu"),
        ({"plant": {"linear_method": "exact"}}, "plant.linear_method: only for kind linear"),
        ({"controller": {"type": "fuzzy"}}, "controller.type: expected one of 'pd', 'open_loop', 'policy', 'pid', 'lqr', 'mpc', got 'fuzzy'"),
        ({"controller": {}}, "controller.type: required key missing"),
        ({"controller": {"type": "pd", "inputs": {}}}, "controller.inputs: unknown key"),
        ({"controller": {"type": "pd", "phidot_des": "zero"}}, "controller.phidot_des: expected one of"),
        ({"controller": {"type": "pd", "motor_limits": {"f_max": 1.0, "f_min": 2.0}}},
         "controller.motor_limits.f_min: 2.0 must be below f_max 1.0"),
        ({"controller": {"type": "open_loop", "inputs": {"u3": {"type": "constant", "value": 1}}}},
         "controller.inputs.u3: unknown key (expected one of 'u1' or 'u2')"),
        ({"controller": {"type": "open_loop", "inputs": {"u1": {"type": "sine", "amplitude": 1}}}},
         "controller.inputs.u1.frequency: required key missing"),
        ({"controller": {"type": "policy", "policy": "no/such/policy.zip"}}, "controller.policy: file"),
        ({"duration": 1.0005}, "duration: 1.0005 s is not a multiple of communication_step 0.001 s"),
        ({"controller__sample_period": 0.0015}, "controller.sample_period: 0.0015 s is not a multiple"),
        ({"output": {"record_interval": 0.0025}}, "output.record_interval: 0.0025 s is not a multiple"),
        ({"output": {"signals": ["x", "speed"]}}, "output.signals[1]: unknown signal 'speed'"),
        ({"setpoint": {"x": 1.0, "steps": [{"time": 0, "x": 1, "y": 1}]}}, "setpoint: give one of x/y, steps"),
        ({"setpoint": {"steps": [{"time": 0.5, "x": 1, "y": 1}, {"time": 0.2, "x": 0, "y": 0}]}},
         "setpoint.steps[1].time: 0.2 s is not after the previous step (0.5 s)"),
        ({"setpoint": {"steps": [{"time": 5.0, "x": 1, "y": 1}]}}, "setpoint.steps[0].time: 5.0 s is after the end"),
        ({"setpoint": {"waypoints": {"points": []}}}, "setpoint.waypoints.points: must not be empty"),
        ({"disturbances": [{"type": "constant", "value": 0.1}]}, "disturbances[0].signal: required key missing"),
        ({"disturbances": [{"signal": "wind_fz", "type": "constant", "value": 0.1}]},
         "disturbances[0].signal: expected one of 'wind_fx', 'wind_fy' or 'torque_dist', got 'wind_fz'"),
        ({"disturbances": [{"signal": "wind_fx", "type": "gust", "start": 2.0, "end": 1.0, "value": 1}]},
         "disturbances[0].end: 1.0 s must be after start 2.0 s"),
        ({"disturbances": [{"signal": "wind_fx", "type": "wobble"}]}, "disturbances[0].type: expected one of"),
        ({"disturbances": {"signal": "wind_fx"}}, "disturbances: expected a list"),
        ({"metrics": {"wanted": ["overshoot", "beauty"]}}, "metrics.wanted[1]: expected one of"),
        ({"metrics": {"signals": ["x", "height"]}}, "metrics.signals[1]: unknown signal 'height'"),
        ({"metrics": {"signals": ["vy"]}, "output": {"signals": ["x", "y"]}},
         "metrics.signals[0]: 'vy' is not recorded (add it to output.signals)"),
        ({"initial_state": {"theta": 1.0}}, "initial_state.theta: unknown key"),
    ],
)
def test_bad_scenario_reports_key_path(changes, expected):
    problems = _problems(_with(**changes))
    assert any(p.startswith(expected) for p in problems), problems


def test_every_problem_is_listed_at_once(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(textwrap.dedent("""\
        name: bad
        duration: 10.0005
        controller:
          type: pd
          gains: {kp_x: fast, kd_y: [1]}
          sample_period: 0.0015
        plant: {params: {m: -1}}
        setpoint: {x: 1, y: 1}
        disturbances:
          - {signal: wind_fx, type: gust, start: 2, end: 1, value: 0.1}
        extra: 1
        """))
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    err = e.value
    assert err.source == str(f) and str(f) in str(err)
    starts = ["controller.gains.kp_x:", "controller.gains.kd_y:", "plant.params.m:", "extra:", "duration:",
              "controller.sample_period:", "disturbances[0].end:"]
    for s in starts:
        assert any(p.startswith(s) for p in err.problems), (s, err.problems)
    assert len(err.problems) == len(starts)
    assert check_scenario(f) == err.problems


@pytest.mark.parametrize(
    "text, fragment",
    [("", "the file is empty"), ("- 1\n- 2\n", "(top level): expected a mapping"),
     ("name: a\nduration: [1\n", "invalid YAML"), ("name: a\nname: b\nduration: 1\n", "line 2: duplicate key 'name'"),
     ("!!python/object:os.system {}\n", "invalid YAML")],
)
def test_bad_yaml_files(tmp_path, text, fragment):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    assert fragment in str(e.value) and str(f) in str(e.value)


def test_yaml_1_2_numbers(tmp_path):
    """PyYAML alone reads 1e1 as a string; scenarios accept it as a number."""
    f = tmp_path / "s.yaml"
    f.write_text("name: s\nduration: 1e1\ncommunication_step: 1.0e-3\ncontroller: {type: pd}\n")
    assert load_scenario(f).duration == 10.0


def test_table_source_file_problems(tmp_path):
    (tmp_path / "t.csv").write_text("time,u1\n0,1.0\n0.5,abc\n0.6,2\n0.4,3\n")
    d = {"name": "t", "duration": 1.0,
         "controller": {"type": "open_loop", "inputs": {"u1": {"type": "table", "file": "t.csv"},
                                                        "u2": {"type": "table", "file": "t.csv"}}}}
    with pytest.raises(ScenarioError) as e:
        load_scenario(d, base_dir=tmp_path)
    p = e.value.problems
    assert "controller.inputs.u1: t.csv line 3, column 'u1': expected a finite number, got 'abc'" in p
    assert "controller.inputs.u1: t.csv line 5: time 0.4 is not after the previous time 0.6" in p
    assert any(x.startswith("controller.inputs.u2: t.csv has no column 'u2'") for x in p)


def test_check_command(tmp_path, capsys):
    good = SCENARIO_DIR / "paper" / "step_xy.yaml"
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: 1\ncontroller: {type: pd, gains: {kp_x: fast}}\n")
    assert main(["check", str(good)]) == 0
    assert main(["check", str(SCENARIO_DIR), str(SCENARIO_DIR / "paper")]) == 0  # folders too
    assert main(["check", str(good), str(bad)]) == 1
    err = capsys.readouterr().err
    assert "controller.gains.kp_x: expected a number, got 'fast'" in err and str(bad) in err


def test_bad_scenario_run_leaves_no_result(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: 1\ncontroller: {type: pd, sample_period: 0.0015}\n")
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert "controller.sample_period" in capsys.readouterr().err
    assert not out.exists()


def test_paths_are_relative_to_the_scenario_file(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "u.csv").write_text("time,u1\n0,1\n1,2\n")
    (sub / "s.yaml").write_text("name: s\nduration: 1\ncontroller:\n  type: open_loop\n"
                                "  inputs: {u1: {type: table, file: u.csv}}\n")
    sc = load_scenario(sub / "s.yaml")
    assert sc.resolve("u.csv") == Path(sub.resolve() / "u.csv")


def test_readme_examples_are_valid_scenarios():
    """The key reference in scenarios/README.md loads (so the documentation cannot drift)."""
    import re

    import yaml

    text = (SCENARIO_DIR / "README.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", text, flags=re.S)
    full = load_scenario(yaml.safe_load(blocks[0]))
    assert full.controller.motor_limits.f_max == 1.2 and len(full.disturbances) == 3
    open_loop = yaml.safe_load(blocks[1])
    sc = load_scenario({"name": "ol", "duration": 1.0, **open_loop})
    assert sc.controller.inputs["u2"].time == 0.5
