"""RL throughput: the environment through the FMU next to the same environment logic with the
plant's integrator called directly, reset costs, and PPO training frames per second.

Everything is measured side by side in one run (interleaved repetitions, best of each),
so the ratios hold on a loaded machine. Usage::

    python benchmarks/rl_throughput.py [--steps 20000] [--ppo-steps 32768] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def env_steps_per_s(env, steps, seed=0):
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-0.3, 0.3, size=(steps, 2)).astype(np.float32)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def reset_us(env, n, restore):
    opts = {"restore": True} if restore else None
    env.reset(seed=0, options=opts)
    t0 = time.perf_counter()
    for i in range(n):
        env.reset(seed=i, options=opts)
    return (time.perf_counter() - t0) / n * 1e6


def ppo_fps(plant, steps, n_envs, fmu_path):
    import torch
    from stable_baselines3 import PPO

    from rl.config import EnvConfig
    from rl.train import make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env(n_envs, EnvConfig(), 0, fmu_path=fmu_path, plant=plant)
    model = PPO("MlpPolicy", venv, n_steps=1024, batch_size=512, n_epochs=10, seed=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(steps)
    fps = model.num_timesteps / (time.perf_counter() - t0)
    venv.close()
    return fps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000, help="environment steps per measurement")
    ap.add_argument("--resets", type=int, default=2_000)
    ap.add_argument("--ppo-steps", type=int, default=32_768, help="PPO steps per training measurement (0: skip)")
    ap.add_argument("--n-envs", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    from fmu_plant.build import ensure_fmu
    from rl import PlanarQuadrotorEnv

    fmu_path = ensure_fmu("python")
    envs = {"fmu": PlanarQuadrotorEnv(fmu_path=fmu_path), "direct": PlanarQuadrotorEnv(plant="direct")}
    try:
        envs["native"] = PlanarQuadrotorEnv(fmu_path=ensure_fmu("native"))
    except Exception as e:  # no C compiler: report and go on
        print(f"(native FMU not available: {e})")
    best = {k: 0.0 for k in envs}
    for _ in range(args.repeat):
        for k, e in envs.items():
            best[k] = max(best[k], env_steps_per_s(e, args.steps))
    restore = min(reset_us(envs["fmu"], args.resets, True) for _ in range(args.repeat))
    restart = min(reset_us(envs["fmu"], args.resets, False) for _ in range(args.repeat))
    fmu = envs["fmu"].plant.fmu
    snap = envs["fmu"].plant.snapshot
    t0 = time.perf_counter()
    for _ in range(args.resets):
        fmu.set_state(snap)
    raw_restore = (time.perf_counter() - t0) / args.resets * 1e6
    step_us = 1e6 / best["fmu"]
    cfg = envs["fmu"].config
    print(f"environment steps per second (dt = {cfg.dt} s = one FMU doStep with "
          f"{round(cfg.dt / cfg.max_substep)} RK4 sub-steps; random actions, best of {args.repeat}):")
    print(f"  FMU through fmpy        {best['fmu']:10.0f} steps/s  ({step_us:.1f} us/step)")
    print(f"  direct integrate()      {best['direct']:10.0f} steps/s  ({1e6 / best['direct']:.1f} us/step)")
    print(f"  ratio FMU / direct      {best['fmu'] / best['direct']:10.2f}   (target >= 0.5)")
    if "native" in best:
        print(f"  native C FMU (fmpy)     {best['native']:10.0f} steps/s  ({1e6 / best['native']:.1f} us/step), "
              f"{best['native'] / best['direct']:.2f} x direct")
    print("FMU env reset:")
    print(f"  env.reset restoring the saved FMU state               {restore:8.1f} us "
          f"(of which fmi2SetFMUstate {raw_restore:.1f} us)")
    print(f"  env.reset to a new initial state (fmi2Reset + init)   {restart:8.1f} us")
    print(f"  per 250-step episode: {restart / (250 * step_us) * 100:.2f} % of the stepping time")
    if args.ppo_steps:
        fps = {"fmu": 0.0, "direct": 0.0}
        paths = {"fmu": fmu_path, "direct": None}
        if "native" in envs:
            fps["native"], paths["native"] = 0.0, envs["native"].fmu_path
        for _ in range(args.repeat):
            for kind in fps:
                plant = "direct" if kind == "direct" else "fmu"
                fps[kind] = max(fps[kind], ppo_fps(plant, args.ppo_steps, args.n_envs, paths[kind]))
        print(f"PPO training ({args.n_envs} envs in one DummyVecEnv, MlpPolicy, torch 1 thread, "
              f"{args.ppo_steps} steps, best of {args.repeat}):")
        print(f"  FMU env                 {fps['fmu']:10.0f} steps/s")
        print(f"  direct env              {fps['direct']:10.0f} steps/s")
        print(f"  ratio FMU / direct      {fps['fmu'] / fps['direct']:10.2f}")
        if "native" in fps:
            print(f"  native C FMU env        {fps['native']:10.0f} steps/s ({fps['native'] / fps['direct']:.2f} x direct)")
    for e in envs.values():
        e.close()


if __name__ == "__main__":
    main()
