"""Training-only reward shaping: the separation's margins (``training.separation_shaping``).

A mission fails at an unsafe separation (``chute_env.mission``: the payload's tilt or pitch rate
at the hand-over beyond ``PoweredDescent.separation_attitude_deg`` / ``separation_rate_deg_s``)
however far beyond the limit it is, so the mission reward says nothing about which unsafe
hand-over was nearly safe.  :class:`SeparationShapingVecEnv` adds, at the hand-over step of each
episode, ``-weight * (excess tilt + excess rate)``, each the part beyond its limit as a fraction
of the limit (0 within it), read from the episode's last observation (the payload's tilt, obs[6],
and rate, obs[9]: what the agent itself observes).  A safe separation is not changed, so among
safe hand-overs the mission reward alone ranks; evaluation and model selection fly the env's own
reward.
"""

from __future__ import annotations

import math

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.run_config import MAX_SEPARATION_SHAPING
from chute_env.envs.spec import unscale_observation
from chute_env.validation import check_number

PAYLOAD_TILT, PAYLOAD_RATE = 6, 9  # observation indices (MarsParachute-v0's table)


class SeparationShapingVecEnv(VecEnvWrapper):
    """``venv`` whose reward at the end of an episode carries the separation's shaping, the
    limits those of ``venv``'s own ``powered_descent`` setting."""

    def __init__(self, venv: VecEnv, weight: float) -> None:
        check_number("training.separation_shaping", weight, 0.0, MAX_SEPARATION_SHAPING)
        super().__init__(venv)
        self.weight = float(weight)
        descent = venv.get_attr("settings", [0])[0].powered_descent  # the env's own limits
        self.tilt_limit_rad = math.radians(descent.separation_attitude_deg)
        self.rate_limit_rad_s = math.radians(descent.separation_rate_deg_s)

    def reset(self):
        return self.venv.reset()

    def penalty(self, last_obs: np.ndarray) -> float:
        """The shaping term of one hand-over observation (>= 0)."""
        si = unscale_observation(last_obs)
        tilt, rate = abs(float(si[PAYLOAD_TILT])), abs(float(si[PAYLOAD_RATE]))
        return self.weight * (max(tilt / self.tilt_limit_rad - 1.0, 0.0)
                              + max(rate / self.rate_limit_rad_s - 1.0, 0.0))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        rewards = np.asarray(rewards, dtype=np.float32).copy()
        for i in np.flatnonzero(dones):
            if infos[i].get("TimeLimit.truncated", False):
                continue  # cut off before the hand-over: no separation to shape
            rewards[i] -= self.penalty(infos[i]["terminal_observation"])
        return obs, rewards, dones, infos
