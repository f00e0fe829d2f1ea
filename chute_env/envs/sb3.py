"""Stable-Baselines3 VecEnv over the native vector env (one batched-kernel call per step).

SB3 expects same-step autoreset with the last observation in ``infos[i]["terminal_observation"]``
and ``"TimeLimit.truncated"``; the native env's SAME_STEP mode gives exactly that.  The final
metrics (miss distance, fuel, ...) are in ``infos[i]`` at the step an episode ends, so
``VecMonitor(info_keywords=...)`` logs them.

``WideActionVecEnv`` lets a policy act on ``[-bound, bound]`` while the env clips to ``[-1, 1]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper

from chute_env.envs.vector import MarsParachuteVectorEnv
from chute_env.validation import check_number

MONITOR_KEYWORDS = ("miss_distance_m", "fuel_kg", "payload_excursion_deg", "is_success")
ACTION_BOUND_RANGE = (1.0, 2.0)  # allowed bounds of WideActionVecEnv


class NativeVecEnv(VecEnv):
    """``NativeVecEnv(num_envs, seed=..., **env_kwargs)``: MarsParachute-v0 for SB3."""

    def __init__(self, num_envs: int = 8, seed: int | None = None, **env_kwargs: Any) -> None:
        self.vector = MarsParachuteVectorEnv(num_envs=num_envs, **env_kwargs)
        super().__init__(num_envs, self.vector.single_observation_space,
                         self.vector.single_action_space)
        self._seed = seed
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        options = [dict(o) for o in self._options if o]
        if options and any(o != options[0] for o in options):
            raise ValueError("NativeVecEnv applies one set of reset options to every sub-env; "
                             "set_options() was given different ones")
        obs, infos = self.vector.reset(seed=self._seed, options=options[0] if options else None)
        self._reset_options()
        self._seed = None  # later resets continue each sub-env's stream
        self.reset_infos = [{"conditions": c} for c in infos["conditions"]]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.vector.step(self._actions)
        dones = terminated | truncated
        out: list[dict] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = infos["final_info"]
            for i in np.flatnonzero(dones):
                info = out[i]
                info["terminal_observation"] = infos["final_obs"][i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                for key, value in final.items():
                    if not key.startswith("_"):
                        info[key] = value[i]
        return obs, rewards.astype(np.float32), dones, out

    def seed(self, seed: int | None = None):
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def close(self) -> None:
        self.vector.close()

    # The slots share one vector env (one settings record, one core): an attribute is the vector
    # env's or a setting (chute_env.envs.core.EnvSettings), answered once per requested index.
    def get_attr(self, attr_name: str, indices=None) -> list:
        vector = self.vector
        value = getattr(vector if hasattr(vector, attr_name) else vector.settings, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        raise AttributeError(f"NativeVecEnv cannot set {attr_name!r} per sub-env: its slots share "
                             f"one vector env; build a new one with the setting instead")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        method = getattr(self.vector, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class WideActionVecEnv(VecEnvWrapper):
    """Declares the action space ``[-bound, bound]`` (bound >= 1) over an env that clips to ±1.

    SAC squashes its actions with tanh, so full thrust (|a| = 1) is a boundary its policy can
    approach but never hold: trained on [-1, 1] it tops out near |a| = 0.985 and flies large
    offsets short of the bang-bang the physics needs.  With a wider declared range the whole
    band |a| >= 1 of the policy output saturates the thruster exactly; the env's own clipping
    to ±Tmax does the rest.  The thrust the vehicle sees is unchanged for |a| <= 1.
    """

    def __init__(self, venv: VecEnv, bound: float) -> None:
        check_number("action bound", bound, *ACTION_BOUND_RANGE)
        wide = np.full(venv.action_space.shape, bound, dtype=np.float32)
        super().__init__(venv, action_space=spaces.Box(-wide, wide, dtype=np.float32))

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self):
        return self.venv.step_wait()
