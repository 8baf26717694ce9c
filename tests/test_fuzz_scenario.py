"""Fuzzing scenario and sweep files (docs/decisions.md, "Hardening: input the project opens"): every generated file either validates or gives a
ScenarioError whose problems each name a key path (or the YAML line) in one line - never
another exception, never a hang.

The files are the project's own scenarios, mutated: wrong types, NaN/inf, huge and tiny
numbers, deep nesting, unknown keys, deleted keys, anchors and aliases, non-UTF-8 bytes,
truncation, empty files. Hypothesis runs derandomized (the same files on every run).
"""

from __future__ import annotations

import atexit
import math
import re
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.scenario import Scenario, load_scenario
from cosim.studies.spec import Sweep, load_sweep
from fmikit.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
SCENARIO_FILES = sorted((ROOT / "scenarios").glob("*.yaml")) + sorted((ROOT / "scenarios" / "paper").glob("*.yaml"))
BASES = [yaml.safe_load(p.read_text(encoding="utf-8")) for p in SCENARIO_FILES]
SETTINGS = dict(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: a problem starts with a key path (``a.b[2].c``, ``(top level)``), or names the YAML position
#: or the file itself; then ": " and the message, all on one line
_QUOTED = r"""(?:'[^']*'|"[^"]*"|-?[\d.e+-]+|True|False|None)"""
_KEY = rf"(?:[A-Za-z_][\w]*|\[\d+\]|{_QUOTED})(?:\.(?:[A-Za-z_][\w]*|\d+|{_QUOTED})|\[\d+\])*"
PROBLEM = re.compile(rf"^(?:\(top level\)|\(top\)|{_KEY}|line \d+(?:, column \d+)?|character \d+|"
                     r"the file|cannot read the file|invalid YAML)[:\s]")

WORK = Path(tempfile.mkdtemp(prefix="quadcosim-fuzz-"))  # one file per test, rewritten for each example
atexit.register(shutil.rmtree, WORK, ignore_errors=True)


def _paths(node, prefix=()):
    """Every key path of a nested mapping/list (the places a mutation may hit)."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


def _nested(depth):
    v = 1.0
    for _ in range(depth):
        v = [v]
    return v


WEIRD = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -1.0, 0, 10**30, True, None,
                     "", "x" * 300, "1.0", [], {}, [1.0, 2.0], {"type": "pd"}, {"unknown": 1}, "../../etc/passwd",
                     "/dev/zero", 2**63, -(2**63), 1e-300, 1e300]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.text(max_size=12),
    st.integers(min_value=0, max_value=120).map(_nested),
    st.lists(st.floats(), max_size=4),
    st.dictionaries(st.text(max_size=6), st.floats(), max_size=3),
)


def _set(root, path, value):
    if not path:
        return value
    node = root
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return root


def _delete(root, path):
    if path:
        node = root
        for k in path[:-1]:
            node = node[k]
        del node[path[-1]]
    return root


@st.composite
def mutated_mapping(draw, bases=BASES):
    import copy

    data = copy.deepcopy(draw(st.sampled_from(bases)))
    for _ in range(draw(st.sampled_from([0, 1, 1, 2, 3]))):  # 0: the valid file itself
        paths = list(_paths(data))
        path = draw(st.sampled_from(paths))
        action = draw(st.sampled_from(["set", "set", "set", "delete", "unknown_key"]))
        if action == "set":
            data = _set(data, path, draw(WEIRD))
        elif action == "delete":
            data = _delete(data, path)
        else:
            parent = path if isinstance(_get(data, path), dict) else ()
            node = _get(data, parent)
            if isinstance(node, dict):
                node[draw(st.sampled_from(["bogus", "Name", "durationn", "type", "signal", "x"]))] = draw(WEIRD)
        if not isinstance(data, dict):
            break
    return data


def _get(root, path):
    for k in path:
        root = root[k]
    return root


ALIAS_DOCS = [
    "a: &a [1, 2]\nb: *a\n",
    "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
    "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
    "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n",
    "a: &a [*a]\n",
    "base: &g {kp_x: 1.0}\ncontroller: {type: pd, gains: *g}\nname: n\nduration: 1.0\nsetpoint: {x: 1.0, y: 1.0}\n",
    "name: &n n\nduration: 1.0\ncontroller: {type: pd}\nsetpoint: {<<: *n}\n",
    "x: *undefined\n",
]


@st.composite
def scenario_bytes(draw):
    """A scenario file's bytes: a mutated mapping dumped as YAML, then maybe mangled as bytes."""
    kind = draw(st.sampled_from(["mapping"] * 6 + ["bytes", "alias", "empty", "deep", "text"]))
    if kind == "empty":
        return draw(st.sampled_from([b"", b"\n", b"---\n", b"~\n", b"[]\n", b"42\n", b"- a\n"]))
    if kind == "deep":
        n = draw(st.integers(40, 30000))
        opener, closer = draw(st.sampled_from([("[", "]"), ("{a: ", "}")]))
        return (b"name: n\nduration: " + (opener * n).encode() + b"1" + (closer * n).encode() + b"\n")
    if kind == "alias":
        return draw(st.sampled_from(ALIAS_DOCS)).encode()
    if kind == "text":
        return draw(st.text(max_size=200)).encode("utf-8", "surrogatepass")
    data = draw(mutated_mapping())
    text = yaml.safe_dump(data, allow_unicode=True, sort_keys=False).encode("utf-8")
    if kind == "bytes":
        pos = draw(st.integers(0, len(text)))
        junk = draw(st.sampled_from([b"\xe9", b"\xff\xfe", b"\x00", b"\x80abc", b"&a ", b"*a", b": :", b"\t",
                                     b"\xc3", b"!!python/object:os.system ", b"!!binary ", b"\r\n"]))
        text = text[:pos] + junk + text[pos + draw(st.integers(0, 3)):]
        if draw(st.booleans()):
            text = text[: draw(st.integers(0, len(text)))]
    return text


def _assert_outcome(loader, path, tally=None):
    """Load ``path``: a valid result, or "error" after checking every problem names where it is.
    ``tally`` ({"ok": n, "error": n}) counts the two outcomes."""
    tally = {"ok": 0, "error": 0} if tally is None else tally
    try:
        result = loader(path)
        tally["ok"] += 1
    except ScenarioError as e:
        tally["error"] += 1
        assert e.problems, "a ScenarioError without problems"
        for p in e.problems:
            assert isinstance(p, str) and "\n" not in p, repr(p)
            assert PROBLEM.match(p), f"problem without a key path: {p!r}"
            assert len(p) < 2000, f"problem too long ({len(p)} chars)"
        return "error"
    return result


def _reaches_both_outcomes(tally, minimum):
    """A fuzzer must make both valid and invalid files (one that only makes broken files tests little)."""
    assert tally["ok"] >= minimum and tally["error"] >= minimum, tally


def test_generated_scenario_files_validate_or_name_a_key_path():
    tally = {"ok": 0, "error": 0}  # this test's own: it passes alone, in any order, on any worker

    @settings(max_examples=2000, **SETTINGS)
    @given(scenario_bytes())
    def fuzz(content):
        path = WORK / "scenario.yaml"
        path.write_bytes(content)
        outcome = _assert_outcome(load_scenario, path, tally)
        assert outcome == "error" or isinstance(outcome, Scenario)

    fuzz()
    _reaches_both_outcomes(tally, 100)


SWEEP_BASE = {"name": "b", "duration": 0.01, "plant": {"kind": "linear"}, "controller": {"type": "pd"},
              "setpoint": {"x": 1.0, "y": 1.0}}
NUM = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**13), 10**13),
                st.sampled_from([math.nan, math.inf, 10**12, 0, -1, "a", None, [], True]))
