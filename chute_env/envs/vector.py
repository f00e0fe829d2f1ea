"""Native vector env: N descents stepped by one call of the compiled episode bookkeeping.

``gym.make_vec("MarsParachute-v0", num_envs=N)`` builds it (the registered vector entry point).
It holds N slots of one :class:`~chute_env.envs.core.Descents` (the same core the single env
steps with one slot) and N random streams, slot i seeded with seed + i, so slot i of a vector env
seeded s flies the same episodes as a single env seeded s + i, bit for bit.  Autoreset mode:
SAME_STEP -- a finished slot is reset inside the step that ends it; its last observation and
final metrics are in ``infos["final_obs"]`` and ``infos["final_info"]`` (masks ``_final_obs`` /
``_final_info``), the new episodes' conditions in ``infos["conditions"]`` (mask
``_conditions``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from chute_env.distributions import draw_conditions
from chute_env.envs.core import (
    MAX_TIME_LIMIT_S,
    Descents,
    check_slots,
    check_threads,
    env_settings,
)
from chute_env.envs.spec import OBS_LIMIT, real_actions
from chute_env.hardware import FLIGHT_NAVIGATION
from chute_env.physics import episode as E
from chute_env.record import Conditions
from chute_env.validation import (
    check_number,
    check_seed,
)


class MarsParachuteVectorEnv(VectorEnv):
    """N MarsParachute-v0 descents stepped together (keyword arguments as for the single env,
    plus ``max_episode_steps`` and ``threads``; rendering is available on the single env only).

    ``num_envs``: at most what fits in ``MEMORY_SHARE`` of this machine's memory
    (``chute_env.validation.ENV_BYTES`` each), else ValueError naming that maximum.
    ``max_episode_steps``: a time limit in control steps instead of ``time_limit_s``.
    ``threads``: numba threads the vehicles are spread over (``Descents``).  The default 1 starts
    no thread pool (two trainings side by side on 2 cores ran 5 x slower each with one); 2 or
    more run numba's parallel loop (the same episodes bit for bit), whose threads sleep between
    steps: faster on idle cores, about as fast as 1 thread beside busy processes.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 8, max_episode_steps: int | None = None, threads: int = 1,
                 **kwargs) -> None:
        num_envs = check_slots("num_envs", num_envs)
        threads = check_threads(threads)
        if kwargs.pop("render_mode", None) is not None:
            raise ValueError("the vector env does not render; use the single env for render_mode")
        settings = env_settings(**kwargs)
        if max_episode_steps is not None:  # the time limit in control steps
            if "time_limit_s" in kwargs:
                raise ValueError("give max_episode_steps or time_limit_s, not both (each is the "
                                 "time limit)")
            most = int(round(MAX_TIME_LIMIT_S / settings.control_period_s))
            steps = check_number("max_episode_steps", max_episode_steps, 1, most, integer=True)
            settings = env_settings(**{**kwargs, "time_limit_s":
                                       steps * settings.control_period_s})
        self.settings = settings
        self.threads = threads
        self.num_envs = num_envs
        self.max_episode_steps = settings.max_steps
        self.control_period_s = settings.control_period_s
        self.single_observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT,
                                                   (settings.observation_size,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None
        self.spec = None
        self.core = Descents(settings, num_envs, threads)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._actions = np.zeros(num_envs)
        self._started = False

    @property
    def conditions(self) -> list[Conditions | None]:
        """Each slot's current episode conditions."""
        return list(self.core.conditions)

    @property
    def states(self) -> np.ndarray:
        """The slots' multibody states (N, 18) (read-only view)."""
        view = self.core.states.view()
        view.flags.writeable = False
        return view

    @property
    def t_s(self) -> np.ndarray:
        """Each slot's episode time [s] (a copy)."""
        return self.core.book[:, E.T_S].copy()

    @property
    def wind_m_s(self) -> np.ndarray:
        """Each slot's wind at the canopy force point [m/s] (a copy)."""
        return self.core.book[:, E.WIND_M_S].copy()

    # --- episode ----------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        seeds = _seeds(seed, self.num_envs)
        self._started = False  # a refused reset leaves no episodes to step
        for i in range(self.num_envs):
            self._start(i, seeds[i], options)
        self._started = True
        return self.core.obs.copy(), self._conditions_info(np.ones(self.num_envs, dtype=bool))

    def reset_at(self, index: int, *, seed: int | None = None,
                 options: dict | Conditions | None = None) -> np.ndarray:
        """Start a new episode in slot ``index`` only (its own seed and conditions, e.g. one
        episode of a scenario suite); returns that slot's first observation."""
        if not (isinstance(index, (int, np.integer)) and not isinstance(index, bool)
                and 0 <= index < self.num_envs):
            raise ValueError(f"index must be an integer in [0, {self.num_envs - 1}], got "
                             f"{index!r}"[:300])
        if not self._started:
            raise ResetNeeded("reset() the vector env before reset_at()")
        index = int(index)
        self._start(index, check_seed("seed", seed), options)
        return self.core.obs[index].copy()

    def _start(self, i: int, seed: int | None, options) -> None:
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        drawn = draw_conditions(self._rngs[i], self.settings.randomization)
        self.core.load(i, drawn if options is None else Conditions.from_dict(options, drawn))

    def step(self, actions):
        if not self._started:
            raise ResetNeeded("step() needs reset() first")
        np.clip(real_actions(actions, self.num_envs), -1.0, 1.0, out=self._actions)
        core = self.core
        core.step(self._actions)
        terminated = core.outcome[:, E.TERMINATED].copy()
        truncated = core.outcome[:, E.TRUNCATED].copy()
        rewards = core.rewards
        infos = core.step_info()
        infos["reward_terms"] = {name: core.terms[:, k].copy()
                                 for k, name in enumerate(E.TERM_NAMES)}
        if self.settings.navigation in FLIGHT_NAVIGATION:
            infos["navigation_error"] = core.navigation_error.copy()
        obs = core.obs.copy()
        done = terminated | truncated
        if done.any():
            infos["final_obs"], infos["_final_obs"] = obs.copy(), done
            final = core.final_metrics()
            final["conditions"] = _dicts(final["conditions"], done)
            infos["final_info"] = {**final, **{"_" + key: done for key in final}}
            infos["_final_info"] = done
            for i in np.flatnonzero(done):
                self._start(int(i), None, None)
            obs = core.obs.copy()
            infos.update(self._conditions_info(done))
        return obs, rewards, terminated, truncated, infos

    def _conditions_info(self, mask: np.ndarray) -> dict:
        return {"conditions": _dicts(self.core.conditions, mask), "_conditions": mask}


def _dicts(conditions: list, mask: np.ndarray) -> np.ndarray:
    """The dict form of the masked slots' conditions (None where the mask is False)."""
    out = np.full(len(conditions), None, dtype=object)
    for i in np.flatnonzero(mask):
        out[i] = conditions[i].to_dict()
    return out


def _seeds(seed, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        first = int(seed)
        check_seed("seed", first)
        return [first + i for i in range(n)]
    try:  # a float, a bool or a string is no list of seeds
        seeds = None if isinstance(seed, (str, bytes)) else list(seed)
    except TypeError:
        seeds = None
    if seeds is None or len(seeds) != n:
        raise ValueError(f"seed must be None, an int or a list of {n} seeds, got {seed!r}"[:300])
    return [check_seed(f"seed[{i}]", one) for i, one in enumerate(seeds)]
