"""Native vector env: N descents integrated by one call of the batched kernel.

``gym.make_vec("MarsParachute-v0", num_envs=N)`` builds it (the registered vector entry point).
Each sub-env keeps its own random stream and conditions exactly as the single env draws them
(sub-env i seeded with seed + i), so sub-env i of a vector env seeded s flies the same episodes
as a single env seeded s + i.  Autoreset mode: SAME_STEP — a finished sub-env is reset inside
the step that ends it; its last observation and final metrics are in ``infos["final_obs"]`` and
``infos["final_info"]`` (masks ``_final_obs`` / ``_final_info``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from chute_env.envs.mars_parachute import STATE_KEYS, MarsParachuteEnv
from chute_env.envs.spec import (
    OBS_INDEX,
    OBS_LIMIT,
    OBS_SCALE,
    PAYLOAD,
    WIND_SCALE,
    crossing,
    observation_offset,
    reward_terms,
)
from chute_env.physics import kernel
from chute_env.physics import layout as L

_THETAS = [b * L.BODY + L.THETA for b in range(L.N_BODIES)]


class MarsParachuteVectorEnv(VectorEnv):
    """N MarsParachute-v0 descents stepped together (keyword arguments as for the single env,
    plus ``max_episode_steps`` and ``threads``; rendering is available on the single env only).

    ``threads``: numba threads the batched kernel spreads the vehicles over.  The default 1 is
    the robust choice on a shared machine (a 2-thread kernel slows down several-fold when another
    process holds one of two cores); 2 doubles throughput on an idle 2-core machine.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 8, max_episode_steps: int | None = None, threads: int = 1,
                 **kwargs) -> None:
        from chute_env import MAX_EPISODE_STEPS

        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if not (isinstance(threads, int) and 1 <= threads <= numba.config.NUMBA_NUM_THREADS):
            raise ValueError(f"threads must be an integer in [1, "
                             f"{numba.config.NUMBA_NUM_THREADS}], got {threads!r}")
        self.threads = threads
        if kwargs.get("render_mode") is not None:
            raise ValueError("the vector env does not render; use the single env for render_mode")
        kwargs.pop("render_mode", None)
        self.max_episode_steps = max_episode_steps or MAX_EPISODE_STEPS
        # The sub-envs draw conditions and set up each episode; the batch arrays are integrated.
        self.envs = [MarsParachuteEnv(**kwargs) for _ in range(num_envs)]
        first = self.envs[0]
        self.num_envs = num_envs
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, num_envs)
        self.action_space = batch_space(first.action_space, num_envs)
        self.render_mode = None
        self.spec = None

        sim = first.sim
        self._dt = first.control_period_s
        self._substeps = first.physics_substeps
        self._physics_dt = sim.dt_s
        self._handover = first.handover_altitude_m
        self._radius = first.success_radius_m
        self._weights = first.reward_weights
        self._cop = first.vehicle.cop_distance_m
        self._aero = sim.aero
        self._obs_offset = observation_offset(self._handover)
        self._inv_scale = 1.0 / OBS_SCALE
        self._observe_wind = first.observe_wind
        self._noise_sigma = first._noise_sigma
        n = num_envs
        self.states = np.zeros((n, L.N_STATE))
        self.params = np.zeros((n, L.N_PARAMS))
        self.wind_params = np.zeros((n, L.N_WIND))
        self.wind_tables = np.zeros((n, 0))  # sized at the first reset (same for every episode)
        self.compression = np.zeros((n, 2))
        self.status = np.zeros(n, dtype=np.int64)
        self.t_s = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)
        self.max_thrust_n = np.zeros(n)
        self.exhaust_speed = np.zeros(n)
        self.impulse_n_s = np.zeros(n)
        self.saturated_s = np.zeros(n)
        self.max_excursion = np.zeros((n, L.N_BODIES))
        self.error_m = np.zeros(n)
        self.wind_m_s = np.zeros(n)
        self.conditions: list[dict] = [{} for _ in range(n)]

    # --- episode ----------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        seeds = _seeds(seed, self.num_envs)
        obs = np.zeros((self.num_envs, *self.single_observation_space.shape), dtype=np.float32)
        for i, env in enumerate(self.envs):
            obs[i] = env.reset(seed=seeds[i], options=options)[0]
            self._load(i)
        self._update_wind()
        infos = {"conditions": np.array(self.conditions, dtype=object),
                 "_conditions": np.ones(self.num_envs, dtype=bool)}
        return obs, infos

    def reset_at(self, index: int, *, seed: int | None = None,
                 options: dict | None = None) -> np.ndarray:
        """Start a new episode in sub-env ``index`` only (its own seed and conditions, e.g. one
        episode of a scenario suite); returns that sub-env's first observation."""
        obs, _ = self.envs[index].reset(seed=seed, options=options)
        self._load(index)
        self._update_wind()
        return obs

    def _load(self, i: int) -> None:
        """Copy sub-env i's freshly reset episode into row i of the batch."""
        env, sim = self.envs[i], self.envs[i].sim
        if self.wind_tables.shape[1] != sim.wind_table.size:
            self.wind_tables = np.zeros((self.num_envs, sim.wind_table.size))
        self.states[i], self.params[i] = sim.state, sim.params
        self.wind_params[i], self.wind_tables[i] = sim.wind_params, sim.wind_table
        self.compression[i] = -np.inf
        self.t_s[i], self.steps[i] = 0.0, 0
        self.max_thrust_n[i] = sim.vehicle.thrusters.max_thrust_n
        self.exhaust_speed[i] = env._exhaust_speed
        self.impulse_n_s[i] = self.saturated_s[i] = 0.0
        self.max_excursion[i] = 0.0
        self.error_m[i] = abs(env.conditions["offset_m"])
        self.conditions[i] = env.conditions

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"actions must be finite (values in [-1, 1], clipped), "
                             f"got {actions!r}")
        a = np.clip(a, -1.0, 1.0)
        thrust = a * self.max_thrust_n
        before = self.states.copy()
        numba.set_num_threads(self.threads)
        kernel.integrate_batch(kernel.MULTIBODY, self.states, self.params, self._aero,
                               self.wind_params, self.wind_tables, thrust, self.t_s,
                               self._physics_dt, self._substeps, self.compression, self.status)
        dt = self._dt
        self.t_s += dt
        self.steps += 1
        self.impulse_n_s += np.abs(thrust) * dt
        self.saturated_s += (np.abs(a) >= 1.0) * dt
        deviation = (self.states[:, _THETAS] + 1.5 * math.pi) % (2.0 * math.pi) - math.pi
        attitude = deviation[:, 0] ** 2 + deviation[:, 1] ** 2 + deviation[:, 2] ** 2
        np.maximum(self.max_excursion, np.abs(deviation), out=self.max_excursion)

        terminated = self.states[:, PAYLOAD + L.Z] <= self._handover
        failed = self.status != kernel.OK
        terminated &= ~failed
        truncated = failed | (self.steps >= self.max_episode_steps) & ~terminated
        y_cross, vy_cross = crossing(before, self.states, self._handover)
        y = np.where(terminated, y_cross, self.states[:, PAYLOAD + L.Y])
        vy = np.where(terminated, vy_cross, self.states[:, PAYLOAD + L.VY])
        error = np.abs(y)
        success = terminated & (error <= self._radius)
        terms = reward_terms(self._weights, self.error_m, error, np.abs(thrust) * dt,
                             self.exhaust_speed, attitude * dt,
                             terminated, vy, success)
        if failed.any():  # the state after a divergence says nothing: no reward for it
            terms = {key: np.where(failed, 0.0, value) for key, value in terms.items()}
        rewards = sum(terms.values())
        self.error_m = error
        self._update_wind()
        obs = self._observations()
        view = self.states.reshape(self.num_envs, L.N_BODIES, L.BODY)
        infos = {"t_s": self.t_s.copy(), "thrust_n": thrust, "wind_m_s": self.wind_m_s.copy(),
                 "state": {key: view[:, :, k].copy() for k, key in enumerate(STATE_KEYS)},
                 "reward_terms": terms}
        done = terminated | truncated
        if done.any():
            infos["final_obs"], infos["_final_obs"] = obs.copy(), done
            infos["final_info"] = self._final_info(y, vy, success, failed, done)
            infos["_final_info"] = done
            # the new episodes' first observations come from the sub-envs' own resets, as in
            # the single env (one navigation-noise draw each)
            for i in np.flatnonzero(done):
                obs[i] = self.envs[i].reset()[0]
                self._load(int(i))
            self._update_wind()
            infos["conditions"] = np.array(self.conditions, dtype=object)
            infos["_conditions"] = done
        return obs, rewards, terminated, truncated, infos

    # --- helpers ----------------------------------------------------------------------------
    def _update_wind(self) -> None:
        s = self.states
        z = s[:, L.Z] - self._cop * np.sin(s[:, L.THETA])  # canopy force point
        kernel.wind_speed_batch(self.wind_params, self.wind_tables, z, self.t_s, self.wind_m_s)

    def _observations(self) -> np.ndarray:
        x = self.states[:, OBS_INDEX] + self._obs_offset
        if self._noise_sigma is not None:
            for i, env in enumerate(self.envs):
                x[i] += env._noise_rng.standard_normal(x.shape[1]) * self._noise_sigma
        x *= self._inv_scale
        if self._observe_wind:
            x = np.column_stack([x, self.wind_m_s / WIND_SCALE])
        return np.clip(x, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)

    def _final_info(self, y, vy, success, failed, done) -> dict:
        values = {"miss_distance_m": np.abs(y), "final_offset_m": y.copy(),
                  "lateral_speed_m_s": vy.copy(),
                  "impulse_n_s": self.impulse_n_s.copy(),
                  "fuel_kg": self.impulse_n_s / self.exhaust_speed,
                  "saturated_time_s": self.saturated_s.copy(), "is_success": success.copy(),
                  "numerical_failure": failed,
                  "max_attitude_excursion_deg": np.degrees(self.max_excursion),
                  "payload_excursion_deg": np.degrees(self.max_excursion[:, 2]),
                  "riser_compression_m": self.compression.clip(0.0),
                  "conditions": np.array(self.conditions, dtype=object)}
        info = {}
        for key, value in values.items():
            info[key], info["_" + key] = value, done
        return info

    def close_extras(self, **kwargs) -> None:
        for env in self.envs:
            env.close()


def _seeds(seed, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be None, an int or a list of {n} seeds, got {seed!r}")
    return seeds
