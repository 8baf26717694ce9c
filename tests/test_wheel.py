"""The newcomer's path (docs/decisions.md, "The newcomer's path"): the built wheel works outside the repository.

The wheel is built from a copy of the working tree (tracked and untracked-but-not-ignored files), installed
with ``--no-deps`` into a fresh virtual environment outside the repo whose only link to the project venv is a
``.pth`` line naming its site-packages (the dependencies, offline and fast; that folder's own ``.pth`` files,
such as the editable install's finder, are not run from there). From an empty folder the documented
commands then run: README's ``paper``, ``report``, ``evaluate`` and two sweeps (the session's runs, shared with
test_committed_results and test_docs), ``export-ssp`` and ``animate``.
Every value checked comes from the command's own output, against literal values of the paper and the
committed results.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.e2e  # a wheel build, a venv and the documented commands in subprocesses


@pytest.fixture(scope="module")
def installed(wheel_install):
    """(python, quadcosim script, environment, base folder) of the fresh venv holding only the built wheel
    (tests/session_builds.py builds it once per session)."""
    w = wheel_install
    assert "project.license" not in w["build_stderr"] and "License classifiers are deprecated" not in w["build_stderr"]
    names = set(zipfile.ZipFile(w["wheel"]).namelist())
    for shipped in ("cosim/data/scenarios/paper/step_xy.yaml", "cosim/data/scenarios/sweeps/gain_tuning.yaml",
                    "cosim/data/scenarios/data/thrust_profile.csv", "cosim/data/policies/ppo/policy.json",
                    "cosim/data/policies/ppo/weights.npz", "cosim/data/ppo/evaluation.json",
                    "fmu_plant/native/planar_quadrotor.c"):
        assert shipped in names, shipped
    # every C source and header the native builders compile at run time (plant, controllers, the master's loop)
    for folder in ("fmu_plant/native", "controllers/native", "cosim/native"):
        for f in sorted((ROOT / folder).glob("*.[ch]")):
            assert f"{folder}/{f.name}" in names, f"{folder}/{f.name} is not in the wheel"
    assert not any(n.startswith(("tests/", "results/", "scenarios/")) for n in names)
    return Path(w["python"]), Path(w["script"]), w["env"], Path(w["base"])


def _without_hash(csv_text: str) -> list[list[str]]:
    import csv
    import io

    rows = list(csv.reader(io.StringIO(csv_text)))
    k = rows[0].index("point_hash")
    return [r[:k] + r[k + 1:] for r in rows]


def _run(installed, cwd, *args, timeout=600):
    py, script, env, _ = installed
    p = subprocess.run([str(script), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, f"quadcosim {' '.join(args)}: exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-3000:]}"
    return p


def test_installed_package_is_the_wheel(installed):
    py, _, env, base = installed
    code = ("import cosim, cosim.resources as r, fmikit.locations as loc; "
            "print(cosim.__file__); print(r.scenario_root()); print(r.policy_dir()); print(loc.default_build_dir())")
    p = subprocess.run([str(py), "-c", code], cwd=base, env=env, capture_output=True, text=True, check=True)
    mod, scenarios, policy, build = p.stdout.split("\n")[:4]
    venv = str(base / "venv")
    assert mod.startswith(venv) and scenarios.startswith(venv) and policy.startswith(venv)
    assert build == str(base / "cache" / "quadcosim" / "build")  # per-user cache, not site-packages
    p = subprocess.run([str(py), "-c", "import fmikit.locations as loc; print(loc.default_build_dir())"],
                       cwd=base, env={**env, "QUADCOSIM_BUILD_DIR": str(base / "mine")}, capture_output=True,
                       text=True, check=True)
    assert p.stdout.strip() == str(base / "mine")
    # benchmark-controllers' random goals: the committed PPO evaluation's, from the wheel's copy
    code = ("import cosim.resources as r; from cosim.studies.controllers_benchmark import episodes; "
            "print(r.result_file()); print(len(episodes()))")
    p = subprocess.run([str(py), "-c", code], cwd=base, env=env, capture_output=True, text=True, check=True)
    path, n = p.stdout.split("\n")[:2]
    assert path.startswith(venv) and int(n) == 100


def test_documented_commands_from_an_empty_folder(installed, regenerated, tmp_path):
    _, _, _, base = installed
    # README's paper, report, evaluate and two sweeps, each run once per session from this wheel in an empty
    # folder (tests/session_builds.py REGENERATED; test_committed_results compares them with results/ byte for byte)
    runs = regenerated()
    paper = Path(runs["paper"]["out"])
    summary = json.loads((paper / "summary.json").read_text())
    rows = {(r["scenario"], r["axis"]): r for r in summary["paper_tables"]}
    # the paper's Table II (linear plant, x): 11.78 % overshoot published, reproduced to 0.01
    row = rows[("table2_x_linear", "x")]
    assert row["published_overshoot"] == 11.78 and abs(row["overshoot"] - 11.78) < 0.01
    assert (paper / "step_xy" / "plot.png").is_file()
    committed = json.loads((ROOT / "results" / "paper" / "summary.json").read_text())
    assert summary["paper_tables"] == committed["paper_tables"]  # same numbers as the committed results
    cache_fmu = base / "cache" / "quadcosim" / "build" / "PlanarQuadrotor.fmu"
    assert cache_fmu.is_file()

    report = Path(runs["report"]["out"])
    text = (report / "REPORT.md").read_text()
    assert "21.94" in text and str(base) not in text and runs["report"]["cwd"] not in text
    values = json.loads((report / "values.json").read_text())
    assert values["values"] == json.loads((ROOT / "results" / "report" / "values.json").read_text())["values"]

    roa = runs["region_of_attraction"]
    committed = (ROOT / "results" / "studies" / "region_of_attraction" / "results.csv").read_text()
    # the same table as the committed one but for point_hash (salted with the FMU's checksum, which changes
    # whenever the FMU's sources do)
    assert _without_hash((Path(roa["out"]) / "results.csv").read_text()) == _without_hash(committed)
    assert "\r" not in roa["stderr"]  # no progress bar when stderr is not a terminal
    assert (Path(runs["robustness"]["out"]) / "robustness.png").is_file()
    limited = Path(runs["region_of_attraction_motor_limits"]["out"]) / "results.csv"
    committed = (ROOT / "results" / "studies" / "region_of_attraction_motor_limits" / "results.csv").read_text()
    assert _without_hash(limited.read_text()) == _without_hash(committed)

    evaluation = runs["evaluation"]
    ev = json.loads((Path(evaluation["out"]) / "evaluation.json").read_text())
    assert ev["episodes"] == 100 and len(ev["random_goal"]["ppo"]["per_episode"]) == 100
    assert ev["policy_sha256"] == json.loads((ROOT / "results" / "ppo" / "evaluation.json").read_text())[
        "policy_sha256"]  # README's results/ppo/policy, from the wheel's copy
    assert "episodes" in evaluation["stderr"] and "\r" not in evaluation["stderr"]  # progress as plain lines
    # the records name the wheel's shipped files and the cache's FMU without absolute paths (recorded_path)
    assert (ev["policy"], ev["fmu"]) == ("results/ppo/policy", "PlanarQuadrotorNative.fmu")
    meta = json.loads((Path(roa["out"]) / "metadata.json").read_text())
    assert (meta["source"], meta["base_scenario"]) == ("scenarios/sweeps/region_of_attraction.yaml",
                                                       "scenarios/paper/recover_phi_1.yaml")
    for record in (Path(evaluation["out"]) / "evaluation.json", Path(roa["out"]) / "metadata.json"):
        assert str(base) not in record.read_text() and "site-packages" not in record.read_text(), record

    _run(installed, tmp_path, "export-ssp", "scenarios/paper/step_xy.yaml", "--out", "step_xy.ssp")
    with zipfile.ZipFile(tmp_path / "step_xy.ssp") as z:
        assert "SystemStructure.ssd" in z.namelist()

    _run(installed, tmp_path, "animate", str(paper / "step_xy"), "--overlay", str(paper / "recover_phi_1"),
         "--out", "flight.gif", "--fps", "5", "--duration", "2", "--size", "160")
    assert (tmp_path / "flight.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    # nothing was written outside the folder, the cache and the venv
    assert not (base / "venv" / "lib" / "build").exists()


def test_a_missing_extra_names_it(tmp_path):
    """Without pandas (the studies extra) a sweep is one message naming the extra, exit 2, no traceback."""
    code = ("import sys; sys.modules['pandas'] = None; from quadcosim.cli import main; "
            f"sys.exit(main(['sweep', {str(ROOT / 'scenarios/sweeps/gain_tuning.yaml')!r}, '--out', 'o']))")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip() == ('quadcosim sweep: error: needs pandas, from the studies extra: '
                                'pip install "quadcosim[studies]"')
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("command, extra", [("sweep", "studies"), ("animate", "studies"), ("train", "rl"),
                                            ("import-policy", "rl"), ("run-ssp", "cosim")])
def test_help_names_the_extra(command, extra):
    p = subprocess.run([sys.executable, "-m", "quadcosim", command, "--help"], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "COLUMNS": "200"})
    assert p.returncode == 0 and f'pip install "quadcosim[{extra}]"' in " ".join(p.stdout.split())
