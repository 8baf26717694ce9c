"""A system file's problems (docs/decisions.md, "Systems and registries"): each a clear message naming the component and the variable, every
problem of a file at once, unknown keys with a "did you mean"; nothing runs to find them."""

from __future__ import annotations

import pytest

from cosim.system import check_system, load_system
from fmikit.errors import ScenarioError


@pytest.fixture()
def fmus(test_fmu):
    return {m: str(test_fmu(m, 2)) for m in ("msd", "params", "feedthrough")} | {"msd3": str(test_fmu("msd", 3))}


def system(components, connections=(), **keys):
    return {"kind": "system", "name": "s", "step": 1e-3, "stop_time": 1.0, "components": components,
            "connections": list(connections), **keys}


def one(problems, *parts):
    hits = [p for p in problems if all(x in p for x in parts)]
    assert hits, problems
    return hits[0]


def test_misspelt_variable_names_component_variable_and_suggestion(fmus):
    problems = check_system(system({"plant": {"fmu": fmus["msd"]}, "gain": {"fmu": fmus["params"]}},
                                   ["plant.vv -> gain.u", "gain.y -> plant.FF"]))
    one(problems, "connections[0]", "component 'plant' has no output 'vv'", "did you mean 'v'?")
    one(problems, "connections[1]", "component 'plant' has no input 'FF'", "did you mean 'F'?")
    # the wrong causality is said as such
    problems = check_system(system({"plant": {"fmu": fmus["msd"]}}, ["plant.F -> plant.x"]))
    one(problems, "plant.F is an input of component 'plant', not an output")


def test_unit_mismatch_names_both_ends_and_their_units(fmus):
    problems = check_system(system({"a": {"fmu": fmus["msd"]}, "b": {"fmu": fmus["msd3"]}}, ["a.x -> b.F"]))
    msg = one(problems, "connections[0]", "unit mismatch")
    assert "a.x is in 'm'" in msg and "b.F is in 'N'" in msg


def test_type_mismatch_names_both_ends(fmus):
    problems = check_system(system({"f": {"fmu": fmus["feedthrough"]}, "g": {"fmu": fmus["feedthrough"]}},
                                   ["f.int_out -> g.real_in", "f.bool_out -> g.bool_in"]))
    one(problems, "connections[0]", "type mismatch", "f.int_out is Integer", "g.real_in is Real")
    assert len(problems) == 1  # the Boolean pair is fine


def test_an_input_with_two_sources(fmus):
    problems = check_system(system({"a": {"fmu": fmus["msd"]}, "g": {"fmu": fmus["params"]},
                                    "h": {"fmu": fmus["params"]}},
                                   ["g.y -> a.F", "h.y -> a.F", "a.v -> g.u", "a.v -> h.u"]))  # fan-out of a.v: fine
    assert problems == ["connections[1]: input a.F already has a source (g.y in connections[0]); an input "
                        "takes one source (fan-out from an output is fine)"]


def test_algebraic_loop_under_gauss_seidel_but_not_jacobi(fmus):
    comps = {"a": {"fmu": fmus["params"]}, "b": {"fmu": fmus["params"]}}
    loop = ["a.y -> b.u", "b.y -> a.u"]
    msg = one(check_system(system(comps, loop)), "algebraic loop under Gauss-Seidel")
    assert "a.y -> b.u -> b.y -> a.u -> a.y" in msg and "exchange: jacobi" in msg
    assert check_system(system(comps, loop, exchange="jacobi")) == []
    # a loop through a component without direct feedthrough (the mass-spring-damper's x, v) is no
    # algebraic loop: Gauss-Seidel runs it, the feedthrough component first
    sc = load_system(system({"plant": {"fmu": fmus["msd"]}, "g": {"fmu": fmus["params"]}},
                            ["plant.v -> g.u", "g.y -> plant.F"]))
    assert sc.system.order == ("g", "plant")
    # blocks have direct feedthrough too: two actuator blocks feeding each other
    blocks = {"m1": {"block": "actuator", "config": {"f_max": 2.0}},
              "m2": {"block": "actuator", "config": {"f_max": 2.0}}}
    one(check_system(system(blocks, ["m1.u1 -> m2.u1_cmd", "m2.u1 -> m1.u1_cmd"])), "algebraic loop",
        "m1.u1 -> m2.u1_cmd")


def test_every_problem_at_once_with_key_paths(fmus, tmp_path):
    problems = check_system(system(
        {"plant": {"fmu": fmus["msd"], "parameters": {"x_int": 1.0, "k": "stiff", "x": 1.0}, "step": 1.5e-3},
         "ctrl": {"block": "pdd"},
         "src": {"block": "step", "config": {"time": 0.5, "valu": 1.0}},
         "both": {"fmu": fmus["msd"], "block": "pd"},
         "missing": {"fmu": str(tmp_path / "nope.fmu")},
         "bad": {"fmu": 3}},
        ["plant.x -> nobody.u", "not a connection"],
        order=["plant", "plant"], stop_tme=2.0, record=["plant.xx"]))
    for parts in (("components.plant.parameters.x_int", "has no variable 'x_int'", "did you mean 'x_init'?"),
                  ("components.plant.parameters.k", "expected a number, got 'stiff'"),
                  ("components.plant.parameters.x", "causality output, not a parameter"),
                  ("components.plant.step", "not a multiple of step 0.001"),
                  ("components.ctrl.block", "unknown block type 'pdd'", "did you mean 'pd'?"),
                  ("components.src.config.valu", "unknown key", "did you mean 'value'?"),
                  ("components.both", "give fmu", "not both"),
                  ("components.missing.fmu", "does not exist"),
                  ("components.bad.fmu", "expected a string"),
                  ("stop_tme", "unknown key", "did you mean 'stop_time'?"),
                  ("connections[0]", "unknown component 'nobody'"),
                  ("connections[1]", "expected 'component.output -> component.input'")):
        one(problems, *parts)


def test_a_component_step_must_end_on_stop_time(fmus):
    comp = {"v": {"fmu": fmus["msd"], "step": 0.003}}
    one(check_system(system(comp)), "components.v.step", "last step would end after stop_time")
    assert check_system(system(comp, stop_time=0.999)) == []


def test_not_an_fmu_is_refused_by_the_safe_reader(tmp_path):
    fake = tmp_path / "fake.fmu"
    fake.write_bytes(b"not a zip")
    one(check_system(system({"x": {"fmu": str(fake)}})), "components.x.fmu:")


def test_a_system_file_given_to_the_scenario_loader_says_what_it_is(fmus):
    from cosim.scenario import load_scenario

    with pytest.raises(ScenarioError, match="system file"):
        load_scenario(system({"a": {"fmu": fmus["msd"]}}))
