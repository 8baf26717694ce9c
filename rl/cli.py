"""``quadcosim train``, ``quadcosim evaluate`` and ``quadcosim import-policy``."""

from __future__ import annotations

import json
import shlex
import sys

from fmikit.arguments import SEED_MAX, real, whole


def _json_or_file(text, option="--env"):
    from pathlib import Path

    from .config import EnvConfigError

    if not text:
        return {}
    p = Path(text)
    try:
        raw = p.read_bytes().decode("utf-8") if p.is_file() else text
    except UnicodeDecodeError:
        raise EnvConfigError(f"{option}: {text!r} is not UTF-8 text") from None
    except OSError as e:
        raise EnvConfigError(f"{option}: cannot read {text!r}: {e.strerror}") from None
    try:
        value = json.loads(raw)
    except (ValueError, RecursionError) as e:
        raise EnvConfigError(f"{option}: expected a JSON object or a JSON file, got {text!r}: {e}") from None
    if not isinstance(value, dict):
        raise EnvConfigError(f"{option}: expected a JSON object, got {value!r}")
    return value


def register(sub):
    t = sub.add_parser("train", help="train a PPO agent on the plant FMU",
                       description="Train PPO (stable-baselines3 MlpPolicy) on the planar quadrotor FMU "
                                   "environment; writes the policy in the pickle-free format to OUT/policy/ "
                                   "(policy.json + weights.npz), OUT/config.json, and stable-baselines3 "
                                   "zips for resuming training to OUT/sb3/ (loading those runs code from "
                                   "them; no quadcosim command reads them).")
    t.add_argument("--out", default="runs/ppo", help="output folder (default: runs/ppo)")
    t.add_argument("--timesteps", type=whole(1), default=2_000_000, help="total environment steps")
    t.add_argument("--n-envs", type=whole(1), default=8, help="environments in one DummyVecEnv (default 8)")
    t.add_argument("--seed", type=whole(0, SEED_MAX - 10_000), default=0)
    t.add_argument("--lr", type=real(0.0, 10.0, above=True), default=3e-4, help="initial learning rate (annealed linearly)")
    t.add_argument("--lr-final-fraction", type=real(0.0, 1.0), default=0.05,
                   help="final learning rate as a fraction of --lr (default 0.05)")
    t.add_argument("--eval-freq", type=whole(0), default=100_000, help="evaluate every N total steps (0: off)")
    t.add_argument("--eval-episodes", type=whole(1), default=50)
    t.add_argument("--checkpoint-freq", type=whole(0), default=500_000, help="checkpoint every N steps (0: off)")
    t.add_argument("--env", default="", help="environment settings (rl.config.EnvConfig fields) as JSON "
                                             "or a JSON file, e.g. '{\"mass_range\": 0.1}'")
    t.add_argument("--fmu", default=None, help="plant FMU (default: build/PlanarQuadrotor.fmu, built if needed)")
    t.add_argument("--native", action="store_true",
                   help="train on the native C plant FMU (same plant, bit-identical, faster)")
    t.add_argument("--vector-env", action="store_true",
                   help="step the environments' FMUs together in one compiled call (rl.vec_env.FMUVecEnv)")
    t.add_argument("--init-policy", default="", help="start the actor from this saved policy folder")
    t.add_argument("--init-velocity-error", action="store_true",
                   help="with --init-policy: the reference-velocity inputs start as minus the velocity inputs")
    t.add_argument("--eval-env", default="", help="evaluation env settings over --env (JSON or a JSON file)")
    t.add_argument("--log-std-init", type=real(-20.0, 2.0), default=-0.5, help="initial log std of the actions")
    t.add_argument("--max-wall-s", type=real(0.0), default=0.0, help="stop training after this wall time (s; 0: none)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--verbose", type=whole(0, 2), default=0)
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("evaluate", help="evaluate a policy through the co-simulation master, beside PD",
                       description="Random-goal evaluation of a trained policy through the co-simulation "
                                   "master on the FMU (evaluation.json) and PD vs PPO step responses.")
    e.add_argument("--policy", default="results/ppo/policy",
                   help="policy folder in the pickle-free format (policy.json + weights.npz; default "
                        "results/ppo/policy, the committed policy, also shipped in the wheel); a "
                        "stable-baselines3 zip is refused: convert it with import-policy --trust")
    e.add_argument("--episodes", type=whole(1), default=100)
    e.add_argument("--seed", type=whole(0, SEED_MAX), default=12345)
    e.add_argument("--out", default=None, help="output folder (default: runs/evaluation)")
    e.add_argument("--fmu", default=None, help="plant FMU (default: the native plant FMU, built if needed; "
                                               "build/PlanarQuadrotor.fmu gives the same records)")
    e.add_argument("--no-plots", action="store_true")
    e.add_argument("--episode-env", default="", help="draw the random episodes with these EnvConfig changes "
                                                     "(JSON), e.g. '{\"mass_range\": 0.15, \"wind_max\": 0.2}'")
    e.set_defaults(func=cmd_evaluate)

    i = sub.add_parser(
        "import-policy", help="convert a stable-baselines3 policy zip (RUNS CODE FROM THE FILE; needs --trust)",
        description="Convert a stable-baselines3 PPO zip into the pickle-free policy format (a folder with "
                    "policy.json and weights.npz) that evaluate and scenarios read. WARNING: a "
                    "stable-baselines3 zip holds cloudpickle payloads; loading it runs code chosen by whoever "
                    "wrote the file. This is the only quadcosim command that loads such a zip, and it refuses "
                    "(exit 2) without --trust. Convert only zips you made yourself or trust. The environment "
                    "settings come from the training config.json beside the zip (or --config). The converted "
                    "network is checked against stable-baselines3's deterministic actions on 1000 random "
                    "observations.")
    i.add_argument("zip", help="stable-baselines3 PPO .zip (with the training config.json beside it)")
    i.add_argument("--out", required=True, help="output policy folder")
    i.add_argument("--config", default=None, help="training config.json (default: beside the zip)")
    i.add_argument("--trust", action="store_true",
                   help="I trust this file: load it with stable-baselines3, which runs code stored in it")
    i.set_defaults(func=cmd_import_policy)


