"""Bounded work (docs/decisions.md, "Hardening: input the project opens"): hostile or careless scenario and sweep files are refused quickly, with a
message naming the keys, before they cost gigabytes or hours.

Each limit is tested at and beyond its edge; the expected numbers in the messages are worked
out here from the file's own values.
"""

from __future__ import annotations

import math
import time
import tracemalloc

import pytest
import yaml

from cosim.safe_yaml import MAX_YAML_ALIASES, MAX_YAML_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES, read_yaml
from cosim.scenario import check_scenario, load_scenario
from cosim.scenario_checks import MAX_RECORDED_VALUES, MAX_STEPS, MAX_SUBSTEPS, MAX_SUBSTEPS_PER_STEP
from cosim.studies.common import SweepError
from cosim.studies.journal import Journal
from cosim.studies.spec import MAX_POINTS, load_sweep
from fmikit.errors import ScenarioError
from quadcosim.cli import main

GOOD = {"name": "ok", "duration": 1.0, "controller": {"type": "pd"}, "setpoint": {"x": 1.0, "y": 1.0}}

#: the classic "billion laughs": 9 levels of 9 aliases, 9^9 = 387 million strings once expanded
BOMB = "".join(
    f"{chr(97 + i)}: &{chr(97 + i)} [" + ", ".join([f"*{chr(96 + i)}"] * 9 if i else ['"lol"'] * 9) + "]\n"
    for i in range(9)
)


def _problems(path):
    with pytest.raises(ScenarioError) as e:
        read_yaml(path)
    return e.value.problems


# --------------------------------------------------------------------------- YAML
def test_the_alias_bomb_is_refused_at_once_in_little_memory(tmp_path):
    assert len(BOMB) < 700  # the size of the reported file (598 bytes)
    f = tmp_path / "bomb.yaml"
    f.write_text(BOMB, encoding="utf-8")
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    elapsed = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert elapsed < 5.0 and peak < 50e6, (elapsed, peak)
    assert e.value.source == str(f)
    assert e.value.problems == [e.value.problems[0]] and \
        f"more than {MAX_YAML_NODES} values once its aliases are expanded" in e.value.problems[0]
    assert "quadcosim" not in e.value.problems[0] and e.value.problems[0].startswith("line ")


def test_a_few_aliases_still_work(tmp_path):
    f = tmp_path / "anchors.yaml"
    f.write_text("name: a\nduration: 1.0\ncontroller: {type: pd, gains: &g {kp_x: 2.5, kd_x: 1.5}}\n"
                 "setpoint: &s {x: 1.0, y: 2.0}\ndescription: x\n", encoding="utf-8")
    sc = load_scenario(f)
    assert (sc.controller.gains.kp_x, sc.controller.gains.kd_x, sc.setpoint.y) == (2.5, 1.5, 2.0)


def test_alias_count_limit(tmp_path):
    ok, bad = tmp_path / "ok.yaml", tmp_path / "bad.yaml"
    ok.write_text("a: &a 1\nb: [" + ", ".join(["*a"] * MAX_YAML_ALIASES) + "]\n", encoding="utf-8")
    bad.write_text("a: &a 1\nb: [" + ", ".join(["*a"] * (MAX_YAML_ALIASES + 1)) + "]\n", encoding="utf-8")
    assert read_yaml(ok)["b"] == [1] * MAX_YAML_ALIASES
    assert f"more than {MAX_YAML_ALIASES} aliases" in _problems(bad)[0]


def test_recursive_alias_is_refused(tmp_path):
    f = tmp_path / "rec.yaml"
    f.write_text("a: &a [1, *a]\n", encoding="utf-8")
    assert "recursive alias" in _problems(f)[0]


@pytest.mark.parametrize("opener,closer", [("[", "]"), ("{a: ", "}")])
def test_20000_deep_nesting_is_a_message_not_a_recursion_error(tmp_path, opener, closer):
    f = tmp_path / "deep.yaml"
    f.write_text("name: n\nduration: " + opener * 20000 + "1" + closer * 20000 + "\n", encoding="utf-8")
    (p,) = _problems(f)
    assert p.startswith("line 2, column ") and f"nested deeper than {MAX_YAML_DEPTH} levels" in p


