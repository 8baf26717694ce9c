"""The sweep journal believes only what it wrote (docs/decisions.md, "Sweeps at scale"): no links followed, only the last line may be
cut, a record filed under another point's hash is not that point's, a huge line is never read whole."""

from __future__ import annotations

import json
import os
import tracemalloc

import pytest
import yaml

pytest.importorskip("pandas", reason="the sweeps need the studies extra: pip install \"quadcosim[studies]\"")

from cosim.studies.common import JOURNAL, RESULTS_CSV, SweepError  # noqa: E402
from cosim.studies.journal import MAX_LINE, Journal  # noqa: E402
from cosim.studies.run import run_sweep  # noqa: E402
from cosim.studies.spec import load_sweep  # noqa: E402

BASE = {"name": "jbase", "duration": 0.01, "controller": {"type": "pd"}, "setpoint": {"x": 0.0, "y": 0.0}}
REC = b'{"point_hash": "h%d", "status": "ok", "metrics": {}}\n'


def fake_run(base, values, fmu_path, base_dir):
    """A point's record without a co-simulation (the journal's and the table's logic only)."""
    return {"status": "ok", "error_type": "", "error": "", "metrics": {"m": 2.0 * values["initial_state.phi"]},
            "wall_s": 0.0, "cpu_s": 0.0, "pid": os.getpid()}


@pytest.fixture
def sweep(tmp_path):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(BASE))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"name": "s", "base": "base.yaml",
                                                     "vary": {"initial_state.phi": {"linspace": [0, 1, 5]}}}))
    return load_sweep(tmp_path / "s.yaml")


def test_a_journal_that_is_a_symbolic_link_is_never_followed(tmp_path):
    target = tmp_path / "elsewhere.jsonl"
    target.write_bytes(REC % 1)
    (tmp_path / "journal.jsonl").symlink_to(target)
    for op in (lambda j: j.load(), lambda j: j.open()):
        with pytest.raises(SweepError, match="is a symbolic link; a sweep's journal is never followed"):
            op(Journal(tmp_path / "journal.jsonl"))
    assert target.read_bytes() == REC % 1  # nothing written through the link
    (tmp_path / "journal.jsonl").unlink()
    (tmp_path / "journal.jsonl").symlink_to(tmp_path / "missing.jsonl")  # a dangling link: not created either
    with pytest.raises(SweepError, match="symbolic link"):
        Journal(tmp_path / "journal.jsonl").open()
    assert not (tmp_path / "missing.jsonl").exists()


def test_only_the_last_line_may_be_cut(tmp_path):
    j = tmp_path / "journal.jsonl"
    j.write_bytes(REC % 1 + b'{"point_ha\n' + REC % 2)
    with pytest.raises(SweepError) as e:
        Journal(j).load()
    assert str(e.value).startswith(f"{j}: line 2: not JSON (only the last line of a journal can be cut by a crash")
    j.write_bytes(REC % 1 + REC % 2 + b'{"point_hash": "h3", "sta')
    journal = Journal(j)
    assert sorted(journal.load()) == ["h1", "h2"] and journal.lines == {"h1": 1, "h2": 2}
    journal.open()  # appending: the cut line is cut off, not fenced
    journal.append(json.loads(REC % 4))
    journal.close()
    assert j.read_bytes() == REC % 1 + REC % 2 + REC % 4
    assert sorted(Journal(j).load()) == ["h1", "h2", "h4"]


def test_a_huge_line_is_refused_without_reading_it(tmp_path):
    j = tmp_path / "journal.jsonl"
    with open(j, "wb") as f:  # 300 MB without a newline (sparse: no disk)
        f.write(REC % 1)
        f.truncate(300 << 20)
    tracemalloc.start()
    try:
        with pytest.raises(SweepError, match=f"line 2: longer than {MAX_LINE} bytes"):
            Journal(j).load()
        with pytest.raises(SweepError, match=f"its last line is longer than {MAX_LINE} bytes"):
            Journal(j).open()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * MAX_LINE, peak  # a few buffers of one bounded line, not 300 MB
    assert j.stat().st_size == 300 << 20  # and nothing cut off a file that is not ours


