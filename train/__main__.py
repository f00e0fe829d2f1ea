"""python -m train: one PPO or SAC run on MarsParachute-v0 (see train/cli.py)."""

from train.cli import main

main()
