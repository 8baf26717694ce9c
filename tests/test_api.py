"""The face package: the documented Python API (``import quadcosim``) and the console entry point."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import quadcosim
from quadcosim.cli import COMMAND_MODULES, build_parser, main

ROOT = Path(__file__).resolve().parent.parent
#: every subcommand of the ``quadcosim`` command, typed here independently of the cli modules
SUBCOMMANDS = {"build-fmu", "codegen", "train", "evaluate", "run", "check", "paper", "sweep", "animate",
               "import-policy", "export-ssp", "run-ssp", "export-crosscheck", "compare", "report",
               "benchmark-controllers", "build-controller-fmu", "export-policy-fmu", "view"}


def test_three_lines_run_a_scenario_and_give_its_metrics(monkeypatch):
    monkeypatch.chdir(ROOT)
    r = quadcosim.run_scenario("scenarios/paper/step_xy.yaml")
    m = quadcosim.compute_metrics(r)
    # accurate-mode x overshoot of step_xy, results/paper/summary.json (21.94 % in summary.md)
    assert m["x"]["overshoot"] == pytest.approx(21.944778334786452, abs=1e-6)
    assert isinstance(r, quadcosim.Result) and r.metadata["complete"]


def test_every_public_name_resolves_to_its_home_module():
    assert set(quadcosim.__all__) >= {
        "load_scenario", "check_scenario", "Scenario", "run_scenario", "Master", "Result", "compute_metrics",
        "PlantParams", "dynamics", "build_fmu", "build_native_fmu", "ENV_ID", "make_env", "__version__"}
    homes = {"load_scenario": "cosim.scenario", "Scenario": "cosim.scenario", "run_scenario": "cosim.master",
             "Master": "cosim.master", "Result": "cosim.result", "compute_metrics": "cosim.metrics",
             "PlantParams": "fmu_plant.core.params", "dynamics": "fmu_plant.dynamics",
             "build_fmu": "fmu_plant.python_build", "build_native_fmu": "fmu_plant.native_build"}
    for name in quadcosim.__all__:
        value = getattr(quadcosim, name)
        assert value is not None, name
        if name in homes:
            assert value is getattr(importlib.import_module(homes[name]), name), name
    assert quadcosim.ENV_ID == "quadcosim/PlanarQuadrotor-v0"
    assert quadcosim.__version__ == "0.1.0"
    assert quadcosim.check_scenario({"name": "bad", "duration": -1.0}) != []
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        quadcosim.nope  # noqa: B018


def _fresh(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True,
                          timeout=120).stdout.strip()


def test_import_is_lazy_and_env_id_registers_the_environment():
    out = _fresh("import sys, quadcosim\n"
                 "print(sorted(m for m in ('cosim', 'rl', 'analysis', 'gymnasium', 'fmpy') if m in sys.modules))\n"
                 "quadcosim.PlantParams\n"
                 "print('rl' in sys.modules, 'gymnasium' in sys.modules)\n"
                 "import gymnasium\n"
                 "print('quadcosim/PlanarQuadrotor-v0' in gymnasium.registry)\n"
                 "print(quadcosim.ENV_ID in gymnasium.registry, 'rl' in sys.modules)")
    assert out.splitlines() == ["[]", "False False", "False", "True True"]


def test_make_env_gives_the_registered_environment():
    env = quadcosim.make_env()
    try:
        assert env.spec.id == "quadcosim/PlanarQuadrotor-v0"
        obs, _ = env.reset(seed=0)
        assert obs.shape == env.observation_space.shape
    finally:
        env.close()


def test_the_command_gathers_every_subcommand_of_the_package_cli_modules():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == SUBCOMMANDS
    assert len(COMMAND_MODULES) == len(set(COMMAND_MODULES))
    for module in COMMAND_MODULES:
        assert callable(importlib.import_module(module).register), module


def test_python_dash_m_quadcosim_is_the_command():
    run = subprocess.run([sys.executable, "-m", "quadcosim", "--version"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.strip() == "quadcosim 0.1.0", run.stdout + run.stderr


def test_user_error_exits_2_with_one_message_and_interrupt_130(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: -1\n", encoding="utf-8")
    assert main(["run", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadcosim run: error:") and "duration" in err and "Traceback" not in err

    import cosim.cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cosim.cli, "_cmd_check", interrupted)
    assert main(["check", str(bad)]) == 130
    assert capsys.readouterr().err.strip() == "quadcosim check: interrupted"
