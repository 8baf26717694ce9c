"""Vector env throughput on the native plant FMU: one FMUEnv, FMUVecEnv (N envs, one compiled call per
vector step) and a plain C loop over the same FMU calls, side by side in one run.

The env: the plant FMU's inputs u1, u2 as actions (around hover), its six states as observations,
20 ms actions (one doStep each, RK4 sub-steps of 1 ms inside the FMU), 5 s episodes (resets inside,
next-step autoreset). The plain C loop (``qv_loop``) makes the vector env's FMU calls with the inputs the
vector env applied (recorded in an untimed pass, cycled as its actions are), in episodes of the same length
from the same reset state, so its FMUs do the same work (a loop held at the hover inputs ran about 1.5x
faster: the FMU's cost per doStep depends on the trajectory). Also the quadrotor task (rl.env.PlanarQuadrotorEnv, its Python observation and
reward per env) single and vectorised. Interleaved repetitions, best of each. Every figure is timed with
the process's CPU time (``--clock cpu``, the default: on a shared, loaded machine the wall time of a
one-process benchmark mostly measures the other processes) or the wall time (``--clock wall``; on a quiet
machine the two agree). Usage::

    python benchmarks/vec_env.py [--num-envs 64] [--steps 200000] [--repeat 3] [--clock cpu|wall]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}
clock = time.process_time

ACTIONS = [{"name": "u1", "low": 1.6, "high": 1.93, "normalized": True},
           {"name": "u2", "low": -1e-3, "high": 1e-3, "normalized": True}]
OBS = ["x", "y", "phi", "vx", "vy", "omega"]


def plain_env(fmu, i=0):
    from rl.fmu_env import FMUEnv

    return FMUEnv(fmu, actions=ACTIONS, observations=OBS, step_size=0.02, episode_time=5.0,
                  instance_name=f"bench_{i}")


def single_rate(env, steps, seed=0):
    """Steps/s of one env (random actions, resets inside), as benchmarks/rl_throughput.py times it."""
    actions = np.random.default_rng(seed).uniform(-0.3, 0.3, size=(steps, 2)).astype(np.float32)
    env.reset(seed=seed)
    t0 = clock()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (clock() - t0)


def random_actions(n, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, size=(64, n, 2)).astype(np.float32)


def vec_rate(venv, steps, seed=0):
    n = venv.num_envs
    rounds = max(1, steps // n)
    acts = random_actions(n, seed)
    venv.reset(seed=seed)
    t0 = clock()
    for k in range(rounds):
        venv.step(acts[k % 64])
    return rounds * n / (clock() - t0)


def applied_inputs(venv, seed=0):
    """The FMU inputs the vector env applies for vec_rate's actions (one untimed pass): (64, N, n_in)."""
    venv.reset(seed=seed)
    seq = []
    for a in random_actions(venv.num_envs, seed):
        venv.step(a)
        seq.append(venv._stepper.inputs.copy())
    return np.array(seq)


def c_loop_rate(venv, steps, inputs):
    """The plain C loop (qv_loop) over the same FMU calls: the inputs the vector env applied (cycled as its
    actions are), episodes of the same length from the same reset state (the resets untimed)."""
    st = venv._stepper
    n, e0 = venv.num_envs, venv.envs[0]
    rounds = max(1, steps // n)
    episode = e0.max_actions or rounds
    spent, done = 0.0, 0
    while done < rounds:
        chunk = min(episode, rounds - done)
        venv.reset(seed=0)
        st.steps[:] = 0
        t0 = clock()
        st.loop(e0.steps_per_action, e0.start_time, e0.step_size, chunk, inputs=inputs)
        spent += clock() - t0
        done += chunk
    venv.reset(seed=0)
    return rounds * n / spent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=200_000, help="env steps per measurement")
    ap.add_argument("--task-steps", type=int, default=40_000, help="env steps per quadrotor-task measurement")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fmu", default=None, help="the native plant FMU (default: built)")
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="cpu",
                    help="time with the process's CPU time (default) or the wall time")
    args = ap.parse_args(argv)
    global clock
    clock = CLOCKS[args.clock]

    from rl.env import PlanarQuadrotorEnv
    from rl.vec_env import FMUVecEnv

    fmu = args.fmu
    if fmu is None:
        from fmu_plant.build import ensure_fmu

        fmu = ensure_fmu("native")
    n = args.num_envs
    single = plain_env(fmu)
    venv = FMUVecEnv([lambda i=i: plain_env(fmu, i) for i in range(n)])
    if venv.stepper != "compiled":
        raise SystemExit(f"the compiled vector step is not available: {venv.stepper_reason}")
    tsingle = PlanarQuadrotorEnv(fmu_path=fmu)
    tvec = FMUVecEnv(lambda: PlanarQuadrotorEnv(fmu_path=fmu), n)
    best = {k: 0.0 for k in ("single", "vec", "c", "task_single", "task_vec")}
    inputs = applied_inputs(venv)
    for _ in range(args.repeat):
        best["single"] = max(best["single"], single_rate(single, args.steps // 4))
        best["vec"] = max(best["vec"], vec_rate(venv, args.steps))
        best["c"] = max(best["c"], c_loop_rate(venv, args.steps, inputs))
        best["task_single"] = max(best["task_single"], single_rate(tsingle, args.task_steps // 4))
        best["task_vec"] = max(best["task_vec"], vec_rate(tvec, args.task_steps))
    load = " ".join(open("/proc/loadavg").read().split()[:3]) if os.path.exists("/proc/loadavg") else "n/a"
    print(f"native plant FMU, 20 ms actions, N = {n}, one process, {args.clock} time, best of {args.repeat} "
          f"(load average {load})")
    print(f"  FMUEnv (one env)              {best['single']:>12,.0f} steps/s")
    print(f"  FMUVecEnv (N = {n}, compiled)  {best['vec']:>12,.0f} steps/s   {best['vec'] / best['single']:.1f}x the "
          "single env")
    print(f"  plain C loop, same FMU calls  {best['c']:>12,.0f} steps/s   vector env at "
          f"{best['vec'] / best['c']:.2f} of it ({best['c'] / best['vec']:.2f}x slower)")
    print(f"  quadrotor task, one env       {best['task_single']:>12,.0f} steps/s")
    print(f"  quadrotor task, N = {n}        {best['task_vec']:>12,.0f} steps/s   "
          f"{best['task_vec'] / best['task_single']:.2f}x (its Python observation and reward per env remain)")
    for e in (single, venv, tsingle, tvec):
        e.close()


if __name__ == "__main__":
    main()
