"""MarsParachute-v0: guided parachute descent on Mars with lateral backshell thrust."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from chute_env.conditions import (
    Randomization,
    draw_conditions,
    merge_conditions,
    resolve_randomization,
    wind_field,
)
from chute_env.envs.spec import (
    OBS_INDEX,
    OBS_LIMIT,
    OBS_SCALE,
    OBSERVATION_TABLE,
    PAYLOAD,
    WIND_SCALE,
    NavigationNoise,
    RewardWeights,
    coerce,
    crossing,
    observation_offset,
    reward_terms,
)
from chute_env.params import STANDARD_GRAVITY_M_S2, Dispersion, Vehicle
from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.simulator import STABILITY_MARGIN, Simulator, default_step_s, initial_state

MAX_EPISODE_STEPS = 2000  # the registered time limit: 200 s at the default 10 Hz

BODY_NAMES = ("parachute", "backshell", "payload")
STATE_KEYS = ("y_m", "z_m", "theta_rad", "vy_m_s", "vz_m_s", "omega_rad_s")
WIND_TABLE_MARGIN_M = 500.0


class MarsParachuteEnv(gym.Env):
    """
    ## Description
    A Mars Pathfinder-class spacecraft descends under its disk-gap-band parachute from 6000 m to
    the hand-over to powered descent at 1000 m.  It is simulated as the planar 9-DOF multibody of
    Trovarelli & Mooij (AIAA 2019-0665): parachute, backshell and payload are rigid bodies joined by
    spring risers (5 m / 5 m, the closed-loop reference vehicle of the paper's Table 6), with the
    NASA Glenn Mars atmosphere, canopy added mass, and horizontal winds, shear, gusts and
    turbulence.  The agent commands the lateral thrust of hydrazine thrusters on the backshell to
    bring the payload over the target at y = 0 (pinpoint landing: within 100 m).

    ## Action Space
    `Box(-1, 1, (1,), float32)`: lateral thrust as a fraction of T_max = 500 N, perpendicular to the
    backshell axis; positive pushes the backshell toward +y when it hangs vertically.  Out-of-range
    actions are clipped; a NaN or infinite action raises `ValueError`.  The thrust is held for one
    control period (default 0.1 s, `control_rate_hz=10`); the physics integrates it with fixed-step
    RK4 in `physics_substeps` substeps chosen from the stiffest riser mode.

    ## Observation Space
    `Box(-10, 10, (10,), float32)` (11 with `observe_wind=True`): each quantity divided by its
    scale.

    | index | observation                                        | unit  | scale |
    |-------|----------------------------------------------------|-------|-------|
    | 0     | payload lateral position relative to the target   | m     | 1000  |
    | 1     | payload lateral velocity                           | m/s   | 20    |
    | 2     | payload altitude above the hand-over altitude      | m     | 5000  |
    | 3     | payload vertical velocity (negative: descending)   | m/s   | 100   |
    | 4-6   | attitude from vertical, theta + 90 deg (pc, bs, pl)| rad   | 0.5   |
    | 7-9   | pitch rates (pc, bs, pl)                           | rad/s | 2     |
    | 10    | wind at the canopy force point (`observe_wind`)    | m/s   | 20    |

    Optional navigation noise (`navigation_noise`: 1-sigma position, velocity, attitude, rate) is
    added before scaling, drawn from a stream seeded per episode.  The wind is not observed unless
    `observe_wind=True`.  `chute_env.envs.spec.unscale_observation` returns SI units.

    ## Rewards
    Each term is reported in `info["reward_terms"]`; the weights are `reward_weights`
    (`RewardWeights` or a dict):
    - `progress`: +w per 100 m of lateral error removed during the step (dense; telescopes to the
      total error removed over the episode);
    - `propellant`: -w per kg of propellant used (impulse / (Isp g0));
    - `attitude`: -w per rad^2 s of attitude excursion from vertical, summed over the bodies;
    - at the last step: `miss` -w per 100 m of miss distance at the hand-over altitude,
      `lateral_speed` -w per m/s of payload lateral speed there, and `success` +w when the miss
      distance is within 100 m.

    ## Starting State
    All bodies hang vertically and move straight down at 100 m/s with the canopy at 6000 m, risers
    unstretched (Table 6), displaced laterally by the episode's initial offset.  The episode's
    conditions (offset, wind, shear, gust, turbulence, dispersions of density, canopy aerodynamics,
    masses, thrust and Isp) are drawn at reset from `randomization` (a preset name: `nominal`,
    `paper`, `train` (default), `stress`; or a `Randomization`), or set by `reset(options=...)`
    with the keys of `info["conditions"]` (see `chute_env.conditions`); `{"nominal": True}` makes
    every condition not given explicitly nominal.

    ## Episode End
    Termination: the payload reaches the hand-over altitude (1000 m).  Truncation: the time limit
    (`max_episode_steps=2000`, 200 s at the default rate) or a numerical failure
    (`info["numerical_failure"]`; the last finite state is returned, never NaN, and the step's
    reward is 0).  With another `max_episode_steps` given to `gym.make`,
    `env.unwrapped.episode_metrics()` returns the final metrics at truncation.

    `info` at every step: `state` (arrays ordered parachute, backshell, payload: `y_m`, `z_m`,
    `theta_rad`, `vy_m_s`, `vz_m_s`, `omega_rad_s`), `t_s`, `thrust_n`, `wind_m_s` (at the canopy
    force point, where the aerodynamics take it), `reward_terms`; at reset also `conditions`.  At
    the final step also: `miss_distance_m` and `final_offset_m` (payload |y| and y, linearly
    interpolated to the hand-over altitude within the last step), `lateral_speed_m_s` (signed
    payload vy, interpolated alike), `impulse_n_s`, `fuel_kg`, `max_attitude_excursion_deg` (per
    body, max |theta + 90 deg| over the control steps), `payload_excursion_deg`,
    `saturated_time_s`, `is_success`, `numerical_failure`, `riser_compression_m` (largest
    shortening of each riser below its nominal length; > 0: the bilateral spring was compressed)
    and `conditions`.

    ## Arguments
    `gym.make("MarsParachute-v0", randomization="train", control_rate_hz=10.0, physics_dt_s=None,
    vehicle=None, canopy_altitude_m=6000.0, descent_speed_m_s=100.0, handover_altitude_m=1000.0,
    success_radius_m=100.0, observe_wind=False, navigation_noise=None, reward_weights=None,
    render_mode=None)`.

    ## Version History
    - v0: initial release (multibody of AIAA 2019-0665, force-point airspeed, 10 Hz control).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(self, randomization: str | Randomization | None = "train",
                 control_rate_hz: float = 10.0, physics_dt_s: float | None = None,
                 vehicle: Vehicle | None = None, canopy_altitude_m: float = 6000.0,
                 descent_speed_m_s: float = 100.0, handover_altitude_m: float = 1000.0,
                 success_radius_m: float = 100.0, observe_wind: bool = False,
                 navigation_noise: NavigationNoise | dict | None = None,
                 reward_weights: RewardWeights | dict | None = None,
                 render_mode: str | None = None) -> None:
        self.randomization = resolve_randomization(randomization)
        _positive("control_rate_hz", control_rate_hz, 0.1, 1000.0)
        _positive("canopy_altitude_m", canopy_altitude_m, 1000.0, 20000.0)
        _positive("descent_speed_m_s", descent_speed_m_s, 0.0, 1000.0)
        _positive("handover_altitude_m", handover_altitude_m, 0.0, canopy_altitude_m - 100.0)
        _positive("success_radius_m", success_radius_m, 0.0, 10000.0)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        if not isinstance(observe_wind, bool):
            raise ValueError(f"observe_wind must be True or False, got {observe_wind!r}")
        self.vehicle = vehicle or Vehicle()
        self.control_period_s = 1.0 / control_rate_hz
        if physics_dt_s is None:
            dt, substeps = default_step_s(self.vehicle, self.control_period_s)
        else:
            _positive("physics_dt_s", physics_dt_s, 1e-6, self.control_period_s)
            substeps = round(self.control_period_s / physics_dt_s)
            if abs(substeps * physics_dt_s - self.control_period_s) > 1e-9:
                raise ValueError(f"physics_dt_s must divide the control period "
                                 f"{self.control_period_s} s into an integer number of steps, "
                                 f"got {physics_dt_s!r}")
            dt = physics_dt_s
        try:
            self.sim = Simulator(self.vehicle, dt_s=dt)
        except ValueError as error:
            raise ValueError(f"physics_dt_s: {error}") from None
        self.physics_substeps = substeps
        self.canopy_altitude_m = float(canopy_altitude_m)
        self.descent_speed_m_s = float(descent_speed_m_s)
        self.handover_altitude_m = float(handover_altitude_m)
        self.success_radius_m = float(success_radius_m)
        self.observe_wind = observe_wind
        self.navigation_noise = coerce(NavigationNoise, navigation_noise, "navigation_noise")
        self.reward_weights = coerce(RewardWeights, reward_weights, "reward_weights")
        self.render_mode = render_mode
        self._renderer = None

        size = len(OBSERVATION_TABLE) + int(observe_wind)
        self.observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._inv_scale = 1.0 / OBS_SCALE
        self._obs_offset = observation_offset(self.handover_altitude_m)
        self._noise_sigma = self.navigation_noise.sigma() if self.navigation_noise.enabled else None
        self.conditions: dict = {}

    # --- episode ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        drawn = draw_conditions(self.np_random, self.randomization)
        c = merge_conditions(drawn, options)
        self.conditions = c
        sim = self.sim
        sim.set_dispersion(Dispersion(**c["dispersion"]))
        turbulence = c["turbulence"]
        turbulence_rng = (np.random.default_rng(turbulence["seed"])
                          if turbulence is not None and "seed" in turbulence else None)
        sim.set_wind(wind_field(c, self.handover_altitude_m), turbulence_rng,
                     max(0.0, self.handover_altitude_m - WIND_TABLE_MARGIN_M),
                     self.canopy_altitude_m + WIND_TABLE_MARGIN_M)
        sim.reset(initial_state(self.vehicle, self.canopy_altitude_m, self.descent_speed_m_s,
                                c["offset_m"]))
        self._noise_rng = np.random.default_rng(c["noise_seed"])
        self._max_thrust_n = sim.vehicle.thrusters.max_thrust_n
        self._exhaust_speed = sim.vehicle.thrusters.isp_s * STANDARD_GRAVITY_M_S2
        self._impulse = 0.0
        self._saturated_s = 0.0
        self._max_excursion = [0.0] * L.N_BODIES
        self._error_m = abs(c["offset_m"])
        self._thrust_n = 0.0
        self._steps = 0
        self._last = (c["offset_m"], 0.0, False, False)
        info = self._step_info(0.0)
        info["conditions"] = c
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, action):
        a = _action_value(action)
        thrust = a * self._max_thrust_n
        sim = self.sim
        before = sim.state.tolist()
        status = kernel.integrate(kernel.MULTIBODY, sim.state, sim.params, sim.aero,
                                  sim.wind_params, sim.wind_table, thrust, sim.t_s, sim.dt_s,
                                  self.physics_substeps, sim.compression_m)
        dt = self.control_period_s
        sim.t_s += dt
        self._thrust_n = thrust
        step_impulse = abs(thrust) * dt
        self._impulse += step_impulse
        if abs(a) >= 1.0:
            self._saturated_s += dt
        s = sim.state.tolist()
        deviation = (_from_vertical(s[L.THETA]), _from_vertical(s[L.BODY + L.THETA]),
                     _from_vertical(s[PAYLOAD + L.THETA]))
        exc = self._max_excursion
        self._max_excursion = [max(e, abs(d)) for e, d in zip(exc, deviation)]

        y, z, vy = s[PAYLOAD + L.Y], s[PAYLOAD + L.Z], s[PAYLOAD + L.VY]
        self._steps += 1
        failed = status != kernel.OK
        terminated = z <= self.handover_altitude_m and not failed
        truncated = failed
        # The registered time limit truncates outside the env (TimeLimit); the final metrics
        # come with that step.  A gym.make(max_episode_steps=...) override is not visible here:
        # episode_metrics() gives them at any step.
        at_time_limit = self._steps == MAX_EPISODE_STEPS
        if terminated:
            y, vy = (float(v) for v in crossing(before, s, self.handover_altitude_m))
        error = abs(y)
        success = bool(terminated and error <= self.success_radius_m)
        terms = reward_terms(self.reward_weights, self._error_m, error, step_impulse,
                             self._exhaust_speed,
                             (deviation[0] ** 2 + deviation[1] ** 2 + deviation[2] ** 2) * dt,
                             terminated, vy, success)
        if failed:  # the state after a divergence says nothing: no reward for it
            terms = dict.fromkeys(terms, 0.0)
        self._error_m = error
        info = self._step_info(thrust)
        self._last = (y, vy, success, failed)
        if terminated or truncated or at_time_limit:
            info.update(self.episode_metrics())
        info["reward_terms"] = terms
        if self.render_mode == "human":
            self.render()
        return self._observation(), sum(terms.values()), terminated, truncated, info

    # --- helpers ----------------------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        x = self.sim.state[OBS_INDEX] + self._obs_offset
        if self._noise_sigma is not None:
            x += self._noise_rng.standard_normal(x.size) * self._noise_sigma
        x *= self._inv_scale
        if self.observe_wind:
            x = np.append(x, self._wind / WIND_SCALE)
        return np.minimum(np.maximum(x, -OBS_LIMIT), OBS_LIMIT).astype(np.float32)

    def _wind_m_s(self) -> float:
        s = self.sim.state
        canopy_force_point = s[L.Z] - self.vehicle.cop_distance_m * math.sin(s[L.THETA])
        return self.sim.wind_at(canopy_force_point)

    def _step_info(self, thrust_n: float) -> dict[str, Any]:
        self._wind = self._wind_m_s()
        bodies = self.sim.state.reshape(L.N_BODIES, L.BODY)
        return {"state": dict(zip(STATE_KEYS, bodies.T.copy())),
                "t_s": self.sim.t_s, "thrust_n": thrust_n, "wind_m_s": self._wind}

    def episode_metrics(self) -> dict[str, Any]:
        """The final-step metrics of the episode so far (what the last step's info holds when
        the episode ends)."""
        offset_m, lateral_speed_m_s, success, failed = self._last
        return {"miss_distance_m": abs(float(offset_m)), "final_offset_m": float(offset_m),
                "lateral_speed_m_s": float(lateral_speed_m_s),
                "impulse_n_s": self._impulse, "fuel_kg": self._impulse / self._exhaust_speed,
                "max_attitude_excursion_deg": np.degrees(self._max_excursion),
                "payload_excursion_deg": math.degrees(self._max_excursion[2]),
                "saturated_time_s": self._saturated_s, "is_success": success,
                "riser_compression_m": self.sim.compression_m.clip(0.0).copy(),
                "numerical_failure": failed, "conditions": self.conditions}

    # --- rendering --------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode="
                            "'rgb_array' or 'human' to gym.make")
            return None
        from chute_env.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.vehicle)
        frame = self._renderer.draw(self.sim.state, self._thrust_n, self._max_thrust_n,
                                    self._wind, self.handover_altitude_m, self.sim.t_s)
        if self.render_mode == "human":
            self._renderer.show(frame, self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _from_vertical(theta_rad: float) -> float:
    """theta + 90 deg wrapped to [-180, 180) deg [rad]: a tumble does not grow without bound."""
    return (theta_rad + 1.5 * math.pi) % (2.0 * math.pi) - math.pi


def _action_value(action) -> float:
    """The scalar action, clipped to [-1, 1]; NaN, inf or a wrong size raises ValueError."""
    try:
        (a,) = action
        a = float(a)
    except (TypeError, ValueError):
        values = np.asarray(action, dtype=np.float64).reshape(-1)
        if values.size != 1:
            raise ValueError(f"action must hold exactly one value (shape (1,)), got "
                             f"{action!r}") from None
        a = float(values[0])
    if not math.isfinite(a):
        raise ValueError(f"action must be finite (a value in [-1, 1], clipped), got {action!r}")
    return 1.0 if a > 1.0 else -1.0 if a < -1.0 else a


def _positive(name: str, value: float, low: float, high: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}")


__all__ = ["MarsParachuteEnv", "BODY_NAMES", "STATE_KEYS", "STABILITY_MARGIN"]
