"""MPC solve time per control step at 50 Hz (docs/decisions.md, "Controllers compared on the same tasks"): median and 99th percentile.

The MPC block (:class:`controllers.mpc.MPC`, OSQP, horizon 20 at 20 ms, hard per-motor thrust
limits 0..1.764 N, soft |phi| <= 0.6 rad) flies closed loop on the plant's own integrator
(:func:`fmu_plant.dynamics.step`, 1 ms RK4, no FMU: only the controller is timed) from the
first ``--episodes`` random goals of results/ppo/evaluation.json (5 s each, 250 solves per
episode), then the step to (1, 1). Each solve is timed by the block itself (update of the
initial state and reference + OSQP solve, wall time ``time.perf_counter`` and the thread's
CPU time ``time.thread_time``, which leaves out the time spent waiting for a core). Targets: median <= 1 ms,
p99 <= 5 ms (real time at 50 Hz with a wide margin).

    python benchmarks/mpc_solve_time.py [--episodes 20]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controllers.actuator import MotorLimits  # noqa: E402
from controllers.mpc import MPC  # noqa: E402
from fmu_plant.dynamics import step as plant_step  # noqa: E402

H, T, F_MAX = 1e-3, 0.02, 1.764


def fly(mpc: MPC, x0, goal, duration=5.0) -> None:
    motors = MotorLimits(0.086, F_MAX)
    mpc.reset()
    s = np.asarray(x0, float)
    k = round(T / H)
    u = (0.0, 0.0)
    for n in range(round(duration / H)):
        if n % k == 0:
            cmd = mpc.step(n * H, (goal[0], goal[1], *s))
            u = motors.step(n * H, cmd[:2])[:2]
        s = plant_step(s, u, None, H)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    args = ap.parse_args(argv)
    per = json.loads((ROOT / "results/ppo/evaluation.json").read_text())["random_goal"]["ppo"]["per_episode"]
    mpc = MPC(sample_period=T, horizon=20, motor_limits=(0.0, F_MAX))
    times, cpu, fallbacks = [], [], 0
    cases = [(p["initial_state"], p["goal"]) for p in per[:args.episodes]] + [((0.0,) * 6, (1.0, 1.0))]
    for x0, goal in cases:
        fly(mpc, x0, goal)
        times += mpc.stats["solve_times"]
        cpu += mpc.stats["solve_cpu_times"]
        fallbacks += mpc.stats["fallbacks"]
    ms = np.array(times) * 1e3
    med, p99 = float(np.median(ms)), float(np.percentile(ms, 99))
    print(f"MPC at 50 Hz, horizon 20, {len(ms)} solves over {len(cases)} runs, {fallbacks} fallbacks "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"  solve time median {med:.3f} ms (target <= 1 ms: {'met' if med <= 1 else 'missed'}), "
          f"p99 {p99:.3f} ms (target <= 5 ms: {'met' if p99 <= 5 else 'missed'}), max {ms.max():.2f} ms")
    c = np.array(cpu) * 1e3
    print(f"  CPU time of the solving thread: median {np.median(c):.3f} ms, p99 {np.percentile(c, 99):.3f} ms, "
          f"max {c.max():.2f} ms (wall minus CPU: waiting for a core on a busy machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
