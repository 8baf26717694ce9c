"""Every numeric option of every command takes its value through fmikit.arguments (whole/real): a bad
number (-1 where counts start at 0 or 1, nan, inf, 1e300 where a whole number is expected, abc) is one line on
stderr naming the option, exit code 2, no traceback, and nothing is run."""

from __future__ import annotations

import argparse
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmikit.arguments import COUNT_MAX, real, whole
from quadcosim.cli import build_parser, main


def _numeric_options():
    """(command, option, action) of every option whose value is a number, from the parser itself."""
    out = []
    for name, sub in build_parser().__dict__["_subparsers"]._group_actions[0].choices.items():
        for action in sub._actions:
            if not action.option_strings or action.type is None:
                continue
            kind = getattr(action.type, "__qualname__", "")
            if action.type in (int, float) or kind.startswith(("whole.", "real.")):
                out.append((name, action.option_strings[-1], action))
    return out


OPTIONS = _numeric_options()


def _kind(action) -> str:
    return "whole" if action.type is int or action.type.__qualname__.startswith("whole.") else "real"


def test_the_numeric_options_are_found():
    found = {(c, o) for c, o, _ in OPTIONS}
    for must in [("train", "--n-envs"), ("train", "--seed"), ("evaluate", "--seed"), ("evaluate", "--episodes"),
                 ("animate", "--fps"), ("animate", "--speed"), ("sweep", "--workers"),
                 ("benchmark-controllers", "--episodes"), ("run-ssp", "--step"), ("run-ssp", "--stop")]:
        assert must in found


@pytest.mark.parametrize("command,option,action", OPTIONS, ids=[f"{c} {o}" for c, o, _ in OPTIONS])
def test_every_numeric_option_is_checked(command, option, action):
    # a bare int/float would let nan, inf and out-of-range values through to a traceback or an endless run
    # (a fixed list of choices, like build-fmu --fmi 2|3, is argparse's own check)
    assert action.type not in (int, float) or action.choices is not None, f"{command} {option}: use fmikit.arguments.whole/real"


def _bad_values(action):
    bad = ["nan", "inf", "-inf", "abc", "", "1e400"]
    if _kind(action) == "whole":
        bad += ["-1", "1.5", "1e300", str(2**200)]
    return bad


CASES = [(c, o, a, v) for c, o, a in OPTIONS for v in _bad_values(a)]


@pytest.mark.parametrize("command,option,action,value", CASES, ids=[f"{c} {o} {v!r}" for c, o, _, v in CASES])
def test_a_bad_number_is_one_line_and_exit_2(command, option, action, value, capsys):
    if isinstance(action.nargs, int):  # e.g. animate --view XMIN XMAX YMIN YMAX
        if value.startswith("-") and not value[1:2].isdigit():
            pytest.skip("argparse reads a separate '-inf' as an option")
        argv = [command, option, *(["1"] * (action.nargs - 1)), value]
    else:
        argv = [command, f"{option}={value}"]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"quadcosim {command}: error: argument {option}") and value in err, err


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=12) | st.integers(-10**20, 10**20).map(str) | st.floats(allow_nan=True).map(repr))
def test_whole_takes_exactly_the_whole_numbers_in_range(text):
    parse = whole(1, 1000)
    try:
        n = int(text, 10)
    except ValueError:
        n = None
    if n is not None and 1 <= n <= 1000:
        assert parse(text) == n
    else:
        with pytest.raises(argparse.ArgumentTypeError, match="from 1 to 1000"):
            parse(text)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=12) | st.floats(allow_nan=True, allow_infinity=True).map(repr))
def test_real_takes_exactly_the_finite_numbers_in_range(text):
    parse = real(0.0, 10.0, above=True)
    try:
        v = float(text)
    except ValueError:
        v = None
    if v is not None and math.isfinite(v) and 0.0 < v <= 10.0:
        assert parse(text) == v
    else:
        with pytest.raises(argparse.ArgumentTypeError, match=r"> 0 and <= 10"):
            parse(text)


def test_defaults_pass_their_own_check():
    for command, option, action in OPTIONS:
        d = action.default
        if d is None or action.choices is not None:
            continue
        for v in (d if isinstance(d, (list, tuple)) else [d]):
            assert action.type(str(v)) == v, (command, option)
    assert whole()(str(COUNT_MAX)) == COUNT_MAX
