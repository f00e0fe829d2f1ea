"""MarsParachute-v0: guided parachute descent on Mars with lateral backshell thrust."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from chute_env.distributions import draw_conditions
from chute_env.envs.core import (
    BODY_NAMES,
    STATE_KEYS,
    Descents,
    env_settings,
)
from chute_env.envs.spec import OBS_LIMIT, real_actions
from chute_env.hardware import FLIGHT_NAVIGATION
from chute_env.physics import episode as E
from chute_env.physics import layout as L
from chute_env.physics.episode import TERM_NAMES
from chute_env.record import Conditions
from chute_env.simulator import STABILITY_MARGIN
from chute_env.validation import check_seed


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
    | 4-6   | tilt, theta + 90 deg, unwrapped (pc, bs, pl)       | rad   | 0.5   |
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

    `reward="mission"` (opt-in) replaces them by the mission's (`chute_env.mission`): minus the
    step's propellant per 10 kg, and at the end of the episode the touchdown after the lander's
    avoidance and divert (`powered_descent`): +10 for a mission success, minus the touchdown
    miss per km (at most 1), minus the lander's avoidance and divert propellant per 10 kg; an
    episode cut off by the time limit or a numerical failure scores -5.  `info["reward_terms"]`
    keeps the paper's terms; its `reward` entry is the reward returned.

    ## Starting State
    All bodies hang vertically and move straight down at 100 m/s with the canopy at 6000 m, risers
    unstretched (Table 6), displaced laterally by the episode's initial offset.  The episode's
    conditions (offset, wind, shear, gust, turbulence, dispersions of density, canopy aerodynamics,
    masses, thrust and Isp) are drawn at reset from `randomization` (a preset name: `nominal`,
    `paper`, `train` (default), `stress`, `wide`, `flight`, `flight-delivery`; or a
    `Randomization`), or set by
    `reset(options=...)` with the keys of `info["conditions"]` (see `chute_env.record`);
    `{"nominal": True}` makes every condition not given explicitly nominal.

    ## Episode End
    Termination: the payload reaches the hand-over altitude (1000 m).  Truncation: the time limit
    `time_limit_s` (default 200 s, at any control rate; a descent takes 60-80 s) or a numerical
    failure (`info["numerical_failure"]`: a substep left the kernel's finite bounds; the last
    state within them is returned, the step's reward is 0 and the miss distance and lateral speed
    are NaN, never a number that looks like a miss).  `step()` before `reset()` or after the
    episode ended raises `gymnasium.error.ResetNeeded`.  `env.unwrapped.episode_metrics()`
    returns the final metrics at any step (e.g. under a `gym.make(max_episode_steps=...)`
    TimeLimit).

    `info` at every step: `state` (arrays ordered parachute, backshell, payload: `y_m`, `z_m`,
    `theta_rad`, `vy_m_s`, `vz_m_s`, `omega_rad_s`), `t_s`, `thrust_n`, `wind_m_s` (at the canopy
    force point, where the aerodynamics take it), `reward_terms`; at reset also `conditions`
    (`Conditions.to_dict()`: the same keys and nesting for every episode, a fresh copy each
    time).  At the final step also: `miss_distance_m` and `final_offset_m` (payload |y| and y,
    linearly interpolated to the hand-over altitude within the last step), `lateral_speed_m_s`
    (signed payload vy, interpolated alike), `impulse_n_s`, `fuel_kg`,
    `max_attitude_excursion_deg` (per body, max |attitude from vertical| over the control
    steps), `payload_excursion_deg`, `rms_attitude_excursion_deg` (per body, over the control
    steps), `saturated_time_s`, `descent_time_s`, `is_success`, `numerical_failure`,
    `riser_compression_m` (largest shortening of each riser below its nominal length; > 0: the
    bilateral spring was compressed) and `conditions`.  The attitude from vertical of these
    metrics is theta + 90 deg wrapped to [-180, 180) deg
    (`chute_env.physics.episode.attitude_from_vertical`); the observation's tilt (obs[4:7]) is
    theta + 90 deg as integrated, not wrapped.

    ## Arguments
    `gym.make("MarsParachute-v0", randomization="train", control_rate_hz=10.0, physics_dt_s=None,
    vehicle=None, canopy_altitude_m=6000.0, descent_speed_m_s=100.0, handover_altitude_m=1000.0,
    success_radius_m=100.0, observe_wind=False, navigation_noise=None, reward_weights=None,
    time_limit_s=200.0, thrusters="ideal", navigation="truth", navigation_sensors=None,
    observe_propellant=False, reward="paper", powered_descent=None, observe_canopy=False,
    render_mode=None)`.  Every
    argument is validated at construction
    (`chute_env.envs.core.env_settings`); `env.unwrapped.settings` holds them.  `vehicle` is
    a `chute_env.params.Vehicle` or its JSON form, a dict of overrides of the MPF vehicle's
    numbers (`{"parachute": {"cd0": 0.31}, "risers": {"upper_length_m": 6.0}}`,
    `chute_env.params.vehicle_from_dict`), which suite files and `python -m eval.model_error`
    use; the physics step is chosen and checked for that vehicle.  `powered_descent`
    (`chute_env.mission.PoweredDescent` or a dict of its fields) is the lander that
    `reward="mission"` and `Descents.touchdown` score the touchdown with; with the paper's
    reward the env's rewards and metrics do not read it (a suite file's `powered_descent` is
    also the lander `python -m eval` scores its missions with).

    Flight hardware (`chute_env.hardware`, opt-in; the defaults are the ideal env above; the
    ideal thruster flies none of an episode's `thrusters` condition, which the pulsed
    thrusters fly):
    `thrusters="pulsed"` flies an opposed pair of on/off thrusters by pulse-width modulation
    (minimum on-time, quantisation, valve delays, first-order build-up and tail-off,
    per-thruster magnitude and misalignment, a tank, failures: the episode condition
    `thrusters`); `observe_propellant=True` appends the remaining propellant / 10 kg to the
    observation.  `navigation="flight"` observes a navigation solution in the same layout and
    scaling (terrain-relative fixes below 4.2 km fused with an IMU by a Kalman filter, a prior
    1 km off before the first fix, a latency), `navigation_sensors` its figures;
    `info["navigation_error"]` is the solution minus the truth [SI], `info["state"]` stays the
    truth.  The flight setting is `gym.make("MarsParachute-v0", **chute_env.FLIGHT_SETTINGS)`
    (the `flight` randomization, pulsed thrusters, flight navigation); its second version
    `**chute_env.FLIGHT_V2_SETTINGS` (`navigation="flight-v2"`: correlated fixes with a map-tie
    bias, fix validity, radar; the canopy's attitude and rate observed as 0 unless
    `observe_canopy=True`; vertical wind; docs/flight.md).

    ## Version History
    - v0 (unreleased): the flight setting v2 (`chute_env.FLIGHT_V2_SETTINGS`):
      `navigation="flight-v2"` (correlated terrain-relative fixes with a map-tie bias, a
      first-fix delay, fix validity on the payload camera's attitude and rate, radar velocity
      and range-proportional altitude noise, the canopy observed as 0 unless
      `observe_canopy=True`), the `vertical_wind` episode condition, the `flight-v2` preset;
      `vehicle` also takes a dict of overrides (the JSON form above); the
      `wide` randomization preset (the union of the drawn frozen suites' ranges); opt-in
      `reward="mission"` and `powered_descent` (`chute_env.mission`: the touchdown through the
      lander's divert); the `flight-delivery` preset and the `prior_error_m` episode condition
      (the navigation prior's error drawn with the offset); every number of an argument, a
      parameter or a condition is checked by one validator (a bool or a string is refused, a
      numpy number taken; `chute_env.validation.check_number`); the observation's obs[4:7] are
      documented as the unwrapped tilt they are; the defaults' dynamics, rewards and
      observations unchanged.  Inputs whose integration diverged are refused (issue 31,
      `python -m eval.divergence`): an explicit `physics_dt_s` above 0.28 (was 0.7) of the
      riser modes' RK4 limit, dispersions outside density and drag 0.7-1.3 and mass 0.8-1.2,
      gusts beyond 30 m/s, an Eq. 10 amplitude or a Dryden intensity beyond 10 m/s, vertical
      winds beyond 10 m/s, a start wind above 0.7 x `descent_speed_m_s`, a `descent_speed_m_s`
      below the vehicle's terminal speed at `canopy_altitude_m`, a vehicle override outside
      0.5-2 x the MPF's number (canopy C_D 0.85-2, canopy mass 0.5-1.25, upper riser 0.7-2);
      a vehicle whose swung canopy is stiffer than the MPF's, in proportion, gets a smaller
      default step.  The MPF's steps are unchanged.  A `Vehicle` component of the wrong
      kind and a vehicle too heavy for any start speed are refused by name; a reset seed is
      None or an int >= 0 (`chute_env.validation.check_seed`); `navigation_sensors` with
      `navigation="truth"` is refused (it was ignored); the vector env's `reset_at` seed and
      `max_episode_steps` are checked by their own names; an atmosphere without a positive
      density up to 20.5 km is refused.
    - v0 (0.2.0): dynamics, rewards and observations of the defaults unchanged (bit-identical
      on every frozen suite).  Opt-in flight hardware (`thrusters`, `navigation`,
      `observe_propellant`), the `flight` preset and the `thrusters` episode condition.
      `info["conditions"]` has a fixed shape (gust and turbulence always dicts with a `kind`),
      so Gymnasium's sync/async vector envs can batch it; the time limit is the env's own
      `time_limit_s` (200 s) instead of a registered 2000-step TimeLimit, so rates above 10 Hz
      are no longer truncated before the hand-over; a numerical failure is caught at the
      substep and reports NaN miss; `step()` outside an episode raises `ResetNeeded`; new final
      metrics `rms_attitude_excursion_deg` and `descent_time_s`.  Above about 400 m/s descent
      speed the default physics step follows the canopy's aerodynamic modes at the start
      (smaller: a 1000 m/s start lands instead of diverging).
    - v0 (0.1.0): initial release (multibody of AIAA 2019-0665, force-point airspeed, 10 Hz
      control).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(self, render_mode: str | None = None, **settings: Any) -> None:
        """``settings``: the keyword arguments of ``chute_env.envs.core.env_settings`` (the
        section Arguments above), validated there."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.settings = s = env_settings(**settings)
        self.randomization = s.randomization
        self.vehicle = s.vehicle
        self.control_period_s = s.control_period_s
        self.physics_dt_s = s.physics_dt_s
        self.physics_substeps = s.physics_substeps
        self.handover_altitude_m = s.handover_altitude_m
        self.success_radius_m = s.success_radius_m
        self.observe_wind = s.observe_wind
        self.navigation_noise = s.navigation_noise
        self.reward_weights = s.reward_weights
        self.render_mode = render_mode
        self._renderer = None
        self.core = Descents(s, 1)
        self.observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (s.observation_size,),
                                            np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._action = np.zeros(1)
        self._running = False  # an episode is under way (reset done, not yet ended)

    @property
    def conditions(self) -> Conditions | None:
        """The current episode's conditions record (None before the first reset)."""
        return self.core.conditions[0]

    @property
    def state(self) -> np.ndarray:
        """The multibody state (18,) (layout: chute_env.physics.layout), a read-only view."""
        view = self.core.states[0].view()
        view.flags.writeable = False
        return view

    # --- episode ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | Conditions | None = None):
        super().reset(seed=check_seed("seed", seed))
        self._running = False  # a refused reset leaves no episode to step
        drawn = draw_conditions(self.np_random, self.randomization)
        conditions = drawn if options is None else Conditions.from_dict(options, drawn)
        self.core.load(0, conditions)
        self._running = True
        info = self._step_info()
        info["conditions"] = conditions.to_dict()
        if self.render_mode == "human":
            self.render()
        return self.core.obs[0].copy(), info

    def step(self, action):
        if not self._running:
            raise ResetNeeded("step() needs an episode under way: call reset() first (before "
                              "the first episode, and after one has terminated or truncated)")
        self._action[0] = _action_value(action)
        core = self.core
        core.step(self._action)
        terminated, truncated = core.outcome[0, :2].tolist()
        info = self._step_info()
        if self.settings.navigation in FLIGHT_NAVIGATION:
            info["navigation_error"] = core.navigation_error[0].copy()
        terms = core.terms[0].tolist()
        info["reward_terms"] = dict(zip(TERM_NAMES, terms))
        if terminated or truncated:
            self._running = False
            info.update(self.episode_metrics())
        if self.render_mode == "human":
            self.render()
        return core.obs[0].copy(), terms[E.REWARD], terminated, truncated, info

    # --- helpers ----------------------------------------------------------------------------
    def _step_info(self) -> dict[str, Any]:
        bodies = self.core.states[0].reshape(L.N_BODIES, L.BODY).T.copy()  # one copy, 6 views
        book = self.core.book[0].tolist()
        return {"state": dict(zip(STATE_KEYS, bodies)), "t_s": book[E.T_S],
                "thrust_n": book[E.THRUST_N], "wind_m_s": book[E.WIND_M_S]}

    def episode_metrics(self) -> dict[str, Any]:
        """The final-step metrics of the episode so far (what the last step's info holds when
        the episode ends)."""
        m = self.core.final_metrics(0)
        scalars = {key: value.item() for key, value in m.items()
                   if isinstance(value, np.generic) or (isinstance(value, np.ndarray)
                                                       and value.ndim == 0)}
        return {**m, **scalars, "conditions": m["conditions"].to_dict()}

    # --- rendering --------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode="
                            "'rgb_array' or 'human' to gym.make")
            return None
        from chute_env.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.vehicle)
        book = self.core.book[0]
        frame = self._renderer.draw(self.core.states[0], book[E.THRUST_N], book[E.MAX_THRUST_N],
                                    book[E.WIND_M_S], self.handover_altitude_m, book[E.T_S])
        if self.render_mode == "human":
            self._renderer.show(frame, self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _action_value(action) -> float:
    """The scalar action, clipped to [-1, 1] (``real_actions``: a real, finite number, exactly
    one; anything else raises ValueError)."""
    if type(action) is np.ndarray and action.dtype == np.float32 and action.size == 1:
        a = float(action.flat[0])  # the common case (a Box sample, an SB3 action), no copy
        if not math.isfinite(a):
            raise ValueError(f"action must be finite (a value in [-1, 1], clipped), got "
                             f"{action!r}")
    else:
        a = float(real_actions(action, 1)[0])
    return 1.0 if a > 1.0 else -1.0 if a < -1.0 else a


__all__ = ["MarsParachuteEnv", "BODY_NAMES", "STATE_KEYS", "STABILITY_MARGIN"]
