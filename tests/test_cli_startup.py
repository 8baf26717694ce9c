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


#: what running an SSP package or a system needs none of: the scenario model (pydantic, YAML), the controllers'
#: designs (scipy) and the block factory (every controller)
NOT_FOR_SSP = ("scipy", "pydantic", "yaml", "osqp", "cosim.scenario", "cosim.schema", "cosim.blocks",
               "controllers.lqr", "controllers.mpc", "pandas", "matplotlib", "dask", "torch")


def test_the_ssp_and_system_engines_import_no_scenario_model_nor_scipy():
    """The modules a ``run-ssp`` in the master (compiled loop included) and a system run go through import
    neither pydantic nor scipy (they cost most of a one-off run's start-up: benchmarks/startup.py); the block
    factory is what imports them, when a scenario is run."""
    code = ("import json, sys\nimport cosim.interop.engines, cosim.interop.ssp_run, cosim.master, cosim.native_loop\n"
            "import cosim.engine_blocks, cosim.interop.cli\n"
            f"print(json.dumps([m for m in {list(NOT_FOR_SSP)!r} if m in sys.modules]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == []
    # and the engine's blocks are still cosim.blocks' own (one class, re-exported)
    import cosim.blocks
    import cosim.engine_blocks

    assert cosim.blocks.FMUBlock is cosim.engine_blocks.FMUBlock
    assert cosim.blocks.OneStepDelay is cosim.engine_blocks.OneStepDelay


def test_a_controller_module_imports_no_scipy_until_it_designs():
    """Importing the LQR/MPC controllers and the linearisation costs no scipy; designing a controller does."""
    code = ("import json, sys\nimport controllers.lqr, controllers.mpc, cosim.linearize\n"
            "before = 'scipy' in sys.modules\n"
            "controllers.lqr.discretize([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 0.01)\n"
            "print(json.dumps([before, 'scipy.linalg' in sys.modules]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == [False, True]
