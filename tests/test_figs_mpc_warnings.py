"""An MPC that solved once and then keeps falling back is said so (not only in the mpc_fallbacks column): a
warning in the result's metadata, the last line of ``quadcosim run`` on stderr; a run without fallbacks has
none."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controllers.mpc import MPC

SCENARIO = {"name": "mpc_fallback", "duration": 0.5, "plant": {"kind": "linear"},
            "controller": {"type": "mpc"}, "setpoint": {"x": 0.3, "y": 0.2}}


_SOLVE = MPC.solve


def _fail_after_first(monkeypatch):
    original = _SOLVE
    calls = {"n": 0}

    def solve(self, *a, **k):
        calls["n"] += 1
        return original(self, *a, **k) if calls["n"] == 1 else (None, "forced failure")

    monkeypatch.setattr(MPC, "solve", solve)


def test_run_warnings_name_the_fallbacks_and_their_share(monkeypatch):
    mpc = MPC()
    mpc.reset()
    u = np.zeros(len(mpc.inputs))
    u[0] = 0.5
    mpc.step(0.0, u)
    assert mpc.run_warnings() == []
    _fail_after_first(monkeypatch)  # (the counter starts now: the next call solves, every later one fails)
    for k in range(1, 21):
        mpc.step(k * mpc.sample_period, u)
    (w,) = mpc.run_warnings()
    assert "19 of 21 MPC solves (90.5 %)" in w and "fallback" in w
    mpc.reset()
    assert mpc.run_warnings() == []


def test_run_records_and_prints_the_warning(monkeypatch, tmp_path, capsys):
    from cosim.cli import run_one
    from cosim.master import run_scenario

    clean = run_scenario(SCENARIO)
    assert "warnings" not in clean.metadata and clean["mpc_fallbacks"][-1] == 0
    _fail_after_first(monkeypatch)
    result = run_scenario(SCENARIO)
    n = int(result["mpc_fallbacks"][-1])
    assert n > 0
    (w,) = result.metadata["warnings"]
    assert f"{n} of {n + 1} MPC solves" in w
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(SCENARIO))
    capsys.readouterr()
    _fail_after_first(monkeypatch)
    run_one(path, out_dir=tmp_path / "out", plot=False, quiet=True)
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("mpc_fallback: warning: ") and "MPC solves" in err[-1]
    meta = json.loads((tmp_path / "out" / "metadata.json").read_text())
    assert meta["warnings"] == [err[-1].split("warning: ", 1)[1]]


if __name__ == "__main__":
    pytest.main([__file__])
