"""Third hardening round, data loss: every command's default output is under runs/, and every command that
writes several files into a folder replaces only its own earlier output there (``run``'s rule;
fmikit/out_paths.py: claim_out_folder), refused before any work with one line, the user's files kept."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from fmikit.errors import QuadcosimError
from quadcosim.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


class _Worked(Exception):
    """Raised where a command starts its work: the folder check came first (or was missing)."""


def _stop(*args, **kwargs):
    raise _Worked


def _user_folder(tmp_path, name="mine", files=("README.md", "notes.txt")):
    d = tmp_path / name
    d.mkdir()
    for f in files:
        (d / f).write_text(f"the user's own {f}\n")
    return d


def _unchanged(d, files=("README.md", "notes.txt")):
    return all((d / f).read_text() == f"the user's own {f}\n" for f in files)


def test_every_default_output_is_under_runs():
    """No command writes outside runs/ (or the build folder) without --out: not results/, not the current folder."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    bad = {}
    for name, p in sub.choices.items():
        for a in p._actions:
            if a.dest == "out" and a.default is not None and not str(a.default).startswith("runs/"):
                bad[name] = a.default
    assert not bad, f"defaults outside runs/: {bad}"


def test_benchmark_controllers_refuses_a_users_folder_before_running(tmp_path, monkeypatch):
    from cosim.studies import controllers_benchmark as cb

    monkeypatch.setattr(cb, "episodes", _stop)
    d = _user_folder(tmp_path, "controllers")
    with pytest.raises(QuadcosimError, match=r"not an earlier controller benchmark.*notes\.txt"):
        cb.run_benchmark(d, workers=0, n_episodes=1)
    assert _unchanged(d)
    # an earlier benchmark's folder (results.json) is its own to replace
    earlier = _user_folder(tmp_path, "earlier", ("results.json", "README.md"))
    with pytest.raises(_Worked):
        cb.run_benchmark(earlier, workers=0, n_episodes=1)
    # and an empty or new one
    with pytest.raises(_Worked):
        cb.run_benchmark(tmp_path / "new", workers=0, n_episodes=1)


def test_report_refuses_a_users_folder_and_accepts_its_own_or_a_killed_one(tmp_path, monkeypatch):
    import analysis.report as report

    monkeypatch.setattr(report, "_sections", _stop)
    monkeypatch.setattr(report, "default_fmu", lambda: ROOT / "build" / "PlanarQuadrotor.fmu")
    d = _user_folder(tmp_path, "report", ("REPORT.md", "notes.txt"))
    with pytest.raises(QuadcosimError, match="not an earlier report"):
        report.generate_report(d, fmu_path=ROOT / "pyproject.toml")
    assert _unchanged(d, ("REPORT.md", "notes.txt"))
    killed = _user_folder(tmp_path, "killed", ("fig_open_step_u2.png",))  # a report killed after its figures
    with pytest.raises(_Worked):
        report.generate_report(killed, fmu_path=ROOT / "pyproject.toml")


def test_paper_refuses_a_users_folder(tmp_path, monkeypatch):
    import cosim.cli as cli

    monkeypatch.setattr(cli, "run_one", _stop)
    d = _user_folder(tmp_path, "paper", ("summary.md", "notes.txt"))
    with pytest.raises(QuadcosimError, match="not an earlier paper run"):
        cli.run_paper(d, plot=False, quiet=True)
    assert _unchanged(d, ("summary.md", "notes.txt"))
    with pytest.raises(_Worked):
        cli.run_paper(_user_folder(tmp_path, "old", ("summary.json", "summary.md")), plot=False, quiet=True)


def test_train_and_evaluate_refuse_a_users_folder(tmp_path):
    from rl.evaluate import evaluate
    from rl.train import _output_folders

    d = _user_folder(tmp_path)
    with pytest.raises(QuadcosimError, match="not an earlier training run"):
        _output_folders(d)
    assert not (d / "sb3").exists() and _unchanged(d)
    with pytest.raises(QuadcosimError, match="not an earlier evaluation"):
        evaluate(ROOT / "results" / "ppo" / "policy", episodes=1, out_dir=d, plots=False, comparisons=False)
    assert sorted(p.name for p in d.iterdir()) == ["README.md", "notes.txt"] and _unchanged(d)


def test_the_cli_says_it_in_one_line_exit_2(tmp_path, capsys):
    d = _user_folder(tmp_path)
    assert main(["export-crosscheck", "--out", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "only replaces its own results" in err and "Traceback" not in err
    assert sorted(p.name for p in d.iterdir()) == ["README.md", "notes.txt"] and _unchanged(d)


def test_the_committed_result_folders_are_their_commands_own():
    """scripts/main.sh writes into results/: those folders must pass the rule (or the main job would stop)."""
    from fmikit.out_paths import claim_out_folder

    for folder, what, signature in (("controllers", "controller benchmark", ("results.json",)),
                                    ("report", "report", ("values.json",)), ("paper", "paper run", ("summary.json",)),
                                    ("ppo", "evaluation", ("evaluation.json",)),
                                    ("ppo/robust", "evaluation", ("evaluation.json",))):
        claim_out_folder(ROOT / "results" / folder, what, signature)
    assert json.loads((ROOT / "results" / "controllers" / "results.json").read_text())


def test_a_policy_folder_is_written_only_over_an_earlier_policy(tmp_path):
    from controllers.policy import save_policy

    d = _user_folder(tmp_path)
    with pytest.raises(QuadcosimError, match="not an earlier policy folder"):
        save_policy(d, [], [], "tanh", None, None, {}, {})  # (refused before the arguments are used)
    assert sorted(p.name for p in d.iterdir()) == ["README.md", "notes.txt"] and _unchanged(d)
