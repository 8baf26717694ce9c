"""Building the command line imports none of the heavy co-simulation modules: every quadcosim command
(and the sweep's worker fork server, started right after) starts without them (sweep overhead: docs/decisions.md, "Start-up and sweep overhead")."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("scipy", "pydantic", "cosim.scenario", "cosim.blocks", "cosim.master", "pandas", "dask", "matplotlib",
         "control", "torch")


def test_building_the_parser_imports_no_heavy_module():
    code = ("import json, sys; import quadcosim.cli as c; c.build_parser(); "
            f"print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == []


def _loaded_after(argv: list[str], watched) -> list[str]:
    """The modules of ``watched`` imported by ``quadcosim <argv>`` (run in a fresh interpreter)."""
    code = ("import json, sys; import quadcosim.cli as c\n"
            f"try:\n    c.main({argv!r})\nexcept SystemExit:\n    pass\n"
            f"print(json.dumps([m for m in {list(watched)!r} if m in sys.modules]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_help_and_version_import_no_command_module_nor_numpy():
    """``quadcosim --help`` / ``--version`` are built from COMMANDS alone (benchmarks/startup.py times them)."""
    from quadcosim.cli import COMMAND_MODULES

    watched = (*HEAVY, "numpy", "gymnasium", "rl", *COMMAND_MODULES)
    for argv in (["--help"], ["--version"], []):
        assert _loaded_after(argv, watched) == [], argv


def test_a_command_imports_only_the_module_that_registers_it():
    """Not every command module: the one registering the command (and what it imports itself), never the RL
    stack or the command modules of other rooms."""
    from quadcosim.cli import COMMAND_MODULES

    watched = (*COMMAND_MODULES, "gymnasium", "rl", "torch")
    loaded = _loaded_after(["run-ssp", "--help"], watched)
    assert "cosim.interop.cli" in loaded and not {"rl", "rl.cli", "gymnasium", "torch", "analysis.cli",
                                                   "cosim.studies.cli", "cosim.viz.cli"} & set(loaded), loaded
    loaded = _loaded_after(["check", "--help"], watched)
    assert "cosim.cli" in loaded and not {"rl", "rl.cli", "gymnasium", "torch", "analysis.cli",
                                          "cosim.interop.cli", "cosim.viz.cli"} & set(loaded), loaded


def test_the_command_table_is_what_the_modules_register():
    """COMMANDS (the top-level --help without imports) lists every command of every module, in order, with the
    help the module gives it: a command added to a module without its line in COMMANDS fails here."""
    import argparse
    import importlib

    from quadcosim.cli import COMMAND_MODULES, COMMANDS, build_parser

    registered = {}
    for module in COMMAND_MODULES:
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module).register(sub)
        registered.update({a.dest: (module, a.help) for a in sub._choices_actions})
    assert registered == COMMANDS and list(registered) == list(COMMANDS)
    full = build_parser()._subparsers._group_actions[0]
    assert list(full.choices) == list(COMMANDS)
    for command in COMMANDS:  # a parser built for one command has that command's real options
        lazy = build_parser(command)._subparsers._group_actions[0]
        assert lazy.choices[command].format_usage().split() == full.choices[command].format_usage().split()
        assert list(lazy.choices) != [] and set(lazy.choices) == set(COMMANDS)
