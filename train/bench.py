"""python -m train.bench: the training speed of configs, measured side by side in one process.

    python -m train.bench [--configs sac.yaml,sac_small.yaml] [--steps N] [--seed S]

Each config's model is built as ``python -m train`` builds it (its env settings and wrappers,
VecNormalize, torch threads) and warmed up: an off-policy algorithm to its ``learning_starts``,
so that every timed step updates the networks; an on-policy one for one rollout.  Then it
trains ``--steps`` more environment steps.  Printed: environment steps per second, the ratio to
the first config's, and the wall time its ``training.total_timesteps`` would take at that
rate.  Nothing is written; the figures depend on what else runs on the cores, hence the ratio.
"""

from __future__ import annotations

import argparse
import time

from agents.run_config import OFF_POLICY, Config
from eval.commandline import UsageError, check_range, command_main, description
from eval.options import whole_number
from train.cli import SEED_RANGE
from train.config import load_config

PROG = "python -m train.bench"
DEFAULT_CONFIGS = "sac.yaml,sac_small.yaml"
STEPS_RANGE = (1, 1_000_000)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__))
    parser.add_argument("--configs", default=DEFAULT_CONFIGS,
                        help="comma-separated training configs (a bare file name, ppo.yaml, "
                             "is looked up in train/configs/); the first is the baseline. "
                             "Default: "
                             f"{DEFAULT_CONFIGS}")
    parser.add_argument("--steps", type=whole_number, default=2000,
                        help="timed environment steps per config, after its warm-up, in "
                             f"[{STEPS_RANGE[0]}, {STEPS_RANGE[1]:,}] (default: 2000)")
    parser.add_argument("--seed", type=whole_number, default=0,
                        help=f"seed of every model and env, in [{SEED_RANGE[0]}, "
                             f"{SEED_RANGE[1]}] (default: 0)")
    return parser


def throughput(config: Config, steps: int, seed: int) -> float:
    """Environment steps per second of ``config``'s training, past its warm-up."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    from chute_env.envs.sb3 import NativeVecEnv
    from train.run import new_model, training_env

    set_random_seed(seed)
    torch.set_num_threads(config.training.torch_threads)
    env = training_env(NativeVecEnv(config.env.num_envs, seed=seed, **config.env_kwargs()),
                       config)
    model = new_model(config, env, seed)
    try:
        # SB3's default learning_starts is 100; one step of PPO's learn() is a whole rollout
        model.learn(config.algorithm.get("learning_starts", 100) if config.algo in OFF_POLICY
                    else 1)
        done, start = model.num_timesteps, time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        return (model.num_timesteps - done) / (time.perf_counter() - start)
    finally:
        model.get_env().close()


def checked(args: argparse.Namespace) -> tuple[list[tuple[str, Config]]]:
    """The configs by name, after every argument is checked (before any training)."""
    check_range("--steps", args.steps, *STEPS_RANGE)
    check_range("--seed", args.seed, *SEED_RANGE)
    names = [name.strip() for name in args.configs.split(",")]
    if "" in names:
        raise UsageError(f"--configs must be comma-separated config names, got "
                         f"{args.configs!r}")
    return ([(name, load_config(name)) for name in names],)


def measure(configs: list[tuple[str, Config]], args: argparse.Namespace,
            command: str) -> list[float]:
    """Print each config's rate, its ratio to the first's and its budget's wall time."""
    rates: list[float] = []
    width = max(24, *(len(name) for name, _ in configs))  # the longest name keeps its column
    print(f"{'config':{width}s} {'env steps/s':>12s} {'ratio':>6s}  wall time of its budget")
    for name, config in configs:
        rate = throughput(config, args.steps, args.seed)
        rates.append(rate)
        budget = config.training.total_timesteps
        print(f"{name:{width}s} {rate:12.1f} {rate / rates[0]:6.2f}  "
              f"{budget / rate / 60:.0f} min for {budget:,} steps", flush=True)
    return rates


def main(argv: list[str] | None = None) -> list[float]:
    return command_main(PROG, build_parser(), argv, checked, measure,
                        lambda args: "nothing was written")


if __name__ == "__main__":
    main()