def test_an_enormous_error_message_is_cut_so_the_record_reads_back(tmp_path):
    j = Journal(tmp_path / "journal.jsonl").open()
    j.append({"point_hash": "h1", "status": "failed", "error_type": "X", "error": "e" * (3 * MAX_LINE), "metrics": {}})
    j.close()
    rec = Journal(tmp_path / "journal.jsonl").load()["h1"]
    assert rec["status"] == "failed" and rec["error"].endswith(" ... (cut)") and len(rec["error"]) < 5000


def test_a_record_filed_under_another_points_hash_is_not_that_points(sweep, tmp_path, capsys):
    out = tmp_path / "out"
    first = run_sweep(sweep, out, workers=0, progress=False, run_fn=fake_run)
    lines = (out / JOURNAL).read_bytes().splitlines()
    recs = [json.loads(x) for x in lines]
    # point 1's record replaced by a copy of point 4's filed under point 1's hash (what an attacker plants)
    planted = dict(recs[4], point_hash=recs[1]["point_hash"])
    (out / JOURNAL).write_bytes(b"\n".join([lines[0], json.dumps(planted).encode(), *lines[2:]]) + b"\n")
    ran = []

    def counting(*a):
        ran.append(a[1])
        return fake_run(*a)

    again = run_sweep(sweep, out, workers=0, progress=False, run_fn=counting)
    assert ran == [{"initial_state.phi": 0.25}]  # the point runs again; nothing else does
    assert "1 record(s) filed under a point's hash do not name that point (line 2" in capsys.readouterr().err
    assert again.equals(first)
    assert (out / RESULTS_CSV).read_bytes() == first.to_csv(index=False).encode()


# ------------------------------------------------------------------ sweep --out (docs/decisions.md, "Sweeps at scale")
def test_sweep_out_only_replaces_its_own_earlier_result(sweep, tmp_path, capsys):
    from quadcosim.cli import main

    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    (user / "metadata.json").write_text('{"author": "me"}')
    sweep_file = str(tmp_path / "s.yaml")
    assert main(["sweep", sweep_file, "--workers", "0", "--quiet", "--out", str(user)]) == 2
    err = capsys.readouterr().err
    assert "quadcosim only replaces its own results" in err and "Traceback" not in err
    assert sorted(p.name for p in user.iterdir()) == ["metadata.json", "notes.txt"]
    assert (user / "metadata.json").read_text() == '{"author": "me"}'
    run_result = tmp_path / "run"
    run_result.mkdir()
    (run_result / "metadata.json").write_text(json.dumps({"format": "quadcosim-result", "format_version": 1,
                                                          "files": {}, "complete": True, "error": None}))
    with pytest.raises(SweepError, match="its metadata.json is a quadcosim run result"):
        run_sweep(sweep, run_result, workers=0, progress=False, run_fn=fake_run)
    # our own sweep folder: run again (resumed), also after its run log is gone (a committed result)
    out = tmp_path / "out"
    first = run_sweep(sweep, out, workers=0, progress=False, run_fn=fake_run)
    assert run_sweep(sweep, out, workers=0, progress=False, run_fn=fake_run).equals(first)
    # a table edited by the user after the sweep wrote it is not written over
    (out / RESULTS_CSV).write_text("my edits\n")
    with pytest.raises(SweepError, match="results.csv was changed after quadcosim wrote it"):
        run_sweep(sweep, out, workers=0, progress=False, run_fn=fake_run)
    (out / "run-log.json").unlink()
    assert run_sweep(sweep, out, workers=0, progress=False, run_fn=fake_run).equals(first)
    (out / "extra.txt").write_text("x")
    with pytest.raises(SweepError, match=r"holds files a sweep does not write \(extra.txt\)"):
        run_sweep(sweep, out, workers=0, progress=False, run_fn=fake_run)