FIELD_PATHS = st.sampled_from(["initial_state.phi", "initial_state.omega", "plant.params.m",
                               "controller.gains.kp_x", "duration", "disturbances[0].value", "no.such", "bad path",
                               "setpoint.x", "controller.type"])


@st.composite
def field_spec(draw):
    kind = draw(st.sampled_from(["values", "linspace", "range", "uniform", "normal", "choice", "junk"]))
    if kind == "values" or kind == "choice":
        arg = draw(st.lists(NUM, max_size=5))
    elif kind in ("linspace", "range"):
        arg = draw(st.one_of(st.lists(NUM, min_size=3, max_size=3), st.lists(NUM, max_size=4),
                             st.fixed_dictionaries({"start": NUM, "stop": NUM})))
    elif kind in ("uniform", "normal"):
        arg = draw(st.lists(NUM, min_size=2, max_size=2))
    else:
        return draw(WEIRD)
    spec = {kind: arg}
    if draw(st.booleans()):
        spec["relative"] = draw(st.sampled_from([True, False, "yes"]))
    return spec


SMALL = st.floats(-2.0, 2.0)
GOOD_SPEC = st.one_of(
    st.lists(SMALL, min_size=1, max_size=4).map(lambda v: {"values": v}),
    st.tuples(SMALL, SMALL, st.integers(1, 12)).map(lambda a: {"linspace": list(a)}),
    st.tuples(st.floats(0.0, 1.0), st.floats(0.05, 0.5)).map(lambda a: {"range": [a[0], a[0] + 1.0, a[1]]}),
)
GOOD_RANDOM = st.one_of(st.just({"uniform": [0.5, 1.5]}), st.just({"normal": [1.0, 0.1]}),
                        st.just({"choice": [0.9, 1.1]}))