def cmd_train(args):
    from .train import TrainConfig, train

    cfg = TrainConfig(total_timesteps=args.timesteps, n_envs=args.n_envs, seed=args.seed,
                      learning_rate=args.lr, lr_final_fraction=args.lr_final_fraction,
                      eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                      checkpoint_freq=args.checkpoint_freq, env=_json_or_file(args.env),
                      eval_env=_json_or_file(args.eval_env, "--eval-env"), vector_env=args.vector_env,
                      init_policy=args.init_policy, init_velocity_error=args.init_velocity_error,
                      log_std_init=args.log_std_init, max_wall_s=args.max_wall_s)
    command = "quadcosim " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    # no bar into a log file or pipe (SB3's rich bar floods it with carriage returns)
    r = train(cfg, args.out, fmu_path=args.fmu, progress_bar=not args.no_progress and sys.stderr.isatty(),
              command=command,
              verbose=args.verbose, fmu_kind="native" if args.native else "python")
    print(f"trained {r['timesteps']} steps in {r['wall_time_s']:.0f} s ({r['fps']:.0f} steps/s); "
          + (f"best eval success {r['best_success_rate']:.0%}" if r["best_success_rate"] is not None
             else "no evaluation (--eval-freq 0)") + f"; policy: {r['policy']}")
    return 0


def cmd_import_policy(args):
    from .import_policy import import_policy

    r = import_policy(args.zip, args.out, trust=args.trust, config_path=args.config)
    print(f"imported {args.zip} -> {r['policy']} (policy.json + weights.npz); numpy vs stable-baselines3 "
          f"actions on {r['samples']} observations: max |difference| {r['max_abs_diff']:.2e}")
    return 0


def cmd_evaluate(args):
    from cosim.resources import resolve_input

    from .evaluate import evaluate

    report = evaluate(resolve_input(args.policy), episodes=args.episodes, seed=args.seed, out_dir=args.out,
                      fmu_path=args.fmu, plots=not args.no_plots,
                      episode_env=_json_or_file(args.episode_env, "--episode-env"), show_progress=True)
    print(report["summary_text"])
    return 0
