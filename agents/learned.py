"""Learned agents: a PPO or SAC policy loaded from its run folder with its normalisation.

``LearnedAgent(run_dir)`` answers the same ``predict(observation, state, episode_start,
deterministic)`` as the classical baselines; it normalises raw env observations with the
VecNormalize statistics saved beside the model, so evaluation code passes raw observations to
every policy alike; its actions are clipped to the env's [-1, 1] like theirs.  ``env_kwargs``
are the env settings the agent was trained with.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import yaml
from stable_baselines3 import PPO, SAC

ALGORITHMS = {"ppo": PPO, "sac": SAC}
PRETRAINED_DIR = Path(__file__).parent / "pretrained"


class LearnedAgent:
    def __init__(self, run_dir: str | Path, model: str = "best") -> None:
        run_dir = Path(run_dir)
        if model not in ("best", "final"):
            raise ValueError(f"model must be 'best' or 'final', got {model!r}")
        config_path = run_dir / "config.yaml"
        if not config_path.exists():
            raise FileNotFoundError(f"{run_dir} is not a run folder (no config.yaml)")
        self.config = yaml.safe_load(config_path.read_text())
        self.algo = self.config["algo"]
        model_path = run_dir / f"{model}_model.zip"
        stats_path = run_dir / ("best_vecnormalize.pkl" if model == "best" else "vecnormalize.pkl")
        if not model_path.exists():
            raise FileNotFoundError(f"no {model_path.name} in {run_dir}")
        self.model = ALGORITHMS[self.algo].load(model_path, device="cpu")
        self.normalizer = None
        if stats_path.exists():
            with open(stats_path, "rb") as handle:
                self.normalizer = pickle.load(handle)
            self.normalizer.training = False
        self.run_dir = run_dir
        self.name = run_dir.name

    @property
    def env_kwargs(self) -> dict:
        """Keyword arguments of MarsParachute-v0 the agent was trained with."""
        env = dict(self.config["env"])
        env.pop("num_envs", None)
        for key in ("reward_weights", "navigation_noise"):
            env[key] = env.get(key) or None
        return env

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        if self.normalizer is not None and self.normalizer.norm_obs:
            obs = self.normalizer.normalize_obs(obs)
        actions, _ = self.model.predict(obs, deterministic=deterministic)
        # a policy trained with training.action_bound > 1 acts beyond ±1; the env would clip
        # it, and clipping here keeps every agent's predict() within the env's action space
        return np.clip(actions, -1.0, 1.0), state


def pretrained(name: str) -> LearnedAgent:
    """A shipped agent by name: ``ppo`` or ``sac`` (folders under agents/pretrained/)."""
    path = PRETRAINED_DIR / name
    if not path.exists():
        available = sorted(p.name for p in PRETRAINED_DIR.glob("*") if p.is_dir())
        raise ValueError(f"no pretrained agent {name!r}; available: {available}")
    return LearnedAgent(path)