@st.composite
def sane_sweep(draw):
    """A sweep that validates (grids of 1 to 12 values on real fields, maybe random fields with samples/seed)."""
    vary = {"initial_state.phi": draw(GOOD_SPEC)}
    if draw(st.booleans()):
        vary["controller.gains.kp_x"] = draw(GOOD_SPEC)
    sweep = {"name": "s", "base": SWEEP_BASE, "vary": vary}
    if draw(st.booleans()):
        sweep["vary"]["plant.params.m"] = {**draw(GOOD_RANDOM), "relative": True}
        sweep["samples"], sweep["seed"] = draw(st.integers(1, 4)), draw(st.integers(0, 2**40))
    return sweep


@st.composite
def sweep_bytes(draw):
    if draw(st.booleans()):
        sweep = draw(sane_sweep())
        if draw(st.booleans()):  # one field spec replaced by a generated one (often broken)
            sweep["vary"][draw(FIELD_PATHS)] = draw(field_spec())
        text = yaml.safe_dump(sweep, sort_keys=False).encode()
        return text
    sweep = {"name": draw(st.sampled_from(["s", "", "../x", "a b", 3])), "base": SWEEP_BASE,
             "vary": draw(st.dictionaries(FIELD_PATHS, field_spec(), max_size=3))}
    if draw(st.booleans()):
        sweep["samples"] = draw(st.one_of(st.integers(-2, 10**10), st.sampled_from([1e9, "3", None])))
    if draw(st.booleans()):
        sweep["seed"] = draw(st.one_of(st.integers(-2, 2**70), st.sampled_from([1.5, "s"])))
    if draw(st.booleans()):
        sweep["set"] = draw(st.sampled_from([{"duration": 0.02}, {"duration": math.nan}, [], {"no.such": 1},
                                             {"duration": 1e300}, {"output.signals": ["x"]}]))
    if draw(st.integers(0, 3)) == 0:
        sweep["success"] = draw(st.one_of(WEIRD, st.dictionaries(st.sampled_from(["overshoot", "x", ""]), WEIRD,
                                                                 max_size=2)))
    if draw(st.integers(0, 3)) == 0:
        sweep["plot"] = draw(st.one_of(WEIRD, st.fixed_dictionaries(
            {"kind": st.sampled_from(["region_of_attraction", "robustness", "pareto", "heatmap", [], None])},
            optional={"x": st.one_of(FIELD_PATHS, WEIRD), "y": st.one_of(FIELD_PATHS, WEIRD), "metric": WEIRD,
                      "color": WEIRD})))
    text = yaml.safe_dump(sweep, sort_keys=False).encode()
    if draw(st.integers(0, 9)) == 0:
        text = text.replace(b"base:", b"base: &b", 1) + b"x: [*b, *b]\n" if b"base:" in text else text + b"\xe9"
    return text


def _load_sweep_500(path):
    return load_sweep(path, max_points=500)


def test_generated_sweep_files_validate_or_name_a_key_path():
    tally = {"ok": 0, "error": 0}

    @settings(max_examples=400, **SETTINGS)
    @given(sweep_bytes())
    def fuzz(content):
        path = WORK / "sweep.yaml"
        path.write_bytes(content)
        outcome = _assert_outcome(_load_sweep_500, path, tally)
        if outcome != "error":
            assert isinstance(outcome, Sweep)
            points = outcome.points()
            assert len(points) == outcome.n_points <= 500

    fuzz()
    _reaches_both_outcomes(tally, 20)


@pytest.mark.parametrize("doc", ALIAS_DOCS)
def test_alias_documents_are_bounded(doc):
    path = WORK / "alias.yaml"
    path.write_text(doc, encoding="utf-8")
    outcome = _assert_outcome(load_scenario, path)
    assert outcome == "error" or isinstance(outcome, Scenario)

