"""PPO against SAC (stable-baselines3) on the same robust tracking task, for the same wall-time budget.

Both train on the native plant FMU with the settings given (``--env``, a JSON mapping of
:class:`rl.config.EnvConfig` fields), one torch thread, and are evaluated every ``--eval-every``
seconds of wall time on the same 30 point-goal episodes (seed 777, mass and inertia +-30 %, success at
2 cm with |phi| < 0.1 rad over the last second). The learning curves (success rate against wall
time and steps) are written as JSON to ``--out``. Usage::

    nice -n 10 python benchmarks/rl_algorithms.py --algo ppo --minutes 6 --out /tmp/ppo.json
    nice -n 10 python benchmarks/rl_algorithms.py --algo sac --minutes 6 --out /tmp/sac.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

ROBUST_TRACKING = {"tracking_obs": True, "track_prob": 0.4, "gust_prob": 0.3, "mass_range": 0.3,
                   "inertia_range": 0.3, "w_precision": 1.0, "precision_scale": 0.02}


def evaluate(model, env_cfg: dict, fmu_path, episodes=30, seed=777) -> float:
    from rl.env import PlanarQuadrotorEnv

    cfg = {**env_cfg, "track_prob": 0.0, "gust_prob": 0.0, "success_radius": 0.02}
    env = PlanarQuadrotorEnv(config=cfg, fmu_path=fmu_path)
    ok = 0
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        while True:
            a, _ = model.predict(obs, deterministic=True)
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                ok += bool(info.get("is_success"))
                break
    env.close()
    return ok / episodes


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=("ppo", "sac"), required=True)
    ap.add_argument("--minutes", type=float, default=6.0)
    ap.add_argument("--eval-every", type=float, default=60.0, help="seconds of wall time between evaluations")
    ap.add_argument("--env", default=json.dumps(ROBUST_TRACKING))
    ap.add_argument("--fmu", default=None, help="the native plant FMU (default: built)")
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    ap.add_argument("--init-policy", default=None, help="PPO: start the actor from this saved policy")
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--log-std-init", type=float, default=-0.5)
    args = ap.parse_args(argv)

    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from rl.config import EnvConfig
    from rl.train import make_vec_env

    torch.set_num_threads(1)
    env_cfg = json.loads(args.env)
    fmu = args.fmu
    if fmu is None:
        from fmu_plant.build import ensure_fmu

        fmu = ensure_fmu("native")
    venv = make_vec_env(args.n_envs if args.algo == "ppo" else 4, EnvConfig.from_mapping(env_cfg), args.seed, fmu)
    if args.algo == "ppo":
        model = PPO("MlpPolicy", venv, n_steps=512, batch_size=1024, n_epochs=10, learning_rate=args.lr,
                    gamma=0.99, gae_lambda=0.95, seed=args.seed, device="cpu",
                    policy_kwargs={"net_arch": [64, 64], "log_std_init": args.log_std_init})
        if args.init_policy:
            from rl.train import warm_start

            warm_start(model.policy, args.init_policy)
    else:
        model = SAC("MlpPolicy", venv, learning_rate=3e-4, buffer_size=300_000, batch_size=256, gamma=0.99,
                    train_freq=1, gradient_steps=1, learning_starts=5_000, seed=args.seed, device="cpu",
                    policy_kwargs={"net_arch": [64, 64]})
    curve = [{"wall_s": 0.0, "steps": 0, "success_2cm": evaluate(model, env_cfg, fmu)}]
    print(json.dumps(curve[-1]), flush=True)
    budget = args.minutes * 60.0

    class Clock(BaseCallback):
        def _on_training_start(self):
            self.t0 = time.perf_counter()
            self.train_s = 0.0
            self.next = args.eval_every

        def _on_step(self):
            el = time.perf_counter() - self.t0
            if el >= self.next:
                t_eval = time.perf_counter()
                rate = evaluate(self.model, env_cfg, fmu)
                self.t0 += time.perf_counter() - t_eval  # evaluation time is not training time
                curve.append({"wall_s": round(el, 1), "steps": int(self.num_timesteps), "success_2cm": rate})
                print(json.dumps(curve[-1]), flush=True)
                self.next += args.eval_every
            return el < budget

    model.learn(total_timesteps=10**9, callback=Clock())
    with open(args.out, "w") as f:
        json.dump({"algo": args.algo, "env": env_cfg, "curve": curve}, f, indent=1)
    venv.close()


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
