"""cosim.safe_yaml scans in work linear in the text: the possible simple keys of a deeply nested document are not
all looked at on every token (PyYAML's scanner does: quadratic in the nesting), and the tokens and errors are
PyYAML's own. Work is counted (reads of the scanner's saved keys), never timed."""

from __future__ import annotations

import pytest
import yaml
import yaml.scanner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim import safe_yaml
from cosim.safe_yaml import MAX_YAML_DEPTH, _BoundedLoader, read_yaml
from fmikit.errors import ScenarioError


class _Counter:
    reads = 0


def _counting_key_class():
    """A SimpleKey that counts every read of its attributes (what finding stale and nearest keys costs)."""
    base = yaml.scanner.SimpleKey

    class CountingKey(base):
        def __getattribute__(self, name):
            _Counter.reads += 1
            return object.__getattribute__(self, name)

    return CountingKey


def _reads(loader_class, text: str) -> int:
    """Key reads to scan ``text`` to its end (or its first error) with ``loader_class``."""
    _Counter.reads = 0
    loader = loader_class(text)
    try:
        while loader.get_token() is not None:
            pass
    except yaml.YAMLError:
        pass
    finally:
        loader.dispose()
    return _Counter.reads


#: deep shapes: (the text n levels deep, whether PyYAML's own scanner is quadratic on it)
DEEP = {"flow sequences": (lambda n: "[" * n + "]" * n, True),
        "flow mappings": (lambda n: "{a: " * n + "1" + "}" * n, False),  # each key is resolved by its ':'
        "a flow sequence of flow sequences on one line": (lambda n: "[" + "[1, [2, " * n + "]]" * n + "]", True)}


@pytest.mark.parametrize("shape", sorted(DEEP))
def test_scanning_a_deep_document_costs_work_linear_in_its_length(shape, monkeypatch):
    monkeypatch.setattr(yaml.scanner, "SimpleKey", _counting_key_class())
    make, quadratic = DEEP[shape]
    small, large = (_reads(_BoundedLoader, make(n)) for n in (300, 3000))
    # a few reads per token: ten times the text, about ten times the work (PyYAML's scanner reads every key
    # of every open level on every token, up to ~1000 of them while they are within 1024 characters)
    assert small < 20 * len(make(300)), small
    assert large < 20 * len(make(3000)), large
    assert large < 15 * small, (small, large)
    if quadratic:  # the yardstick the bound is for: on a 100-deep text the stock scanner already does 10x more
        assert _reads(yaml.SafeLoader, make(100)) > 10 * _reads(_BoundedLoader, make(100)) > 0


def test_read_yaml_refuses_a_1000_deep_document_after_linear_work(tmp_path, monkeypatch):
    monkeypatch.setattr(yaml.scanner, "SimpleKey", _counting_key_class())
    f = tmp_path / "deep.yaml"
    f.write_text("[" * 1000 + "]" * 1000)
    _Counter.reads = 0
    with pytest.raises(ScenarioError, match=f"nested deeper than {MAX_YAML_DEPTH} levels"):
        read_yaml(f)
    assert _Counter.reads < 20 * 2000, _Counter.reads


def _scan(loader_class, text: str):
    """The tokens of ``text`` (type, start, end) and the error it ends with (problem, where), as a list."""
    loader = loader_class(text)
    out = []
    try:
        while (token := loader.get_token()) is not None:
            out.append((type(token).__name__, token.start_mark.index, token.end_mark.index))
    except yaml.MarkedYAMLError as e:
        out.append(("error", e.context, e.problem, e.problem_mark and e.problem_mark.index,
                    e.context_mark and e.context_mark.index))
    except yaml.YAMLError as e:
        out.append(("error", str(e)))
    finally:
        loader.dispose()
    return out


#: pieces of YAML: flow and block collections, keys, scalars, quotes, anchors, comments, line breaks
PIECES = st.sampled_from(["[", "]", "{", "}", ",", ":", ": ", "- ", "? ", "a", "bb", "1", "'q'", '"d"', " ", "  ",
                          "\n", "\n  ", "\n- ", "&x ", "*x", "!t ", "# c\n", "---\n", "...\n", "x" * 300])


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(PIECES, max_size=60))
def test_the_tokens_and_errors_are_pyyamls(pieces):
    text = "".join(pieces)
    assert _scan(_BoundedLoader, text) == _scan(yaml.SafeLoader, text)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 40), st.integers(0, 40), st.sampled_from(["a", "'long " + "k" * 400 + "'", "[1]"]),
       st.booleans())
def test_deep_documents_with_keys_near_the_1024_character_bound_scan_as_pyyaml(depth, closed, key, newline):
    """Keys that become stale by length (1024 characters) or by a line break inside deep flow collections."""
    text = ("[" + key + ", ") * depth + (": v" if newline else "") + ("\n" if newline else "") + "]" * closed
    assert _scan(_BoundedLoader, text) == _scan(yaml.SafeLoader, text)


def test_the_loader_is_the_linear_one():
    assert issubclass(_BoundedLoader, safe_yaml._LinearSimpleKeys)
