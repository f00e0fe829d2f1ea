"""Command line of the training pipeline."""

from __future__ import annotations

import argparse
from pathlib import Path

from train.config import CONFIG_DIR, ConfigError, load_config


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m train",
        description="Train a PPO or SAC agent on MarsParachute-v0 into a self-describing run "
                    "folder (config, monitor and evaluation CSVs, best and final model, "
                    "normalisation statistics, checkpoints, TensorBoard logs, learning curve).")
    parser.add_argument("--algo", choices=["ppo", "sac"], required=True,
                        help="algorithm; must match the config's 'algo'")
    parser.add_argument("--config", default=None,
                        help=f"YAML config (default: {CONFIG_DIR}/<algo>.yaml); a bare file "
                             "name is also looked up in that folder")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the policy initialisation and the training episodes")
    parser.add_argument("--timesteps", type=int, default=None,
                        help="total environment steps (overrides training.total_timesteps)")
    parser.add_argument("--out", type=Path, required=True, help="run folder to write")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one config value (YAML syntax), e.g. "
                             "--set algorithm.learning_rate=1.0e-4; repeatable")
    parser.add_argument("--resume", action="store_true",
                        help="continue from the latest checkpoint in --out (after an "
                             "interruption); the total budget stays the same")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def main(argv: list[str] | None = None) -> Path:
    parser = build_parser()
    args = parser.parse_args(argv)
    overrides = list(args.set)
    if args.timesteps is not None:
        overrides.append(f"training.total_timesteps={args.timesteps}")
    try:
        config = load_config(args.config or f"{args.algo}.yaml", overrides)
    except (ConfigError, OSError) as error:
        parser.error(str(error))
    if config.algo != args.algo:
        parser.error(f"--algo {args.algo} does not match the config's algo '{config.algo}'")
    from train.run import train

    out = train(config, args.seed, args.out, resume=args.resume, progress=not args.no_progress,
                argv=argv)
    print(f"run folder: {out}")
    return out
