"""Vector env throughput on the native plant FMU: one FMUEnv, FMUVecEnv (N envs, one compiled call per
vector step) and a plain C loop over the same FMU calls, side by side in one run.

The env: the plant FMU's inputs u1, u2 as actions (around hover), its six states as observations,
20 ms actions (one doStep each, RK4 sub-steps of 1 ms inside the FMU), 5 s episodes (resets inside,
next-step autoreset). The plain C loop (``qv_loop``) makes the vector env's FMU calls with the inputs the
vector env applied (recorded in an untimed pass, cycled as its actions are), in episodes of the same length
from the same reset state, so its FMUs do the same work (a loop held at the hover inputs ran about 1.5x
faster: the FMU's cost per doStep depends on the trajectory). The plain vector env runs its whole step in one C
call (``qv_plain``); beside it the same env with that step in numpy around ``qv_step`` (the path before).
Also the quadrotor task (rl.env.PlanarQuadrotorEnv) single and vectorised: batched (rl.vec_task, the task's
arithmetic on the whole batch) and per-env (each env's own Python hooks, the path before), with random
actions in [-1, 1] (most episodes crash within about 25 steps: resets dominate) and in [-0.1, 0.1]
(longer episodes). Interleaved repetitions, best of each. Every figure is timed with
the process's CPU time (``--clock cpu``, the default: on a shared, loaded machine the wall time of a
one-process benchmark mostly measures the other processes) or the wall time (``--clock wall``; on a quiet
machine the two agree). Usage::

    python benchmarks/vec_env.py [--num-envs 64] [--steps 200000] [--task-steps 40000] [--repeat 3]
                                 [--clock cpu|wall]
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


def random_actions(n, seed=0, scale=1.0):
    return (scale * np.random.default_rng(seed).uniform(-1, 1, size=(64, n, 2))).astype(np.float32)


def task_single_rate(env, steps, scale, seed=0):
    """Steps/s of one quadrotor-task env with actions uniform in [-scale, scale]."""
    actions = random_actions(1, seed, scale)[:, 0]
    env.reset(seed=seed)
    t0 = clock()
    for k in range(steps):
        _, _, term, trunc, _ = env.step(actions[k % 64])
        if term or trunc:
            env.reset()
    return steps / (clock() - t0)


def vec_rate(venv, steps, seed=0, scale=1.0):
    n = venv.num_envs
    rounds = max(1, steps // n)
    acts = random_actions(n, seed, scale)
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
    # the same plain vector env with its step in numpy around qv_step (the path before qv_plain)
    vnumpy = FMUVecEnv([lambda i=i: plain_env(fmu, 100 + i) for i in range(n)])
    vnumpy._plain_args = None
    tsingle = PlanarQuadrotorEnv(fmu_path=fmu)
    tvec = FMUVecEnv(lambda: PlanarQuadrotorEnv(fmu_path=fmu), n)
    tper = FMUVecEnv(lambda: PlanarQuadrotorEnv(fmu_path=fmu), n)
    if tvec.task != "batched":
        raise SystemExit(f"the batched quadrotor task is not available: {tvec.task_reason}")
    tper._task = None  # each env's own hooks (the path before rl.vec_task)
    best: dict = {}

    def keep(key, rate):
        best[key] = max(best.get(key, 0.0), rate)

    inputs = applied_inputs(venv)
    for _ in range(args.repeat):
        keep("single", single_rate(single, args.steps // 4))
        keep("vec", vec_rate(venv, args.steps))
        keep("numpy", vec_rate(vnumpy, args.steps))
        keep("c", c_loop_rate(venv, args.steps, inputs))
        for scale in (1.0, 0.1):
            keep(("task_single", scale), task_single_rate(tsingle, args.task_steps // 4, scale))
            keep(("task_vec", scale), vec_rate(tvec, args.task_steps, scale=scale))
            keep(("task_per", scale), vec_rate(tper, args.task_steps // 2, scale=scale))
    load = " ".join(open("/proc/loadavg").read().split()[:3]) if os.path.exists("/proc/loadavg") else "n/a"
    print(f"native plant FMU, 20 ms actions, N = {n}, one process, {args.clock} time, best of {args.repeat} "
          f"(load average {load})")
    print(f"  FMUEnv (one env)                    {best['single']:>10,.0f} steps/s")
    print(f"  FMUVecEnv (N = {n}, one C call)      {best['vec']:>10,.0f} steps/s   {best['vec'] / best['single']:.1f}x "
          "the single env")
    print(f"  FMUVecEnv, numpy around qv_step     {best['numpy']:>10,.0f} steps/s   {best['numpy'] / best['single']:.1f}x "
          f"(the one C call: {best['vec'] / best['numpy']:.2f}x faster)")
    print(f"  plain C loop, same FMU calls        {best['c']:>10,.0f} steps/s   {best['c'] / best['single']:.1f}x; the "
          f"vector env at {best['vec'] / best['c']:.2f} of it ({best['c'] / best['vec']:.2f}x slower)")
    for scale in (1.0, 0.1):
        s1, sb, sp = best[("task_single", scale)], best[("task_vec", scale)], best[("task_per", scale)]
        print(f"  quadrotor task, actions in +-{scale:g}:")
        print(f"    one env                           {s1:>10,.0f} steps/s")
        print(f"    N = {n}, batched (rl.vec_task)     {sb:>10,.0f} steps/s   {sb / s1:.1f}x the single env")
        print(f"    N = {n}, per-env hooks             {sp:>10,.0f} steps/s   {sp / s1:.2f}x (batched: {sb / sp:.1f}x "
              "faster)")
    for e in (single, venv, vnumpy, tsingle, tvec, tper):
        e.close()


if __name__ == "__main__":
    main()
