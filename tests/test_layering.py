"""The layering contract (docs/decisions.md, "Layering"): fmikit < fmu_plant < controllers < cosim < (analysis | rl) < quadcosim.

``lint-imports`` checks the ``[tool.importlinter]`` contracts of pyproject.toml: the layers (a
lower package never imports a higher one, not even lazily inside a function; analysis and rl
never import each other) and no import cycles among the modules of a package
(``acyclic_siblings``). The contracts are shown to fail on a copy of the tree with an upward
import or a cycle added. Imports by module-name string (``importlib.import_module("rl...")``),
which no import graph sees, are found by scanning the string constants of the source.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: lowest first; analysis and rl share a layer and are independent of each other
LAYERS = (("fmikit",), ("fmu_plant",), ("controllers",), ("cosim",), ("analysis", "rl"), ("quadcosim",))
PACKAGES = tuple(p for layer in LAYERS for p in layer)
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _lint_imports(cwd: Path, *contracts: str) -> subprocess.CompletedProcess:
    cmd = [str(LINT_IMPORTS), "--no-cache", "--no-logo", *[a for c in contracts for a in ("--contract", c)]]
    env = {**os.environ, "PYTHONPATH": str(cwd)}  # the packages of cwd, not the installed (editable) ones
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _copy_tree(dst: Path) -> Path:
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.fmu", "*.so"))
    shutil.copy2(ROOT / "pyproject.toml", dst / "pyproject.toml")
    return dst


def test_the_contracts_cover_every_package_of_the_tree():
    """A new top-level package cannot sit outside the contracts: each is a root package, in a layer,
    and checked for cycles; the layers in pyproject.toml are the ones this test names."""
    from importlinter.api import read_configuration

    config = read_configuration(str(ROOT / "pyproject.toml"))
    packages = sorted(p.parent.name for p in ROOT.glob("*/__init__.py"))
    assert sorted(config["session_options"]["root_packages"]) == packages == sorted(PACKAGES)
    contracts = {c["id"]: c for c in config["contracts_options"]}
    assert contracts["layers"]["layers"] == [" | ".join(layer) for layer in reversed(LAYERS)]
    assert sorted(contracts["acyclic"]["ancestors"]) == packages


def test_the_tree_keeps_its_import_contracts():
    run = _lint_imports(ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Contracts: 2 kept, 0 broken." in run.stdout, run.stdout


@pytest.mark.parametrize("module, line, importer, imported", [
    ("cosim/metrics.py", "import rl\n", "cosim.metrics", "rl"),
    # lazily, inside a function, from the bottom layer
    ("fmu_plant/dynamics.py", "def _up():\n    from analysis import lti\n", "fmu_plant.dynamics", "analysis.lti"),
    ("analysis/compare.py", "import rl.config\n", "analysis.compare", "rl.config"),  # independent siblings
])
def test_an_upward_import_breaks_the_layers_contract(tmp_path, module, line, importer, imported):
    tree = _copy_tree(tmp_path)
    before = _lint_imports(tree, "layers")
    assert before.returncode == 0 and "KEPT" in before.stdout, before.stdout + before.stderr
    with open(tree / module, "a", encoding="utf-8") as f:
        f.write("\n\n" + line)
    after = _lint_imports(tree, "layers")
    assert after.returncode == 1, after.stdout + after.stderr
    assert "BROKEN" in after.stdout and f"{importer} -> {imported}" in after.stdout, after.stdout


def test_an_import_cycle_breaks_the_acyclic_contract(tmp_path):
    tree = _copy_tree(tmp_path)
    message = "No cycles are allowed in controllers."
    before = _lint_imports(tree, "acyclic")
    assert message not in before.stdout, before.stdout
    src = (tree / "controllers" / "pd.py").read_text(encoding="utf-8")
    assert re.search(r"^from \.base import", src, re.M)  # pd imports base: base importing pd closes a circle
    with open(tree / "controllers" / "base.py", "a", encoding="utf-8") as f:
        f.write("\n\ndef _pd():\n    from . import pd\n")
    after = _lint_imports(tree, "acyclic")
    assert after.returncode == 1 and message in after.stdout, after.stdout + after.stderr


# ------------------------------------------------------------- module names in strings
def _forbidden(pkg: str) -> set[str]:
    """The packages ``pkg`` must not import: the higher layers and the other packages of its own layer."""
    for i, layer in enumerate(LAYERS):
        if pkg in layer:
            return {p for p in layer if p != pkg} | {p for higher in LAYERS[i + 1:] for p in higher}
    raise KeyError(pkg)


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                ids.add(id(first.value))
    return ids


def _is_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _module_name_strings(pkg: str) -> list[str]:
    """``file:line: 'string'`` for every string constant (not a docstring) in ``pkg`` naming a module
    of a package it must not import (``"rl.policy_block"``, ``"analysis.cli:main"``,
    ``import_module("rl")``)."""
    forbidden = _forbidden(pkg)
    hits = []
    for path in sorted((ROOT / pkg).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        skip = _docstrings(tree)
        imported = {id(n.args[0]) for n in ast.walk(tree) if isinstance(n, ast.Call) and n.args
                    and getattr(n.func, "attr", getattr(n.func, "id", "")) in ("import_module", "__import__")}
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Constant) and isinstance(node.value, str)) or id(node) in skip:
                continue
            name = node.value.split(":", 1)[0]
            # a bare package name ("quadcosim" is also the project's name) only as an import's argument
            dotted = "." in name or ":" in node.value or id(node) in imported
            if (dotted and re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*", name)
                    and name.split(".")[0] in forbidden and _is_module(name)):
                hits.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value!r}")
    return hits


def test_the_scan_finds_a_module_name_string(tmp_path, monkeypatch):
    """The scan below can fail: a string naming rl's module in a cosim file is found."""
    tree = _copy_tree(tmp_path)
    (tree / "rl" / "_target.py").write_text("", encoding="utf-8")
    (tree / "cosim" / "_probe.py").write_text('"""Doc: rl.env is only mentioned here."""\n\n'
                                              'import importlib\n\nNAMES = {"policy": "rl._target:Policy", "label": "rl"}\n'
                                              'MOD = importlib.import_module("rl")\n',
                                              encoding="utf-8")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tree)
    hits = _module_name_strings("cosim")
    assert [h for h in hits if h.startswith(os.path.join("cosim", "_probe.py"))] == [
        f"{os.path.join('cosim', '_probe.py')}:5: 'rl._target:Policy'", f"{os.path.join('cosim', '_probe.py')}:6: 'rl'"]


@pytest.mark.parametrize("pkg", PACKAGES[:-1])
def test_no_lower_package_names_a_higher_module_in_a_string(pkg):
    assert _module_name_strings(pkg) == []