def test_nesting_up_to_the_limit_is_read(tmp_path):
    f = tmp_path / "deep.yaml"
    depth = MAX_YAML_DEPTH - 2  # the top-level mapping and the innermost scalar are levels too
    f.write_text("a: " + "[" * depth + "1" + "]" * depth + "\n", encoding="utf-8")
    node, levels = read_yaml(f)["a"], 0
    while isinstance(node, list):
        node, levels = node[0], levels + 1
    assert (levels, node) == (depth, 1)
    f.write_text("a: " + "[" * (depth + 1) + "1" + "]" * (depth + 1) + "\n", encoding="utf-8")
    assert f"nested deeper than {MAX_YAML_DEPTH} levels" in _problems(f)[0]


def test_nesting_through_aliases_is_bounded(tmp_path):
    # each alias adds 20 levels: 4 of them nest 80 deep, which the file text alone does not show
    f = tmp_path / "alias_deep.yaml"
    lines = ["a0: &a0 " + "[" * 20 + "1" + "]" * 20]
    lines += [f"a{i}: &a{i} " + "[" * 19 + f"*a{i - 1}" + "]" * 19 for i in range(1, 4)]
    f.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert "deeper than" in _problems(f)[0] and "aliases are expanded" in _problems(f)[0]


def test_non_utf8_scenario_names_the_line_and_byte(tmp_path):
    f = tmp_path / "latin1.yaml"
    f.write_bytes("name: t\ndescription: café\n".encode("latin-1"))
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    assert e.value.problems == ["line 2: not UTF-8 text (byte 0xe9 at offset 24); save the file as UTF-8"]
    assert str(e.value).startswith(f"{f}: line 2")


def test_large_files_and_dev_zero_are_not_read_whole(tmp_path):
    f = tmp_path / "big.yaml"
    f.write_bytes(b"#" * (MAX_YAML_BYTES + 1))
    assert "larger than 4 MiB" in _problems(f)[0]
    t0 = time.perf_counter()
    assert "larger than 4 MiB" in _problems("/dev/zero")[0]
    assert time.perf_counter() - t0 < 5.0
    f.write_bytes(b"#" * MAX_YAML_BYTES)  # exactly the limit: read (a comment only: empty)
    assert read_yaml(f) is None


def test_a_5000_digit_integer_is_a_message(tmp_path):
    f = tmp_path / "int.yaml"
    f.write_text("name: t\nduration: " + "9" * 5000 + "\n", encoding="utf-8")
    (p,) = _problems(f)
    assert p.startswith("line 2, column 11: invalid YAML: cannot read the value")


def test_duplicate_keys_are_still_refused(tmp_path):
    f = tmp_path / "dup.yaml"
    f.write_text("name: a\nduration: 1.0\nname: b\n", encoding="utf-8")
    assert _problems(f) == ["line 3: duplicate key 'name' (first at line 1)"]


# ------------------------------------------------------------------- run bounds
def test_a_run_of_more_than_max_steps_is_refused_naming_the_keys():
    problems = check_scenario({**GOOD, "duration": 1e7, "communication_step": 1e-12})
    steps = 1e7 / 1e-12
    assert f"duration: 10000000.0 s / communication_step 1e-12 s is {steps:.3g} steps, above the limit of " \
           f"{MAX_STEPS} steps per run" in problems
    # the record: 14 columns (time, 6 states, 5 plant inputs, 2 setpoints) every step
    values = (1e7 / 1e-12 + 1) * 14
    rec = [p for p in problems if p.startswith("output.record_interval:")]
    assert rec and f"{values:.3g} values" in rec[0] and f"{values * 60 / 1e12:.3g} TB" in rec[0]


def test_a_duration_of_1e300_is_refused():
    problems = check_scenario({**GOOD, "duration": 1e300})
    assert any(p.startswith("duration: 1e+300 s / communication_step 0.001 s is 1e+303 steps") for p in problems)
    assert not any("not a multiple" in p for p in problems)


def test_steps_at_the_limit_pass_and_one_more_second_fails():
    at = {**GOOD, "duration": MAX_STEPS * 1e-3, "output": {"record_interval": 1.0}}
    assert check_scenario(at) == []
    assert load_scenario(at).n_steps == MAX_STEPS
    over = check_scenario({**at, "duration": MAX_STEPS * 1e-3 + 1.0})
    assert len(over) == 1 and over[0].startswith("duration: ") and f"limit of {MAX_STEPS} steps" in over[0]


