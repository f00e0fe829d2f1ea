"""Residual learning: a learned policy's action added to a classical law's.

With ``training.residual: LAW`` (``python -m train``) the agent does not command the thrust
itself: the env flies ``clip(law(obs) + a, -1, 1)`` (``training.residual_mode: add``, the
default), where ``law`` is one of
:data:`RESIDUAL_LAWS` built for the run's control rate and fed the observations the env emits,
and ``a`` is the agent's action, within ``±training.residual_bound`` (1 by default: full authority;
below 1 the agent corrects the law by at most that fraction of T_max, so that where its
corrections are wrong, outside the conditions it was trained on, the law keeps most of its
authority).  A freshly initialised policy acts near zero, so training starts
from the law's own performance and learns the corrections (residual policy learning: Silver et
al. 2018, arXiv:1812.06298; Johannink et al., ICRA 2019).

With ``training.residual_mode: scale`` the agent's action sets a gain on the law's command
instead: the env flies ``clip((1 + a) law(obs), -1, 1)``, ``a`` within ±1, so a gain from 0 (the
law's thrust cut: a coast, which an added correction can only approach by cancelling a command
it does not see) to 2.  The agent decides how much of the law to fly, never a thrust of its own;
a freshly initialised policy (``a`` near 0) flies the law.  The law reads only the observation,
like the agent, so a residual agent is no more privileged than its law
(``agents.baselines``: ``mpc_wind`` and ``ff_pid`` observe the wind and are not offered).

:class:`ResidualVecEnv` does it during training; ``agents.learned.ModelPolicy`` does the same
sum when the trained agent flies.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.catalogue import baseline_for

NO_RESIDUAL = "none"
# the laws an agent may learn a residual on: those flown without privileged information
RESIDUAL_LAWS = (NO_RESIDUAL, "pd", "pid", "est", "zem", "zem_gated", "flight_law",
                 "flight_law_mission")
RESIDUAL_BOUND_RANGE = (0.05, 1.0)  # allowed training.residual_bound, fractions of T_max
ADD, SCALE = "add", "scale"
RESIDUAL_MODES = (ADD, SCALE)  # training.residual_mode: the agent's action added to, or a gain on


def check_residual(name: str) -> None:
    if name not in RESIDUAL_LAWS:
        raise ValueError(f"training.residual must be one of {list(RESIDUAL_LAWS)}, got {name!r}")


def residual_law(name: str, env_kwargs: dict, arguments: dict | None = None):
    """The law of ``training.residual`` built for the env settings the agent flies (its control
    period) with ``training.residual_parameters`` in place of its defaults (the law the agent
    trained on, when a default has moved since), or None for ``"none"``."""
    check_residual(name)
    if name == NO_RESIDUAL:
        if arguments:
            raise ValueError(f"training.residual_parameters {arguments!r} set a residual law's "
                             f"arguments, but training.residual is {NO_RESIDUAL!r}"[:300])
        return None
    return baseline_for(name, env_kwargs, arguments)


def law_text(name: str, arguments: dict | None = None) -> str:
    """How a residual law reads in descriptions: its name, with its arguments in place of the
    defaults (``training.residual_parameters``) after it: ``flight_law_mission (coast_s 6)``."""
    if not arguments:
        return name
    shown = (f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
             for k, v in sorted(arguments.items()))
    return f"{name} ({', '.join(shown)})"


def check_residual_bound(bound: float) -> None:
    low, high = RESIDUAL_BOUND_RANGE
    if not low <= bound <= high:
        raise ValueError(f"training.residual_bound must be in [{low:g}, {high:g}] (a fraction "
                         f"of T_max), got {bound!r}")


def add_residual(law_actions: np.ndarray, actions: np.ndarray, bound: float = 1.0
                 ) -> np.ndarray:
    """The commanded fraction of T_max: the law's action plus the agent's (within ``±bound``),
    within [-1, 1]."""
    return np.clip(np.asarray(law_actions, dtype=np.float32) + np.clip(actions, -bound, bound),
                   -1.0, 1.0).astype(np.float32)


def check_residual_mode(mode: str) -> None:
    if mode not in RESIDUAL_MODES:
        raise ValueError(f"training.residual_mode must be one of {list(RESIDUAL_MODES)}, got "
                         f"{mode!r}")


def scale_law(law_actions: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The commanded fraction of T_max: the law's action times the gain ``1 + a`` (``a``, the
    agent's action, within ±1: a gain from 0 to 2), within [-1, 1]."""
    gain = 1.0 + np.clip(actions, -1.0, 1.0)
    return np.clip(np.asarray(law_actions, dtype=np.float32) * gain, -1.0, 1.0
                   ).astype(np.float32)


def residual_command(law_actions: np.ndarray, actions: np.ndarray, bound: float = 1.0,
                     mode: str = ADD) -> np.ndarray:
    """The commanded fraction of T_max of a residual agent in ``mode``: :func:`add_residual`
    (within ``±bound``) or :func:`scale_law`."""
    return scale_law(law_actions, actions) if mode == SCALE else add_residual(
        law_actions, actions, bound)


class ResidualVecEnv(VecEnvWrapper):
    """A vector env whose actions are added to ``law``'s (``training.residual``; the law named
    by ``law`` and built for the env settings ``env_kwargs`` it flies, as the trained agent's
    law is: ``agents.catalogue.baseline_for``, with ``arguments``,
    ``training.residual_parameters``, in place of its defaults), its action space
    ``[-bound, bound]`` (``training.residual_bound``), or whose actions set a gain on the
    law's (``mode`` "scale", ``training.residual_mode``; bound 1): each step the law predicts
    from the last observations, its state reset where an episode just began (every env after
    ``reset``, the envs that were done after a step: their observation is the next episode's
    first)."""

    def __init__(self, venv: VecEnv, law: str, env_kwargs: dict, bound: float = 1.0,
                 mode: str = ADD, arguments: dict | None = None) -> None:
        check_residual_bound(bound)
        check_residual_mode(mode)
        if mode == SCALE and bound != 1.0:
            raise ValueError(f"ResidualVecEnv: a gain on the law (mode {SCALE!r}) takes no "
                             f"bound, got bound {bound!r}")
        super().__init__(venv, action_space=spaces.Box(-bound, bound, venv.action_space.shape,
                                                       dtype=np.float32))
        self.bound, self.mode = bound, mode
        self.law = residual_law(law, env_kwargs, arguments)
        if self.law is None:
            raise ValueError(f"ResidualVecEnv needs a law of {list(RESIDUAL_LAWS[1:])}, got "
                             f"{law!r}")
        self._obs = None  # the last observations the law has not acted on yet
        self._state = None
        self._starts = np.ones(self.num_envs, dtype=bool)

    def reset(self):
        obs = self.venv.reset()
        self._obs, self._state = obs, None
        self._starts = np.ones(self.num_envs, dtype=bool)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        if self._obs is None:
            raise RuntimeError("ResidualVecEnv: reset() before step()")
        law_actions, self._state = self.law.predict(self._obs, self._state, self._starts,
                                                    deterministic=True)
        self.venv.step_async(residual_command(law_actions, actions, self.bound, self.mode))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs, self._starts = obs, np.asarray(dones, dtype=bool).copy()
        return obs, rewards, dones, infos
