"""One validation idiom (pydantic models, located messages from fmikit.validation) for the FMU env config, the
policy format and sweep files: generated bad input gives every problem at once, each with its key path, unknown
keys refused with the keys allowed and a "did you mean"."""

from __future__ import annotations

import copy
import json
import math
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.policy_format import PolicyFormatError, read_policy_json
from fmikit.errors import ScenarioError
from rl.config import EnvConfigError
from rl.fmu_env_config import (
    ActionVariable,
    BoundsTermination,
    ObservationVariable,
    QuadraticReward,
    StartSampler,
    parse_list,
    read_config,
)

#: a problem: a key path (names, [i], quoted keys), then ':' and a message
PROBLEM = re.compile(r"^[A-Za-z_'(][^:\n]*: \S")
SETTINGS = dict(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
WEIRD = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True, allow_infinity=True),
                  st.text(max_size=5), st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3),
                                                                                          st.integers(), max_size=2))


def _env_config(actions, observations, start_values, reward, termination):
    """Parse an FMUEnv config's parts as FMUEnv does (read_config, then the variables)."""
    kw, _ = read_config({"actions": actions, "observations": observations, "start_values": start_values,
                         "reward": reward, "termination": termination})
    parse_list(kw["actions"], ActionVariable, "actions")
    parse_list(kw["observations"], ObservationVariable, "observations")
    return kw


GOOD_ENV = {"actions": [{"name": "u", "low": -2.0, "high": 2.0, "normalized": True}],
            "observations": ["theta", {"name": "omega", "low": -50.0, "high": 50.0}],
            "start_values": {"theta0": {"uniform": [-1.0, 1.0]}, "omega0": 0.0, "l": {"choice": [0.9, 1.1]}},
            "reward": {"constant": 1.0, "observations": {"theta": {"target": 0.5, "weight": 1.0}},
                       "actions": {"u": 0.001}},
            "termination": {"bounds": {"theta": [-3.0, 3.0]}, "penalty": 10.0}}
#: places in GOOD_ENV a generated value goes to (a path of keys and indices)
ENV_PLACES = [("actions", 0, "low"), ("actions", 0, "high"), ("actions", 0, "normalized"), ("actions", 0, "name"),
              ("actions", 0, "lo"), ("observations", 1, "high"), ("observations", 1, "hihg"),
              ("start_values", "theta0", "uniform"), ("start_values", "omega0"), ("start_values", "l", "choice"),
              ("start_values", "theta0", "gauss"), ("reward", "constant"), ("reward", "observations", "theta",
                                                                              "weight"),
              ("reward", "actoins"), ("termination", "bounds", "theta"), ("termination", "penalty")]


def _put(data, place, value):
    node = data
    for k in place[:-1]:
        node = node[k]
    node[place[-1]] = value


def _assert_located(problems):
    assert problems
    for p in problems:
        assert isinstance(p, str) and "\n" not in p and len(p) < 1000, repr(p)
        assert PROBLEM.match(p), f"problem without a key path: {p!r}"


@settings(**SETTINGS)
@given(st.lists(st.tuples(st.sampled_from(ENV_PLACES), WEIRD), min_size=1, max_size=4))
def test_generated_env_configs_validate_or_name_every_key_path(changes):
    data = copy.deepcopy(GOOD_ENV)
    for place, value in changes:
        _put(data, place, value)
    try:
        _env_config(**data)
    except EnvConfigError as e:
        problems = getattr(e, "problems", None) or [str(e)]
        _assert_located(problems)
        assert isinstance(e, ValueError) and "Traceback" not in str(e)


def test_env_config_problems_come_all_at_once_with_did_you_mean():
    with pytest.raises(EnvConfigError) as e:
        read_config({"actions": [], "episode_tim": 2.0, "fmu": ""})
    text = str(e.value)
    assert "episode_tim: unknown key" in text and "did you mean 'episode_time'?" in text
    assert "fmu: must not be empty" in text
    with pytest.raises(EnvConfigError) as e:
        StartSampler({"l": {"uniform": [1.0, math.inf]}, "m": {"gauss": [1, 0.1]}, "k": None,
                      "j": {"normal": [0.0, -1.0]}, "q": {"uniform": [1.0]}})
    assert e.value.problems == ["start_values.l.uniform[1]: must be a finite number, got inf",
                                "start_values.m.gauss: unknown key (allowed: uniform, normal, choice)",
                                "start_values.k: must be a finite number, got None",
                                "start_values.j: normal: standard deviation -1.0 is negative",
                                "start_values.q.uniform: expected two numbers, got [1.0]"]
    with pytest.raises(EnvConfigError) as e:
        QuadraticReward({"constant": "x", "observations": {"theta": {"target": 1.0}}, "actoins": {}})
    assert e.value.problems == ["reward.constant: expected a number, got 'x'",
                                "reward.observations.theta.weight: required key missing",
                                "reward.actoins: unknown key (allowed: constant, observations, actions); "
                                "did you mean 'actions'?"]
    with pytest.raises(EnvConfigError) as e:
        BoundsTermination({"bounds": {"x": [1.0, 0.0], "y": [math.nan, 1.0]}, "penalty": True})
    assert e.value.problems == ["termination.bounds.x: low 1.0 must be below high 0.0",
                                "termination.bounds.y[0]: must be a number, got nan",
                                "termination.penalty: expected a number, got True"]
    with pytest.raises(EnvConfigError) as e:  # both actions' problems, each naming its variable
        parse_list([{"name": "u", "low": 1.0, "high": -1.0}, {"name": "v", "low": "a", "high": 2.0}],
                   ActionVariable, "actions")
    assert e.value.problems == ["actions[0]: low (1.0) must be below high (-1.0) (action 'u')",
                                "actions[1].low: expected a number, got 'a' (action 'v')"]