def test_recorded_values_are_bounded_with_the_memory_named():
    # 800 s at 1 ms: 800001 rows of 14 columns = 11200014 values, 672 MB at 60 bytes each
    problems = check_scenario({**GOOD, "duration": 800.0})
    assert problems == [
        "output.record_interval: recording 14 columns every 0.001 s for duration 800.0 s is 1.12e+07 values "
        f"(about 672 MB of memory), above the limit of {MAX_RECORDED_VALUES} values: record less often "
        "(output.record_interval) or fewer signals (output.signals)"]
    # the same run recording two signals (3 columns: 2.4e6 values) or every 10 ms passes
    assert check_scenario({**GOOD, "duration": 800.0, "output": {"signals": ["x", "y"]}}) == []
    assert check_scenario({**GOOD, "duration": 800.0, "output": {"record_interval": 0.01}}) == []


def test_plant_sub_steps_are_bounded():
    per_step = check_scenario({**GOOD, "plant": {"max_substep": 1e-300}})
    assert per_step == [f"plant.max_substep: 1e-300 s needs 1e+297 sub-steps per communication_step 0.001 s, "
                        f"above the limit of {MAX_SUBSTEPS_PER_STEP}"]
    assert check_scenario({**GOOD, "plant": {"max_substep": 5e-324}})[0].startswith(
        "plant.max_substep: 5e-324 s needs inf sub-steps")
    # 1e-9 s: exactly the per-step limit; over 1 s that is 10^9 sub-steps, the per-run limit
    assert check_scenario({**GOOD, "plant": {"max_substep": 1e-9}}) == []
    total = check_scenario({**GOOD, "duration": 2.0, "plant": {"max_substep": 1e-9}})
    assert total == [f"plant.max_substep: 1e-09 s over duration 2.0 s is 2e+09 plant sub-steps, above the limit "
                     f"of {MAX_SUBSTEPS} per run"]
    # the exact linear plant does not sub-step
    assert check_scenario({**GOOD, "duration": 2.0, "plant": {"kind": "linear", "max_substep": 1e-9}}) == []


# ------------------------------------------------------------------------ sweeps
BASE = {"name": "b", "duration": 0.01, "plant": {"kind": "linear"}, "controller": {"type": "pd"},
        "setpoint": {"x": 1.0, "y": 1.0}}


def _sweep_problems(spec, **kw):
    with pytest.raises(ScenarioError) as e:
        load_sweep({"name": "s", "base": BASE, **spec}, **kw)
    return e.value.problems


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    assert time.perf_counter() - t0 < 5.0
    return out


def test_a_10_million_point_grid_is_refused_without_generating_it():
    vary = {"initial_state.phi": {"linspace": [0.0, 1.0, 10000]}, "initial_state.omega": {"linspace": [0, 1, 1000]}}
    (p,) = _timed(lambda: _sweep_problems({"vary": vary}))
    assert p == (f"vary: 10000 (initial_state.phi) x 1000 (initial_state.omega) = 10000000 points, above the "
                 f"limit of {MAX_POINTS} points (raise it with --max-points)")


def test_a_billion_samples_and_a_trillion_linspace_are_refused():
    (p,) = _timed(lambda: _sweep_problems({"vary": {"plant.params.m": {"uniform": [0.1, 0.2]}},
                                            "samples": 10**9, "seed": 1}))
    assert p.startswith("samples: 1000000000 (samples) = 1000000000 points, above the limit")
    (p,) = _timed(lambda: _sweep_problems({"vary": {"initial_state.phi": {"linspace": [0, 1, 10**12]}}}))
    assert p == f"vary.initial_state.phi.linspace: count {10**12} is above the limit of {MAX_POINTS} points " \
                "(--max-points)"
    (p,) = _timed(lambda: _sweep_problems({"vary": {"initial_state.phi": {"range": [0, 1e300, 1e-300]}}}))
    assert p.startswith("vary.initial_state.phi.range: inf values, above the limit")


def test_max_points_is_the_edge_and_can_be_raised():
    vary = {"initial_state.phi": {"values": [0.0, 0.1, 0.2]}, "initial_state.omega": {"linspace": [0, 1, 4]}}
    assert "= 12 points, above the limit of 11 points" in _sweep_problems({"vary": vary}, max_points=11)[0]
    sweep = load_sweep({"name": "s", "base": BASE, "vary": vary}, max_points=12)
    assert sweep.n_points == len(sweep.points()) == 3 * 4


