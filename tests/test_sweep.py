"""Sweeps on Dask: same table on 2 workers as one by one, failures recorded, resume, studies."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

pd = pytest.importorskip("pandas", reason="the sweeps need the studies extra: pip install \"quadcosim[studies]\"")

from cosim.studies.common import JOURNAL, METADATA, RESULTS_CSV, RESULTS_PARQUET  # noqa: E402
from cosim.studies.journal import Journal  # noqa: E402
from cosim.studies.run import run_point, run_sweep  # noqa: E402
from cosim.studies.spec import load_sweep  # noqa: E402
from cosim.studies.table import read_table  # noqa: E402
from fmikit.errors import ScenarioError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "scenarios" / "sweeps"

BASE = {
    "name": "sweep_base",
    "duration": 2.0,
    "communication_step": 0.001,
    "controller": {"type": "pd", "sample_period": 0.001},
    "setpoint": {"x": 0.0, "y": 0.0},
    "initial_state": {"phi": 1.0},
    "metrics": {"wanted": ["recovery_time", "peak_abs_phi", "control_effort", "final_state"]},
}

#: 12 points: 3 initial angles x a normal / an exploding attitude gain x a valid / an invalid mass
SMALL = {
    "name": "small",
    "base": "base.yaml",
    "vary": {
        "initial_state.phi": {"values": [0.5, 1.0, 3.0]},
        "controller.gains.kp_phi": {"values": [0.04, 1.0e4]},
        "plant.params.m": {"values": [0.18, -0.1]},
    },
    "success": {"recovery_time": {"max": 1.9}},
}


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweepdef")
    (d / "base.yaml").write_text(yaml.safe_dump(BASE))
    (d / "small.yaml").write_text(yaml.safe_dump(SMALL))
    return load_sweep(d / "small.yaml")


@pytest.fixture(scope="module")
def one_by_one(small_sweep, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return run_sweep(small_sweep, out, workers=0, progress=False), out


@pytest.fixture(scope="module")
def on_dask(small_sweep, tmp_path_factory):
    out = tmp_path_factory.mktemp("dask")
    return run_sweep(small_sweep, out, workers=2, progress=False), out


def test_two_dask_workers_give_the_table_of_the_points_run_one_by_one(one_by_one, on_dask, small_sweep):
    serial, _ = one_by_one
    dask_df, out = on_dask
    assert len(dask_df) == 12
    assert list(dask_df["point_id"]) == list(range(12))
    pd.testing.assert_frame_equal(dask_df, serial, check_exact=True)
    # the points really ran on two worker processes (pids are kept in the journal only)
    pids = {r["pid"] for r in Journal(out / JOURNAL).load().values()}
    assert len(pids) == 2
    # files: CSV and Parquet hold the same table; metadata says complete
    pd.testing.assert_frame_equal(read_table(out), dask_df, check_exact=True, check_dtype=False)
    csv = pd.read_csv(out / RESULTS_CSV, keep_default_na=False, na_values=[""])
    assert list(csv.columns) == list(dask_df.columns)
    assert np.allclose(csv["recovery_time"].to_numpy(float), dask_df["recovery_time"].to_numpy(float),
                       equal_nan=True, rtol=1e-15)
    meta = json.loads((out / METADATA).read_text())
    assert meta["complete"] and meta["points"] == 12 and meta["ok"] == 3 and meta["failed"] == 9


def test_scheduler_address_submits_to_an_existing_cluster(one_by_one, small_sweep, tmp_path):
    import logging
    import sys

    from distributed import Client, LocalCluster

    serial, _ = one_by_one
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        df = run_sweep(small_sweep, tmp_path, scheduler=cluster.scheduler_address, progress=False)
        # the sweep closed only its own client: the cluster still runs
        assert len(cluster.scheduler.workers) == 2

        def fmu_dirs():
            """pythonfmu adds its extraction folder to sys.path at every instantiation."""
            import sys
            from pathlib import Path

            from fmikit.archive import extraction_root

            root = str(extraction_root())
            return [p for p in sys.path if p.endswith("resources") and str(Path(p).parent.parent) == root
                    and Path(p).parent.name.startswith("fmu_")]

        inherited = set(sys.path)  # spawned workers start with this process's sys.path
        with Client(cluster.scheduler_address) as client:
            per_worker = {w: [p for p in dirs if p not in inherited] for w, dirs in client.run(fmu_dirs).items()}
        # 6 points ran the FMU (3 ok, 3 diverged): each worker instantiated it at most once
        assert all(len(d) <= 1 for d in per_worker.values()), per_worker
        assert sum(len(d) for d in per_worker.values()) >= 1
    pd.testing.assert_frame_equal(df, serial, check_exact=True)
    assert json.loads((tmp_path / METADATA).read_text())["backend"].startswith("tcp://")


def test_the_table_holds_the_metrics_of_each_run(one_by_one, small_sweep):
    """A row equals running that scenario directly through the master and the metrics module."""
    from cosim.master import run_scenario
    from cosim.metrics import compute_metrics
    from cosim.scenario import load_scenario

    df, _ = one_by_one
    row = df[(df["initial_state.phi"] == 1.0) & (df["controller.gains.kp_phi"] == 0.04)
             & (df["plant.params.m"] == 0.18)].iloc[0]
    sc = load_scenario(BASE)
    m = compute_metrics(run_scenario(sc), sc)
    assert row["status"] == "ok" and row["error"] == ""
    assert row["recovery_time"] == m["recovery_time"]
    assert row["peak_abs_phi"] == m["peak_abs_phi"] == pytest.approx(1.0)
    assert row["final_state.x"] == m["final_state"]["x"]
    assert bool(row["success"]) is True
    # the ok rows differ from each other (not a constant or a stub)
    ok = df[df["status"] == "ok"]
    assert len(ok) == 3 and ok["control_effort.u1_dev_hover_sq_integral"].nunique() == 3


def test_invalid_values_and_diverging_runs_are_failed_rows_with_their_error(one_by_one):
    df, _ = one_by_one
    invalid = df[df["plant.params.m"] == -0.1]
    assert len(invalid) == 6
    assert set(invalid["status"]) == {"failed"}
    assert set(invalid["error_type"]) == {"ScenarioError"}
    assert all("plant.params.m" in e and "-0.1" in e for e in invalid["error"])
    diverged = df[(df["plant.params.m"] == 0.18) & (df["controller.gains.kp_phi"] == 1.0e4)]
    assert len(diverged) == 3
    assert set(diverged["status"]) == {"failed"}
    assert set(diverged["error_type"]) == {"SimulationError"}
    # the state blows up within 0.3 s; the FMU refuses the step (fmi2Discard) and says when
    assert all("fmi2DoStep returned DISCARD at t = 0.2" in e for e in diverged["error"]), list(diverged["error"])
    assert diverged["recovery_time"].isna().all()
    assert not df.loc[df["status"] == "failed", "success"].any()


def test_an_interrupted_sweep_resumes_and_skips_the_points_done(small_sweep, one_by_one, tmp_path):
    serial, _ = one_by_one
    calls = []

    def interrupted_after_5(base, values, fmu_path, base_dir):
        if len(calls) == 5:
            raise KeyboardInterrupt
        calls.append(dict(values))
        return run_point(base, values, fmu_path, base_dir)

    with pytest.raises(KeyboardInterrupt):
        run_sweep(small_sweep, tmp_path, workers=0, progress=False, run_fn=interrupted_after_5)
    assert not (tmp_path / RESULTS_CSV).exists()
    assert json.loads((tmp_path / METADATA).read_text())["complete"] is False
    lines = (tmp_path / JOURNAL).read_bytes().splitlines()
    assert len(lines) == 5
    # a record cut in the middle by a crash is ignored, not taken as done
    with open(tmp_path / JOURNAL, "ab") as f:
        f.write(lines[0][: len(lines[0]) // 2])
    assert len(Journal(tmp_path / JOURNAL).load()) == 5

    resumed = []

    def counting(base, values, fmu_path, base_dir):
        resumed.append(dict(values))
        return run_point(base, values, fmu_path, base_dir)

    df = run_sweep(small_sweep, tmp_path, workers=0, progress=False, run_fn=counting)
    assert len(resumed) == 7
    assert not any(v in calls for v in resumed)
    pd.testing.assert_frame_equal(df, serial, check_exact=True)
    # a complete sweep run again does nothing
    again = []
    run_sweep(small_sweep, tmp_path, workers=0, progress=False, run_fn=lambda *a: again.append(a))
    assert again == []


def test_sweep_files_are_validated_with_key_paths_and_every_problem(tmp_path):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(BASE))
    bad = {
        "name": "bad", "base": "base.yaml", "colour": "red", "samples": 0,
        "vary": {
            "initial_state.phii": {"values": [1.0]},
            "controller.gains.kp_x": {"linspace": [0.0, 1.0]},
            "plant.params.J": {"uniform": [0.5, 1.0], "relative": True},
        },
    }
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(ScenarioError) as e:
        load_sweep(tmp_path / "bad.yaml")
    err = e.value
    assert err.source == str(tmp_path / "bad.yaml")
    text = "\n".join(err.problems)
    assert len(err.problems) == 5, text
    assert "vary.initial_state.phii: unknown key (allowed: x, y, phi, vx, vy, omega)" in text
    assert "vary.controller.gains.kp_x.linspace" in text
    assert "samples: expected an integer >= 1, got 0" in text
    assert "colour: unknown key" in text
    assert "seed: required" in text  # random fields must be reproducible
    assert isinstance(err, ValueError)


def test_random_samples_are_reproducible_and_relative(tmp_path):
    spec = {"name": "mc", "base": dict(BASE), "samples": 20, "seed": 3,
            "vary": {"plant.params.m": {"uniform": [0.7, 1.3], "relative": True},
                     "initial_state.phi": {"values": [0.5, 1.0]}}}
    a, b = load_sweep(spec).points(), load_sweep(spec).points()
    assert [p.values for p in a] == [p.values for p in b] and [p.hash for p in a] == [p.hash for p in b]
    m = np.array([p.values["plant.params.m"] for p in a])
    assert len(a) == 40 and np.all((m >= 0.7 * 0.18) & (m <= 1.3 * 0.18)) and len(set(m)) == 40
    other = load_sweep({**spec, "seed": 4}).points()
    assert [p.values for p in other] != [p.values for p in a]


def _roa_subset(tmp_path, phis, omegas, study="region_of_attraction"):
    """A built-in region-of-attraction study, restricted to a few points."""
    spec = yaml.safe_load((SWEEPS / f"{study}.yaml").read_text())
    spec["base"] = str((SWEEPS / spec["base"]).resolve())
    spec["vary"] = {"initial_state.phi": {"values": phis}, "initial_state.omega": {"values": omegas}}
    return load_sweep(spec)


def test_region_of_attraction_classifies_known_cases(tmp_path):
    sweep = _roa_subset(tmp_path, [1.0, 3.0], [0.0, 150.0])
    df = run_sweep(sweep, tmp_path, workers=0, progress=False).set_index(["initial_state.phi",
                                                                          "initial_state.omega"])
    assert (df["status"] == "ok").all()
    # phi0 = 1 (the paper's stability check) recovers, as does a 3 rad tilt at rest
    assert df.loc[(1.0, 0.0), "success"] and df.loc[(3.0, 0.0), "success"]
    assert 0.5 < df.loc[(1.0, 0.0), "recovery_time"] < 3.0
    # a 150 rad/s initial rate flips the vehicle a full turn; the PD (no angle wrapping) then
    # holds phi = 2 pi with the x offset 2 pi / kp_x: not recovered
    for phi0 in (1.0, 3.0):
        row = df.loc[(phi0, 150.0)]
        assert not row["success"] and math.isnan(row["recovery_time"])
        assert row["final_state.phi"] == pytest.approx(2 * math.pi, abs=1e-6)
        assert row["final_state.x"] == pytest.approx(2 * math.pi / 2.5, abs=1e-6)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["recovered"] == 2 and summary["not_recovered"] == 2
    assert (tmp_path / "region_of_attraction.png").stat().st_size > 5000


def test_region_of_attraction_with_motor_limits_shows_divergence(tmp_path):
    sweep = _roa_subset(tmp_path, [1.0, 3.0], [0.0], study="region_of_attraction_motor_limits")
    df = run_sweep(sweep, tmp_path, workers=0, progress=False).set_index("initial_state.phi")
    assert (df["status"] == "ok").all()
    assert df.loc[1.0, "success"] and abs(df.loc[1.0, "final_state.y"]) < 0.02
    # 3 rad with F1, F2 <= 1.8 N: the saturated moment cannot right the vehicle; it tumbles and falls
    fell = df.loc[3.0]
    assert not fell["success"] and math.isnan(fell["recovery_time"])
    assert fell["final_state.y"] < -100.0 and abs(fell["final_state.phi"]) > 10.0


def test_cli_sweep_runs_a_builtin_study_file(tmp_path, capsys):
    from quadcosim.cli import main

    spec = yaml.safe_load((SWEEPS / "gain_tuning.yaml").read_text())
    spec["base"] = str((SWEEPS / spec["base"]).resolve())
    spec["set"]["duration"] = 4.0
    spec["vary"] = {"controller.gains.kp_x": {"values": [2.5, 4.5]}, "controller.gains.kd_x": {"values": [0.56]},
                    "controller.gains.kp_y": {"values": [7.0]}, "controller.gains.kd_y": {"values": [1.42, 2.8]}}
    f = tmp_path / "gains.yaml"
    f.write_text(yaml.safe_dump(spec))
    assert main(["sweep", str(f), "--workers", "0", "--quiet", "--out", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    df = pd.read_parquet(out / RESULTS_PARQUET)
    assert len(df) == 4 and (df["status"] == "ok").all()
    assert {"x.overshoot", "y.overshoot", "x.settling_time_2pct", "y.settling_time_2pct"} <= set(df.columns)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["marked"]["controller.gains.kp_x"] == 2.5 and summary["marked"]["controller.gains.kd_y"] == 1.42
    assert 1 <= len(summary["front"]) <= 4
    # a bad sweep file: exit status 2 and the problem with its key path on stderr
    spec["vary"]["controller.gains.kp_z"] = {"values": [1.0]}
    f.write_text(yaml.safe_dump(spec))
    assert main(["sweep", str(f), "--workers", "0", "--quiet", "--out", str(tmp_path / "out2")]) == 2
    assert "vary.controller.gains.kp_z" in capsys.readouterr().err
    assert not (tmp_path / "out2").exists()


def test_batches_are_sized_by_the_cost_of_a_run_and_shrink_towards_the_end():
    from cosim.studies.run import MAX_BATCH, TASK_SECONDS, batch_size

    assert batch_size(100_000, 2, None) == 1  # the cost not known yet: one point
    assert batch_size(100_000, 2, 0.003) == int(TASK_SECONDS / 0.003)  # ~TASK_SECONDS of runs per task
    assert batch_size(100_000, 2, 2.0) == 1  # runs longer than a task: one each
    assert batch_size(100_000, 2, 1e-7) == MAX_BATCH
    assert batch_size(40, 2, 0.003) == 10  # the tail: a quarter (1/(2 workers)) of the points left
    assert batch_size(1, 64, 0.003) == 1 and batch_size(3, 1, 1e-6) == 2
    # cut all the way: every point once, in order, the sizes never growing once the tail rule binds
    for n_workers, cost in ((1, 0.003), (2, 0.003), (8, 0.05), (2, 1.0)):
        left, sizes = 5000, []
        while left:
            sizes.append(batch_size(left, n_workers, cost))
            left -= sizes[-1]
        assert sum(sizes) == 5000 and sizes[-1] == 1
        assert sizes == sorted(sizes, reverse=True)


def _periodic_callbacks(dask_worker):
    return {name: pc.callback_time for name, pc in dask_worker.periodic_callbacks.items()}


def test_embedded_workers_wake_their_event_loop_at_most_once_a_second():
    """By default a worker's event loop wakes every 10 ms (profiler), 20 ms (tick) and 100 ms (memory
    monitor), each time taking the GIL from the co-simulation running in the task thread."""
    import logging

    from distributed import Client, LocalCluster

    from cosim.studies.cluster import local_cluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as plain, Client(plain) as client:
        (default,) = client.run(_periodic_callbacks).values()
    assert default["profile"] == 10 and default["tick"] == 20 and default["memory_monitor"] == 100
    with local_cluster(2) as cluster, Client(cluster) as client:
        quiet = list(client.run(_periodic_callbacks).values())
    assert len(quiet) == 2
    for callbacks in quiet:
        assert "profile" not in callbacks
        assert min(callbacks.values()) >= 1000, callbacks