# ----------------------------------------------------------------- the policy format
def _good_policy() -> dict:
    from controllers.policy_format import ACTION_DIM, FORMAT, OBS_DIM, VERSION, WEIGHTS_FILE

    return {"format": FORMAT, "version": VERSION, "weights": {"file": WEIGHTS_FILE, "sha256": "0" * 64},
            "network": {"layer_sizes": [OBS_DIM, 8, ACTION_DIM], "activation": "tanh"},
            "observation": {"error_clip": 1.0}, "action": {"mapping": "motor_thrusts", "clip": [-1.0, 1.0],
                                                           "motor_max": 2.0, "arm_length": 0.086},
            "sample_period": 0.02, "env": {}, "provenance": {"by": "test"}}


POLICY_PLACES = [("format",), ("version",), ("weights", "file"), ("weights", "sha256"), ("weights", "md5"),
                 ("network", "layer_sizes"), ("network", "activation"), ("observation", "features"),
                 ("observation", "error_clip"), ("observation", "dtype"), ("action", "clip"),
                 ("action", "motor_max"), ("sample_period",), ("env", "x"), ("pickle",)]


@settings(**SETTINGS)
@given(st.lists(st.tuples(st.sampled_from(POLICY_PLACES), WEIRD), min_size=1, max_size=4),
       st.sets(st.sampled_from(["network", "weights", "sample_period"]), max_size=2))
def test_generated_policy_files_validate_or_name_every_key_path(tmp_path, changes, dropped):
    data = _good_policy()
    for place, value in changes:
        _put(data, place, value)
    for k in dropped:
        data.pop(k)
    f = tmp_path / "policy.json"
    text = json.dumps(data, allow_nan=True)
    f.write_text(text)
    try:
        read_policy_json(f)
    except PolicyFormatError as e:
        msg = str(e)
        assert msg.startswith(f"{f}: ") and "\n" not in msg and len(msg) < 5000, msg
        if "NaN is not valid JSON" in msg or "Infinity is not valid JSON" in msg:
            return
        _assert_located(msg[len(f"{f}: "):].split("; "))


def test_policy_problems_come_all_at_once(tmp_path):
    data = _good_policy()
    data["pickle"] = 1
    data["network"]["activaton"] = data["network"].pop("activation")
    data["action"]["motor_max"] = "big"
    data.pop("sample_period")
    f = tmp_path / "policy.json"
    f.write_text(json.dumps(data))
    with pytest.raises(PolicyFormatError) as e:
        read_policy_json(f)
    msg = str(e.value)
    for part in ("pickle: unknown key", "network.activation: required key missing",
                 "network.activaton: unknown key (allowed: layer_sizes, activation); did you mean 'activation'?",
                 "action.motor_max: expected a number, got 'big'", "sample_period: required key missing"):
        assert part in msg, msg


# --------------------------------------------------------------------- sweep files
def test_sweep_problems_come_all_at_once_with_did_you_mean(tmp_path):
    from cosim.studies.spec import load_sweep

    base = {"name": "b", "duration": 0.01, "plant": {"kind": "linear"}, "controller": {"type": "pd"}}
    with pytest.raises(ScenarioError) as e:
        load_sweep({"name": "s", "base": base, "smaples": 3, "description": 4, "seed": -1,
                    "success": {"overshoot": {"mx": 1.0}, "final_state": {}},
                    "vary": {"initial_state.phi": {"uniform": [0.0, 1.0]}}})
    problems = e.value.problems
    for want in ("smaples: unknown key (allowed: name, description, base, set, vary, samples, seed, success, "
                 "plot); did you mean 'samples'?",
                 "description: expected a string, got 4", "seed: expected an integer >= 0, got -1",
                 "success.overshoot.mx: unknown key (allowed: min, max); did you mean 'max'?",
                 "success.final_state: expected a mapping with min and/or max",
                 "samples: required with random fields (uniform/normal/choice)"):
        assert want in problems, problems
    _assert_located(problems)


def test_start_value_distributions_are_the_model_s():
    from rl.fmu_env_schema import Distribution

    assert tuple(Distribution.model_fields) == StartSampler.KINDS
