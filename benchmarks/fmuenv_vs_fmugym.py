"""rl.FMUEnv against fmugym on the same FMU and step, and against the quadrotor env before the split.

One run, side by side (interleaved repetitions, best of each):

* the pythonfmu plant FMU, one doStep of 0.02 s per action (20 RK4 sub-steps of 1 ms inside),
  inputs u1/u2 from random actions, observations the six states, random x0/y0 per episode;
* steps per second with a reset every 100 steps, and the time of one reset;
* RSS growth over the reset measurement;
* the quadrotor env (a task on FMUEnv now) against the same env before the split (``rl/env.py`` at
  commit 89c74f3, loaded from git), same protocol.

fmugym (``pip install fmugym``) downgrades gymnasium, so it lives in its own venv and runs in a
subprocess of this script (``--fmugym-worker``)::

    python -m venv /tmp/fmugym-venv && /tmp/fmugym-venv/bin/pip install fmugym psutil
    python benchmarks/fmuenv_vs_fmugym.py [--fmugym-python /tmp/fmugym-venv/bin/python] [--steps 5000]

Targets (docs/decisions.md, "Gymnasium environments over any FMU"): FMUEnv >= 2x fmugym's steps per second, resets >= 20x faster, the quadrotor
task within 10 % of the pre-split env.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

import numpy as np

PRE_SPLIT_COMMIT = "89c74f3"
STEP = 0.02
RESET_EVERY = 100
U1_MAX, U2_MAX = 3.6, 0.05
#: the clock of every measurement: this process's CPU time (threads and system time included) by
#: default, so the ratios hold on a shared, loaded machine; --clock wall for wall time
CLOCK = {"cpu": time.process_time, "wall": time.perf_counter}
_clock = time.process_time


def _rss():
    try:
        import psutil

        return psutil.Process().memory_info().rss
    except ImportError:
        return 0


def steps_per_s(env, steps, seed=0, reset_every=RESET_EVERY):
    """Random actions in the action space, a reset every ``reset_every`` steps (included in the time)."""
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, size=(steps, len(low))).astype(np.float32)
    env.reset(seed=seed)
    t0 = _clock()
    for i, a in enumerate(actions):
        if i and i % reset_every == 0:
            env.reset()
        env.step(a)
    return steps / (_clock() - t0)


def reset_us(env, n):
    """(microseconds per reset, RSS growth in bytes over the n resets)."""
    env.reset(seed=0)
    rss0 = _rss()
    t0 = _clock()
    for _ in range(n):
        env.reset()
    dt = (_clock() - t0) / n * 1e6
    return dt, _rss() - rss0


# ------------------------------------------------------------------------- fmugym (its own venv)
def fmugym_worker(fmu_path, steps, resets, repeat):
    """Runs in the fmugym venv: imports nothing from this project."""
    import gymnasium as gym
    from fmugym import FMUGym, FMUGymConfig, VarSpace

    class PlantGym(FMUGym):
        def __init__(self, config):
            self.init_states = {}
            super().__init__(config)

        def compute_reward(self, obs, info):
            return -float(obs[0] ** 2 + obs[1] ** 2)

    inputs = VarSpace("inputs")
    inputs.add_var_box("u1", 0.0, U1_MAX)
    inputs.add_var_box("u2", -U2_MAX, U2_MAX)
    outputs = VarSpace("outputs")
    for name in ("x", "y", "phi", "vx", "vy", "omega"):
        outputs.add_var_box(name, -np.inf, np.inf)
    random_vars = VarSpace("random_vars")
    random_vars.add_var_box("x0", -1.0, 1.0)
    random_vars.add_var_box("y0", -1.0, 1.0)
    cfg = FMUGymConfig(fmu_path=fmu_path, start_time=0.0, stop_time=1e9, sim_step_size=STEP,
                       action_step_size=STEP, inputs=inputs, outputs=outputs, random_vars=random_vars,
                       input_noise=VarSpace("input_noise"), output_noise=VarSpace("output_noise"),
                       terminations=VarSpace("terminations"))
    env = PlantGym(cfg)
    env.action_space.seed(0)
    best_sps, best_reset, growth = 0.0, float("inf"), 0
    for _ in range(repeat):
        best_sps = max(best_sps, steps_per_s(env, steps))
        us, g = reset_us(env, resets)
        best_reset, growth = min(best_reset, us), max(growth, g)
    env.close()
    return {"steps_per_s": best_sps, "reset_us": best_reset, "rss_growth": growth, "gymnasium": gym.__version__}


# ------------------------------------------------------------------------- this project
def fmu_env(fmu_path):
    from rl import FMUEnv

    return FMUEnv(fmu_path, actions=[{"name": "u1", "low": 0.0, "high": U1_MAX},
                                     {"name": "u2", "low": -U2_MAX, "high": U2_MAX}],
                  observations=["x", "y", "phi", "vx", "vy", "omega"], step_size=STEP,
                  start_values={"x0": {"uniform": [-1.0, 1.0]}, "y0": {"uniform": [-1.0, 1.0]}},
                  reward=lambda obs, a, info: -float(obs[0] ** 2 + obs[1] ** 2))


def pre_split_env_class():
    """PlanarQuadrotorEnv as it was before it became a task on FMUEnv (from git), or None."""
    import importlib.util
    import tempfile

    root = Path(__file__).resolve().parents[1]
    try:
        src = subprocess.run(["git", "show", f"{PRE_SPLIT_COMMIT}:rl/env.py"], cwd=root, capture_output=True,
                             text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"(pre-split env not available from git: {e})")
        return None
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location("rl._pre_split_env", f.name)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    Path(f.name).unlink()
    return mod.PlanarQuadrotorEnv


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per steps-per-second measurement")
    ap.add_argument("--resets", type=int, default=200, help="resets per reset-time measurement")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fmugym-python", default="/tmp/fmugym-venv/bin/python",
                    help="the Python of a venv with fmugym installed")
    ap.add_argument("--clock", choices=sorted(CLOCK), default="cpu",
                    help="cpu: this process's CPU time (default, robust on a loaded machine); wall: wall time")
    ap.add_argument("--fmugym-worker", metavar="FMU", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    global _clock
    _clock = CLOCK[args.clock]
    if args.fmugym_worker:
        print(json.dumps(fmugym_worker(args.fmugym_worker, args.steps, args.resets, args.repeat)))
        return

    import rl  # noqa: F401  (registers the envs)
    from fmu_plant.build import ensure_fmu
    from rl import PlanarQuadrotorEnv

    fmu_path = str(ensure_fmu("python"))
    ours = fmu_env(fmu_path)
    res = {"fmuenv": [0.0, float("inf"), 0]}
    for _ in range(args.repeat):
        res["fmuenv"][0] = max(res["fmuenv"][0], steps_per_s(ours, args.steps))
        us, g = reset_us(ours, args.resets)
        res["fmuenv"][1], res["fmuenv"][2] = min(res["fmuenv"][1], us), max(res["fmuenv"][2], g)
    counts = dict(ours.plant.counts)
    ours.close()

    gym_res = None
    if Path(args.fmugym_python).exists():
        cmd = [args.fmugym_python, __file__, "--fmugym-worker", fmu_path, "--steps", str(args.steps),
               "--resets", str(args.resets), "--repeat", str(args.repeat), "--clock", args.clock]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode == 0:
            gym_res = json.loads(proc.stdout.strip().splitlines()[-1])
        else:
            print(f"(fmugym run failed, exit {proc.returncode}: {proc.stderr.strip()[-800:]})")
    else:
        print(f"(no fmugym venv at {args.fmugym_python}: see the module docstring)")

    import os

    print(f"same FMU ({Path(fmu_path).name}, pythonfmu), one doStep of {STEP} s per action, "
          f"random actions, random x0/y0 per episode, best of {args.repeat}, {args.clock} time "
          f"(load average {os.getloadavg()[0]:.1f}):")
    f_sps, f_us, f_g = res["fmuenv"]
    print(f"  {'':28s}{'FMUEnv':>12s}{'fmugym':>12s}{'ratio':>10s}  target")
    if gym_res:
        print(f"  {'steps/s, reset every 100':28s}{f_sps:12.0f}{gym_res['steps_per_s']:12.0f}"
              f"{f_sps / gym_res['steps_per_s']:9.2f}x  >= 2x")
        print(f"  {'reset (us)':28s}{f_us:12.1f}{gym_res['reset_us']:12.1f}"
              f"{gym_res['reset_us'] / f_us:9.1f}x  >= 20x faster")
        print(f"  {f'RSS growth, {args.resets} resets (KiB)':28s}{f_g / 1024:12.0f}{gym_res['rss_growth'] / 1024:12.0f}")
        print(f"  (fmugym {gym_res.get('gymnasium')} gymnasium in its venv; FMUEnv resets: {counts})")
    else:
        print(f"  FMUEnv: {f_sps:.0f} steps/s, reset {f_us:.1f} us, RSS growth {f_g / 1024:.0f} KiB")

    old_cls = pre_split_env_class()
    if old_cls is not None:
        envs = {"task on FMUEnv": PlanarQuadrotorEnv(fmu_path=fmu_path), "pre-split": old_cls(fmu_path=fmu_path)}
        best = {k: 0.0 for k in envs}
        for _ in range(args.repeat):
            for k, e in envs.items():
                best[k] = max(best[k], steps_per_s(e, args.steps))
        for e in envs.values():
            e.close()
        ratio = best["task on FMUEnv"] / best["pre-split"]
        print(f"quadrotor env (same FMU, reset every 100 steps): task on FMUEnv {best['task on FMUEnv']:.0f} "
              f"steps/s, pre-split ({PRE_SPLIT_COMMIT}) {best['pre-split']:.0f} steps/s, ratio {ratio:.3f} "
              f"(target >= 0.90)")
        print(f"raw FMUEnv / pre-split quadrotor env: {f_sps / best['pre-split']:.3f}")


if __name__ == "__main__":
    main()