@pytest.mark.parametrize("kind,arg,index", [
    ("range", [0.0, math.nan, 0.1], 1), ("range", [0.0, math.inf, 0.1], 1), ("range", [0.0, 1.0, math.nan], 2),
    ("linspace", [-math.inf, 1.0, 3], 0), ("uniform", [0.0, math.inf], 1), ("normal", [math.nan, 1.0], 0),
    ("values", [0.0, 0.5, math.nan], 2), ("choice", [math.inf], 0),
])
def test_non_finite_field_numbers_name_the_key(kind, arg, index):
    spec = {"vary": {"initial_state.phi": {kind: arg}}}
    if kind in ("uniform", "normal", "choice"):
        spec.update(samples=2, seed=1)
    problems = _sweep_problems(spec)
    assert f"vary.initial_state.phi.{kind}[{index}]: must be a finite number, got {arg[index]!r}" in problems


def test_sweep_check_counts_and_refuses_from_the_command_line(tmp_path, capsys):
    f = tmp_path / "grid.yaml"
    f.write_text(yaml.safe_dump({"name": "g", "base": BASE, "vary": {
        "initial_state.phi": {"linspace": [0.0, 1.0, 400]}, "initial_state.omega": {"linspace": [0.0, 1.0, 300]}}},
        sort_keys=False),
        encoding="utf-8")
    assert main(["sweep", str(f), "--check"]) == 2
    err = capsys.readouterr().err
    assert "120000 points, above the limit of 100000" in err and str(f) in err
    assert main(["sweep", str(f), "--check", "--max-points", "120000"]) == 0
    assert "ok (120000 points over initial_state.phi, initial_state.omega)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:  # argparse's one-line usage error
        main(["sweep", str(f), "--check", "--max-points", "0"])
    assert e.value.code == 2
    assert "--max-points: expected a whole number from 1 to" in capsys.readouterr().err


# ----------------------------------------------------------------------- journal
@pytest.mark.parametrize("line,problem", [
    ('{"point_hash": "abc"}', "line 2: a record without a status (ok or failed), got 'None'"),
    ('[1, 2]', "line 2: expected a record (a JSON object), got a list"),
    ('{"status": "ok"}', "line 2: a record without a point_hash string"),
    ('{"point_hash": "a", "status": "ok", "metrics": [1]}', "line 2: metrics: expected a dict, got a list"),
])
def test_journal_records_that_are_not_records_are_refused(tmp_path, line, problem):
    j = tmp_path / "journal.jsonl"
    j.write_text('{"point_hash": "h1", "status": "ok", "metrics": {}}\n' + line + "\n", encoding="utf-8")
    with pytest.raises(SweepError) as e:
        Journal(j).load()
    assert str(e.value).startswith(f"{j}: {problem}; not a journal of quadcosim sweep")


def test_journal_that_is_a_folder_is_refused(tmp_path):
    (tmp_path / "journal.jsonl").mkdir()
    for op in (lambda j: j.load(), lambda j: j.open()):
        with pytest.raises(SweepError, match="is a folder, not a sweep journal"):
            op(Journal(tmp_path / "journal.jsonl"))


def test_journal_still_skips_a_cut_last_line(tmp_path):
    # only the last line can be cut (docs/decisions.md, "Sweeps at scale"): one in the middle is refused (tests/test_studies_journal.py)
    j = tmp_path / "journal.jsonl"
    j.write_bytes(b'{"point_hash": "h1", "status": "ok"}\n{"point_hash": "h2", "status": "failed"}\n'
                  b'{"point_hash": "h3", "sta')
    assert sorted(Journal(j).load()) == ["h1", "h2"]


def test_sweep_workers_are_bounded_by_the_cores(tmp_path, capsys):
    import os

    from cosim.studies.cli import MAX_WORKERS_PER_CORE

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"name": "s", "base": BASE, "vary": {"initial_state.phi": {"values": [0.0]}}}),
                 encoding="utf-8")
    too_many = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1) + 1
    assert main(["sweep", str(f), "--workers", str(too_many), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"--workers: {too_many} is more than {MAX_WORKERS_PER_CORE} per core" in err
    assert not (tmp_path / "o").exists()


def test_journal_line_nested_too_deeply_is_refused(tmp_path):
    j = tmp_path / "journal.jsonl"
    j.write_text("[" * 100000 + "]" * 100000 + "\n", encoding="utf-8")
    with pytest.raises(SweepError, match=r"journal.jsonl: line 1: a value nested too deeply; not a journal"):
        Journal(j).load()
    j.write_text('"a string"\n', encoding="utf-8")
    with pytest.raises(SweepError, match=r"line 1: expected a record \(a JSON object\), got a str"):
        Journal(j).load()
