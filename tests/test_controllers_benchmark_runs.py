"""How benchmark-controllers hands out its runs: identical random-goal runs made once, every task answered in order,
the step and tracking runs with them, and a progress bar that counts each task once."""

from __future__ import annotations

import pytest

from cosim.studies import controllers_benchmark as cb


class _Bar:
    def __init__(self):
        self.n = 0

    def update(self, k=1):
        self.n += k


@pytest.fixture
def fake_runs(monkeypatch):
    made = []

    def record(sc):
        made.append(sc["name"])
        return {"name": sc["name"], "goal": sc["setpoint"]}

    monkeypatch.setattr(cb, "random_record", record)
    monkeypatch.setattr(cb, "fixed_run", lambda task, name: ({"task": task, "controller": name}, None))
    monkeypatch.setattr("cosim.studies.cluster.tune_worker", lambda: None)
    return made


def test_identical_runs_are_made_once_and_answer_every_task_in_order(fake_runs):
    eps = cb.episodes(n=12)
    tasks = [sc for s in ("nominal", "motor_limits") for n in ("PD", "PPO") for sc in cb.random_scenarios(s, n, eps)]
    fixed = [("step_1_1", "PD"), ("circle", "PPO")]
    bar = _Bar()
    recs, done = cb._run_all(tasks, fixed, 0, bar)
    # the policy keeps its own limits: its nominal and motor_limits runs are the same runs; the PD's differ
    assert len(fake_runs) == 3 * 12 and not any(n.startswith("motor_limits_PPO") for n in fake_runs)
    assert [r["goal"] for r in recs] == [sc["setpoint"] for sc in tasks]
    assert [r["name"] for r in recs[36:]] == [f"nominal_PPO_{k:03d}" for k in range(12)]  # the same run's record
    assert [r["name"] for r in recs[24:36]] == [f"motor_limits_PD_{k:03d}" for k in range(12)]
    assert done == [({"task": "step_1_1", "controller": "PD"}, None), ({"task": "circle", "controller": "PPO"}, None)]
    assert bar.n == len(tasks) + len(fixed)  # each task counted once, duplicates too


def test_scenarios_that_differ_anywhere_are_different_runs():
    eps = cb.episodes(n=2)
    a, b = cb.random_scenarios("mass_inertia", "PPO", eps)
    assert cb._same_run(a) != cb._same_run(b)
    nominal, limited = cb.random_scenarios("nominal", "PD", eps)[0], cb.random_scenarios("motor_limits", "PD", eps)[0]
    assert cb._same_run(nominal) != cb._same_run(limited)
    assert cb._same_run({**a, "name": "x"}) == cb._same_run(a)


def test_more_structures_than_are_kept_each_run_once():
    """benchmark-controllers --episodes 1: every batch holds runs of more structures than a worker keeps prepared,
    each run once (a structure seen once is dropped without having been prepared)."""
    from cosim.system.prepared import MAX_PREPARED, close_prepared

    eps = cb.episodes(n=1)
    scs = [cb.random_scenarios(s, n, eps)[0] for n in ("PD", "PID") for s in cb.RANDOM_SETS]
    assert len(scs) > MAX_PREPARED
    try:
        for sc in scs + scs[:2]:
            assert cb._run(sc, reused=True).metadata["complete"]
    finally:
        close_prepared()
