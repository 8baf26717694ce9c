"""The test tiers of tests/conftest.py (CONTRIBUTING.md, "Testing"): every table entry names a file and a test
that exist (a renamed test would otherwise fall back into the inner loop unnoticed), and ``pytest -m EXPR``
skips importing exactly the files none of whose tests EXPR can select."""

from __future__ import annotations

import re
from pathlib import Path

import conftest
import pytest

TESTS = Path(__file__).resolve().parent


def test_every_file_tier_and_test_tier_names_what_exists():
    for pattern, tier in conftest.FILE_TIERS:
        assert tier in conftest.TIERS, (pattern, tier)
        assert list(TESTS.glob(pattern)), f"FILE_TIERS: no test file {pattern}"
    for pattern, tier in conftest.TEST_TIERS:
        assert tier in conftest.TIERS, (pattern, tier)
        name, test = pattern.split("::")
        path = TESTS / name
        assert path.is_file(), f"TEST_TIERS: no test file {name}"
        defined = re.findall(r"^def (test_\w+)\(", path.read_text(encoding="utf-8"), re.M)
        assert test in defined, f"TEST_TIERS: {name} defines no {test}"
        assert not re.search(r"^pytestmark\b.*\bmark\.(unit|e2e|hardening|slow)\b", path.read_text(encoding="utf-8"),
                             re.M), f"TEST_TIERS: {name}'s pytestmark gives its tests their tier, not {pattern}"
        assert conftest.default_tier(name, f"{test}[x-1]") == tier


@pytest.mark.parametrize("name, text, expr, skipped", [
    ("test_cross_x.py", "def test_a(): pass\n", "unit", True),  # an e2e file
    ("test_cross_x.py", "def test_a(): pass\n", "not slow", False),
    ("test_cross_x.py", "def test_a(): pass\n", "e2e", False),
    ("test_cross_x.py", "@pytest.mark.unit\ndef test_a(): pass\n", "unit", False),  # a unit test in it
    ("test_plain.py", "def test_a(): pass\n", "unit", False),
    ("test_plain.py", "def test_a(): pass\n", "e2e", True),
    ("test_plain.py", "@pytest.mark.e2e\ndef test_a(): pass\n", "e2e", False),
    ("test_plain.py", "@pytest.mark.e2e\ndef test_a(): pass\n", "unit", False),  # its other tests are unit
    ("test_hardening_x.py", "@pytest.mark.html\ndef test_a(): pass\n", "hardening and html", False),
    ("test_hardening_x.py", "@pytest.mark.html\ndef test_a(): pass\n", "hardening and not html", False),
    ("test_hardening_x.py", "def test_a(): pass\n", "hardening and html", True),
    ("test_rl_env.py", "def test_a(): pass\n", "e2e", False),  # TEST_TIERS gives one of its tests e2e
    ("test_plain.py", "def test_a(): pass\n", "unit and (", False),  # pytest reports the bad expression
])
def test_a_file_is_skipped_only_when_no_test_of_it_can_be_selected(tmp_path, name, text, expr, skipped):
    path = tmp_path / name
    path.write_text("import pytest\n\n" + text)
    assert conftest._deselects_whole_file(path, expr) is skipped
