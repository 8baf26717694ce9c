"""Third hardening round, bounded work: a table file read by many sources is read once and streamed (not
rows of strings per source and per check); ``train --n-envs``, FMUEnv's ``step_size``/``steps_per_action``
and ``animate --fps/--speed`` are bounded with messages instead of growing (or hanging) without bound."""

from __future__ import annotations

import pathlib
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from fmikit.errors import QuadcosimError

ROOT = Path(__file__).resolve().parents[1]


def _csv(path: Path, rows: int, columns: int = 6) -> Path:
    t = np.arange(rows) * 1e-3
    data = np.column_stack([t] + [np.sin(t * (k + 1)) for k in range(columns)])
    header = "time," + ",".join(f"u{k}" for k in range(columns))
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.9g")
    return path


def test_six_sources_on_one_table_read_it_once_with_bounded_memory(tmp_path, monkeypatch):
    from controllers.sources import Table

    path = _csv(tmp_path / "big.csv", 20_000)  # ~1.6 MB
    size = path.stat().st_size
    opened = []
    real_open = pathlib.Path.open
    import builtins

    real_builtin_open = builtins.open

    def counting_open(self, *a, **k):
        if Path(self) == path:
            opened.append(1)
        return real_open(self, *a, **k)

    def counting_builtin_open(file, *a, **k):
        if isinstance(file, (str, Path)) and Path(file) == path:
            opened.append(1)
        return real_builtin_open(file, *a, **k)

    monkeypatch.setattr(pathlib.Path, "open", counting_open)
    monkeypatch.setattr(builtins, "open", counting_builtin_open)
    tracemalloc.start()
    try:
        tables = [Table.from_csv(path, f"u{k % 6}") for k in range(12)]  # six sources: checked, then built
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(opened) == 1, f"the table was opened {len(opened)} times"
    assert peak < 3 * size, f"peak {peak / 1e6:.0f} MB for a {size / 1e6:.0f} MB table"
    assert tables[1].value(0.5) == pytest.approx(np.sin(0.5 * 2), abs=1e-8)
    # a changed file is read again
    _csv(path, 10)
    assert Table.from_csv(path, "u0").times[-1] == pytest.approx(9e-3)


def test_train_n_envs_is_bounded():
    from rl.train import TrainConfig

    with pytest.raises(QuadcosimError, match=r"n_envs.*at most \d+"):
        TrainConfig(n_envs=100_000, batch_size=64)


@pytest.mark.parametrize("kw, match", [({"step_size": 1e-300}, "step_size"),
                                       ({"step_size": 1e-3, "start_time": 1e15}, "step_size"),
                                       ({"steps_per_action": 10**12}, "steps_per_action")])
def test_fmu_env_timing_that_never_advances_or_never_ends_is_refused(plant_fmu, kw, match):
    from rl.fmu_env import FMUEnv

    with pytest.raises(QuadcosimError, match=match):
        FMUEnv(plant_fmu, actions=[{"name": "u1", "low": 0.0, "high": 3.6}], observations=["x", "y"],
               **{"step_size": 1e-2, **kw})


@pytest.mark.parametrize("fps, speed, match", [(1e9, 1.0, "--fps"), (20.0, 1e-9, "frames")])
def test_animate_frames_are_bounded(fps, speed, match):
    pytest.importorskip("PIL")
    from cosim.viz.animate import check_options, frame_times

    class FakeFlight:
        time = np.array([0.0, 5.0])

    with pytest.raises(QuadcosimError, match=match):
        check_options("x.gif", fps=fps, speed=speed)
        frame_times(FakeFlight(), fps, None, speed)


@pytest.mark.e2e
def test_animate_cli_says_it_in_one_line(tmp_path):
    pytest.importorskip("PIL")
    res = tmp_path / "r"
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", str(ROOT / "scenarios" / "paper" / "step_x.yaml"),
                        "--out", str(res), "--no-plot"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    for extra in (["--fps", "1e9"], ["--speed", "1e-9"]):
        p = subprocess.run([sys.executable, "-m", "quadcosim", "animate", str(res), "--out", str(tmp_path / "a.gif"),
                            *extra], capture_output=True, text=True, timeout=300)
        assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
