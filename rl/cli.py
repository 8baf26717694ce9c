"""``quadcosim train`` and ``quadcosim evaluate``."""

from __future__ import annotations

import json
import shlex
import sys


def _json_or_file(text, option="--env"):
    from pathlib import Path

    from .config import EnvConfigError

    if not text:
        return {}
    p = Path(text)
    raw = p.read_text() if p.exists() else text
    try:
        value = json.loads(raw)
    except json.JSONDecodeError as e:
        raise EnvConfigError(f"{option}: expected a JSON object or a JSON file, got {text!r}: {e}") from None
    if not isinstance(value, dict):
        raise EnvConfigError(f"{option}: expected a JSON object, got {value!r}")
    return value


def register(sub):
    t = sub.add_parser("train", help="train a PPO agent on the plant FMU",
                       description="Train PPO (stable-baselines3 MlpPolicy) on the planar quadrotor FMU "
                                   "environment; writes policy.zip and config.json to --out.")
    t.add_argument("--out", default="runs/ppo", help="output folder (default: runs/ppo)")
    t.add_argument("--timesteps", type=int, default=2_000_000, help="total environment steps")
    t.add_argument("--n-envs", type=int, default=8, help="environments in one DummyVecEnv (default 8)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--lr", type=float, default=3e-4, help="initial learning rate (annealed linearly)")
    t.add_argument("--lr-final-fraction", type=float, default=0.05,
                   help="final learning rate as a fraction of --lr (default 0.05)")
    t.add_argument("--eval-freq", type=int, default=100_000, help="evaluate every N total steps (0: off)")
    t.add_argument("--eval-episodes", type=int, default=50)
    t.add_argument("--checkpoint-freq", type=int, default=500_000, help="checkpoint every N steps (0: off)")
    t.add_argument("--env", default="", help="environment settings (rl.config.EnvConfig fields) as JSON "
                                             "or a JSON file, e.g. '{\"mass_range\": 0.1}'")
    t.add_argument("--fmu", default=None, help="plant FMU (default: build/PlanarQuadrotor.fmu, built if needed)")
    t.add_argument("--native", action="store_true",
                   help="train on the native C plant FMU (same plant, bit-identical, faster)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--verbose", type=int, default=0)
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("evaluate", help="evaluate a policy through the co-simulation master, beside PD",
                       description="Random-goal evaluation of a trained policy through the co-simulation "
                                   "master on the FMU (evaluation.json) and PD vs PPO step responses.")
    e.add_argument("--policy", required=True, help="policy.zip (with config.json beside it)")
    e.add_argument("--episodes", type=int, default=100)
    e.add_argument("--seed", type=int, default=12345)
    e.add_argument("--out", default=None, help="output folder (default: the policy's folder)")
    e.add_argument("--fmu", default=None, help="plant FMU (default: build/PlanarQuadrotor.fmu)")
    e.add_argument("--no-plots", action="store_true")
    e.add_argument("--episode-env", default="", help="draw the random episodes with these EnvConfig changes "
                                                     "(JSON), e.g. '{\"mass_range\": 0.15, \"wind_max\": 0.2}'")
    e.set_defaults(func=cmd_evaluate)


def cmd_train(args):
    from .train import TrainConfig, train

    cfg = TrainConfig(total_timesteps=args.timesteps, n_envs=args.n_envs, seed=args.seed,
                      learning_rate=args.lr, lr_final_fraction=args.lr_final_fraction,
                      eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                      checkpoint_freq=args.checkpoint_freq, env=_json_or_file(args.env))
    command = "quadcosim " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    r = train(cfg, args.out, fmu_path=args.fmu, progress_bar=not args.no_progress, command=command,
              verbose=args.verbose, fmu_kind="native" if args.native else "python")
    print(f"trained {r['timesteps']} steps in {r['wall_time_s']:.0f} s ({r['fps']:.0f} steps/s); "
          f"best eval success {r['best_success_rate']}; policy: {r['policy']}")
    return 0


def cmd_evaluate(args):
    from .evaluate import evaluate

    report = evaluate(args.policy, episodes=args.episodes, seed=args.seed, out_dir=args.out,
                      fmu_path=args.fmu, plots=not args.no_plots,
                      episode_env=_json_or_file(args.episode_env, "--episode-env"))
    print(report["summary_text"])
    return 0
