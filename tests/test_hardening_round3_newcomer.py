"""Third hardening round, the newcomer's path: a sweep file (or an FMUEnv config) given to ``quadcosim run`` is
named as such with the command to use, in one line (not one unknown-key error per key); the README names the
prerequisites (a C compiler, CMake)."""

from __future__ import annotations

from pathlib import Path

from quadcosim.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_run_on_a_sweep_file_says_use_sweep(tmp_path, capsys):
    code = main(["run", str(ROOT / "scenarios" / "sweeps" / "robustness.yaml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "sweep file" in err and "quadcosim sweep" in err, err


def test_run_on_an_fmu_env_config_says_what_it_is(tmp_path, capsys):
    f = tmp_path / "env.yaml"
    f.write_text("fmu: x.fmu\nactions: [{name: u, low: -1, high: 1}]\nobservations: [theta]\n")
    code = main(["run", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "FMUEnv" in err, err


def test_the_readme_names_the_prerequisites():
    text = (ROOT / "README.md").read_text()
    quick = text[text.index("## Quickstart"):][:1500]
    assert "C compiler" in quick and "CMake" in quick
