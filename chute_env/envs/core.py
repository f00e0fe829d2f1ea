"""The env's settings and the N-slot descent core shared by the single and the vector env.

:class:`EnvSettings` validates every constructor argument of MarsParachute-v0 once and resolves
the physics step; :class:`Descents` holds N episodes' arrays and steps them all through the one
compiled bookkeeping (``chute_env.physics.episode``).  The single env is a ``Descents`` of one
slot with a random stream; the vector env one of N slots with N streams.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from chute_env import mission
from chute_env.distributions import Randomization, resolve_randomization
from chute_env.envs.spec import (
    OBS_INDEX,
    OBS_LIMIT,
    OBS_SCALE,
    OBSERVATION_TABLE,
    WIND_SCALE,
    NavigationNoise,
    RewardWeights,
    coerce,
    observation_offset,
)
from chute_env.hardware import (
    FLIGHT_NAVIGATION,
    NAVIGATION_MODELS,
    THRUSTER_MODELS,
    THRUSTER_SIDES,
    NavigationConditions,
    NavigationSensors,
    ThrusterConditions,
)
from chute_env.mission import MISSION_MASS_SCALE_KG, PoweredDescent, Touchdown
from chute_env.params import (
    STANDARD_GRAVITY_M_S2,
    Vehicle,
    pack,
    vehicle_from_dict,
)
from chute_env.physics import episode as E
from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.physics import navigation as N
from chute_env.physics import thrusters as T
from chute_env.physics.jit import set_num_threads
from chute_env.record import Conditions
from chute_env.simulator import (
    START_MARGIN,
    check_start_wind,
    check_step_s,
    default_step_s,
    initial_state,
    stable_step_limit_s,
    start_step_limit_s,
    terminal_speed_m_s,
)
from chute_env.validation import ENV_BYTES, MEMORY_SHARE, check_number, memory_budget_bytes
from chute_env.wind import TABLE_SPACING_M

TIME_LIMIT_S = 200.0  # the default time limit (a descent takes 60-80 s)
MIN_PHYSICS_DT_S = 1e-6  # the smallest physics step (a million RK4 substeps per second)
MAX_TIME_LIMIT_S = 3600.0  # the longest time limit (an hour: a descent takes minutes)
MAX_DESCENT_SPEED_M_S = 1000.0  # the start speed's upper bound (a parachute's regime is subsonic)
# "paper": the six terms of Sec. IV (RewardWeights); "mission": the touchdown outcome through the
# lander's divert and the system's propellant (chute_env.mission.mission_reward)
REWARDS = ("paper", "mission")
PROPELLANT_SCALE_KG = 10.0  # observation scale of the remaining propellant (observe_propellant)
WIND_TABLE_MARGIN_M = 500.0
STATE_KEYS = ("y_m", "z_m", "theta_rad", "vy_m_s", "vz_m_s", "omega_rad_s")
BODY_NAMES = ("parachute", "backshell", "payload")


@dataclass(frozen=True)
class EnvSettings:
    """Every MarsParachute-v0 constructor argument, validated, with the resolved physics step."""

    randomization: Randomization
    control_period_s: float
    physics_dt_s: float
    physics_substeps: int
    vehicle: Vehicle
    canopy_altitude_m: float
    descent_speed_m_s: float
    handover_altitude_m: float
    success_radius_m: float
    observe_wind: bool
    navigation_noise: NavigationNoise
    reward_weights: RewardWeights
    time_limit_s: float
    thrusters: str = "ideal"
    navigation: str = "truth"
    navigation_sensors: NavigationSensors = NavigationSensors()
    observe_propellant: bool = False
    reward: str = "paper"
    powered_descent: PoweredDescent = PoweredDescent()
    observe_canopy: bool = False

    @property
    def max_steps(self) -> int:
        """The time limit in control steps (200 s: 2000 steps at the default 10 Hz)."""
        return max(1, math.ceil(self.time_limit_s / self.control_period_s - 1e-9))

    @property
    def observation_size(self) -> int:
        return len(OBSERVATION_TABLE) + int(self.observe_wind) + int(self.observe_propellant)


def env_settings(randomization: str | Randomization | None = "train",
                 control_rate_hz: float = 10.0, physics_dt_s: float | None = None,
                 vehicle: Vehicle | dict | None = None, canopy_altitude_m: float = 6000.0,
                 descent_speed_m_s: float = 100.0, handover_altitude_m: float = 1000.0,
                 success_radius_m: float = 100.0, observe_wind: bool = False,
                 navigation_noise: NavigationNoise | dict | None = None,
                 reward_weights: RewardWeights | dict | None = None,
                 time_limit_s: float = TIME_LIMIT_S, thrusters: str = "ideal",
                 navigation: str = "truth",
                 navigation_sensors: NavigationSensors | dict | None = None,
                 observe_propellant: bool = False, reward: str = "paper",
                 powered_descent: PoweredDescent | dict | None = None,
                 observe_canopy: bool = False) -> EnvSettings:
    """Validate the env's arguments (each error names the argument, its value and the range)."""
    randomization = resolve_randomization(randomization)
    rate = check_number("control_rate_hz", control_rate_hz, 0.1, 1000.0)
    canopy = check_number("canopy_altitude_m", canopy_altitude_m, 1000.0, 20000.0)
    speed = check_number("descent_speed_m_s", descent_speed_m_s, 0.0, MAX_DESCENT_SPEED_M_S)
    handover = check_number("handover_altitude_m", handover_altitude_m, 0.0, canopy - 100.0)
    radius = check_number("success_radius_m", success_radius_m, 0.0, 10000.0)
    for name, flag in (("observe_wind", observe_wind), ("observe_propellant", observe_propellant),
                       ("observe_canopy", observe_canopy)):
        if not isinstance(flag, bool):
            raise ValueError(f"{name} must be True or False, got {flag!r}")
    for name, value, allowed in (("thrusters", thrusters, THRUSTER_MODELS),
                                 ("navigation", navigation, NAVIGATION_MODELS),
                                 ("reward", reward, REWARDS)):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")
    # the stricter first: flight-v2's preset has a delivery and navigation conditions
    if randomization.navigation is not None and navigation != "flight-v2":
        raise ValueError("randomization with navigation conditions (e.g. 'flight-v2') needs "
                         "navigation='flight-v2' (e.g. **chute_env.FLIGHT_V2_SETTINGS), got "
                         f"navigation={navigation!r}")
    if randomization.delivery is not None and navigation not in FLIGHT_NAVIGATION:
        raise ValueError("randomization with a delivery (e.g. 'flight-delivery') draws the "
                         f"navigation prior's error: it needs navigation in "
                         f"{list(FLIGHT_NAVIGATION)} (e.g. **chute_env.FLIGHT_SETTINGS), got "
                         f"navigation={navigation!r}")
    if navigation_sensors is not None and navigation == "truth":  # it would be ignored
        raise ValueError(f"navigation_sensors applies to navigation in "
                         f"{list(FLIGHT_NAVIGATION)} (navigation='truth' has no sensors), got "
                         f"navigation={navigation!r}")
    if observe_canopy and navigation != "flight-v2":
        raise ValueError(f"observe_canopy applies to navigation='flight-v2' (the others observe "
                         f"the canopy), got navigation={navigation!r}")
    if observe_propellant and thrusters != "pulsed":
        raise ValueError("observe_propellant needs thrusters='pulsed' (the ideal thruster has "
                         "no tank)")
    if isinstance(vehicle, dict):  # the JSON form: overrides of the MPF vehicle's numbers
        vehicle = vehicle_from_dict(vehicle)
    if vehicle is not None and not isinstance(vehicle, Vehicle):
        raise ValueError("vehicle must be a chute_env.params.Vehicle, a dict of overrides "
                         f"(chute_env.params.vehicle_from_dict) or None, got {vehicle!r}")
    vehicle = vehicle or Vehicle()
    floor = terminal_speed_m_s(vehicle, canopy)
    if floor > MAX_DESCENT_SPEED_M_S:  # no start speed exists: the vehicle is at fault
        raise ValueError(f"vehicle: its terminal speed at canopy_altitude_m = {canopy:g} is "
                         f"{floor:.6g} m/s, above descent_speed_m_s's maximum "
                         f"{MAX_DESCENT_SPEED_M_S:g} m/s (total mass "
                         f"{vehicle.total_mass_kg:.6g} kg: a lighter vehicle or a larger "
                         f"canopy flies)")
    if speed < floor:  # below it the chain falls with slack risers and diverges (issue 31)
        raise ValueError(f"descent_speed_m_s must be a number in [{floor:.6g}, "
                         f"{MAX_DESCENT_SPEED_M_S:g}] (at least "
                         f"the vehicle's terminal speed at canopy_altitude_m = {canopy:g}), "
                         f"got {descent_speed_m_s!r}")
    period = 1.0 / rate
    # the stiffest mode hanging (risers) or at the start (canopy aerodynamics at speed)
    riser_limit_s = stable_step_limit_s(vehicle)
    limit_s = start_step_limit_s(vehicle, canopy, speed)
    limit = check_number("time_limit_s", time_limit_s, period, MAX_TIME_LIMIT_S)  # >= 1 step
    if physics_dt_s is None:
        dt, substeps = default_step_s(vehicle, period, limit_s)
        if dt < MIN_PHYSICS_DT_S:  # a million substeps a second and more: refused, not flown
            raise ValueError(f"vehicle: its stiffest mode (the risers' or the canopy's at the "
                             f"start) needs a physics step of {dt:.3g} s, below the smallest "
                             f"physics_dt_s {MIN_PHYSICS_DT_S:g} s")
    else:
        dt = check_number("physics_dt_s", physics_dt_s, MIN_PHYSICS_DT_S, period)
        substeps = round(period / dt)
        if abs(substeps * dt - period) > 1e-9:
            raise ValueError(f"physics_dt_s must divide the control period {period} s into an "
                             f"integer number of steps, got {physics_dt_s!r}")
    check_step_s("physics_dt_s", dt, riser_limit_s, "this vehicle")
    if limit_s < riser_limit_s:  # the start's aerodynamic modes are the stiffest
        check_step_s("physics_dt_s", dt, limit_s, "this vehicle and descent speed",
                     margin=START_MARGIN)
    return EnvSettings(randomization, period, dt, substeps, vehicle, canopy, speed, handover,
                       radius, observe_wind,
                       coerce(NavigationNoise, navigation_noise, "navigation_noise"),
                       coerce(RewardWeights, reward_weights, "reward_weights"), limit,
                       thrusters, navigation,
                       coerce(NavigationSensors, navigation_sensors, "navigation_sensors"),
                       observe_propellant, reward, mission.powered_descent(powered_descent),
                       observe_canopy)


def settings_vector(s: EnvSettings) -> np.ndarray:
    v = np.zeros(E.N_SETTINGS)
    w = s.reward_weights
    v[E.S_CONTROL_DT], v[E.S_PHYSICS_DT], v[E.S_SUBSTEPS] = (s.control_period_s, s.physics_dt_s,
                                                            s.physics_substeps)
    v[E.S_HANDOVER_M], v[E.S_RADIUS_M] = s.handover_altitude_m, s.success_radius_m
    v[E.S_MAX_STEPS], v[E.S_COP_M] = s.max_steps, s.vehicle.cop_distance_m
    v[E.S_W_PROGRESS], v[E.S_W_MISS], v[E.S_W_LATERAL] = w.progress, w.miss, w.lateral_speed
    v[E.S_W_SUCCESS], v[E.S_W_PROPELLANT], v[E.S_W_ATTITUDE] = w.success, w.propellant, w.attitude
    v[E.S_NOISE_ON] = float(s.navigation_noise.enabled)
    v[E.S_OBSERVE_WIND], v[E.S_WIND_SCALE], v[E.S_OBS_LIMIT] = (float(s.observe_wind), WIND_SCALE,
                                                                OBS_LIMIT)
    v[E.S_PULSED] = float(s.thrusters == "pulsed")
    v[E.S_OBSERVE_PROPELLANT] = float(s.observe_propellant)
    v[E.S_PROPELLANT_SCALE_KG] = PROPELLANT_SCALE_KG
    return v


def check_slots(name: str, value: Any) -> int:
    """How many descents are held at once (``num_slots``, a vector env's ``num_envs``): an
    integer >= 1 that fits in :data:`MEMORY_SHARE` of this machine's memory (``ENV_BYTES``
    each); ValueError naming ``name`` otherwise."""
    count = check_number(name, value, 1, integer=True)
    most = int(memory_budget_bytes() // ENV_BYTES)
    if count > most:
        raise ValueError(f"{name} must be in [1, {most}], got {count}: each env holds about "
                         f"{ENV_BYTES // 1000} kB, and {most} fill {MEMORY_SHARE:.0%} of this "
                         "machine's memory")
    return int(count)


def check_threads(value: Any) -> int:
    """numba threads the descents are spread over: an integer in [1, numba's maximum]."""
    import numba

    return int(check_number("threads", value, 1, numba.config.NUMBA_NUM_THREADS, integer=True))


class Descents:
    """N descents' state, parameters, wind and episode record, stepped in one compiled call.

    ``load(i, conditions)`` starts an episode in slot i; ``step(actions)`` advances every slot
    one control step: on the calling thread for ``threads`` = 1 (no thread pool), else as numba's
    parallel loop over ``threads`` (its pool's idle threads wait without spinning:
    ``chute_env.physics.jit.set_num_threads``).
    After a step, ``obs``, ``rewards``, ``terms`` and ``outcome`` hold its results;
    ``final_metrics(i)`` the metrics of slot i's episode so far.
    """

    def __init__(self, settings: EnvSettings, num_slots: int, threads: int = 1) -> None:
        if not isinstance(settings, EnvSettings):
            raise ValueError(f"settings must be an EnvSettings (chute_env.envs.core."
                             f"env_settings(...)), got {type(settings).__name__}")
        self.settings = settings
        self.num_slots = n = check_slots("num_slots", num_slots)
        self.threads = check_threads(threads)
        self._settings = settings_vector(settings)
        self._aero = None
        self._obs_offset = observation_offset(settings.handover_altitude_m)
        self._inv_scale = 1.0 / OBS_SCALE
        self._obs_index = OBS_INDEX.astype(np.int64)
        self._noise_sigma = settings.navigation_noise.sigma()
        self._noisy = settings.navigation_noise.enabled
        self._aerodynamics_limited = start_step_limit_s(
            settings.vehicle, settings.canopy_altitude_m,
            settings.descent_speed_m_s) < stable_step_limit_s(settings.vehicle)
        self._z_range = (max(0.0, settings.handover_altitude_m - WIND_TABLE_MARGIN_M),
                         settings.canopy_altitude_m + WIND_TABLE_MARGIN_M)
        points = int(math.ceil((self._z_range[1] - self._z_range[0]) / TABLE_SPACING_M)) + 1
        self.states = np.zeros((n, L.N_STATE))
        self.params = np.zeros((n, L.N_PARAMS))
        self.wind_params = np.zeros((n, L.N_WIND))
        self.tables = np.zeros((n, points))
        self.compression = np.full((n, 2), -np.inf)
        self.status = np.zeros(n, dtype=np.int64)
        self.book = np.zeros((n, E.N_BOOK))
        self.outcome = np.zeros((n, E.N_OUTCOME), dtype=np.bool_)
        self.terms = np.zeros((n, E.N_TERMS + 1))  # the six terms and the reward
        self.noise = np.zeros((n, len(OBSERVATION_TABLE)))
        self.obs = np.zeros((n, settings.observation_size), dtype=np.float32)
        self.conditions: list[Conditions | None] = [None] * n
        self._noise_rngs: list[np.random.Generator | None] = [None] * n
        # navigation="flight": the filter's rows, its draws, the solution's error and the
        # observations of the last `latency_steps` steps (the policy sees the oldest)
        self._flight_nav = settings.navigation in FLIGHT_NAVIGATION
        self._v2 = settings.navigation == "flight-v2"
        self._step_draws = N.N_STEP_DRAWS_V2 if self._v2 else N.N_STEP_DRAWS
        sensors = settings.navigation_sensors
        self._sensors = np.array([float(getattr(sensors, f.name)) for f in fields(sensors)
                                  if f.name != "latency_steps"])
        self.nav = np.zeros((n, N.N_NAV))
        self._nav_draws = np.zeros((n, self._step_draws))
        self.navigation_error = np.zeros((n, len(OBSERVATION_TABLE)))
        self._history = np.zeros((n, sensors.latency_steps + 1, settings.observation_size),
                                 dtype=np.float32)
        # reward="mission": the propellant each slot had burned before the step
        self._mission = settings.reward == "mission"
        self._fuel_kg = np.zeros(n)

    def load(self, i: int, conditions: Conditions) -> None:
        """Start slot i's episode with these conditions (its first observation in ``obs[i]``)."""
        i = self._slot(i)
        if not isinstance(conditions, Conditions):
            raise ValueError(f"conditions must be a chute_env.conditions.Conditions "
                             f"(Conditions.from_dict(...)), got {type(conditions).__name__}")
        s = self.settings
        if conditions.prior_error_m is not None and not (
                self._flight_nav and self._sensors[N.N_PRIOR_M] > 0.0):
            raise ValueError(f"conditions.prior_error_m = {conditions.prior_error_m} is the "
                             f"navigation prior's error: it needs navigation='flight' with "
                             f"navigation_sensors.prior_position_m > 0 (got navigation="
                             f"{s.navigation!r}, prior {self._sensors[N.N_PRIOR_M]:g} m)")
        if conditions.navigation is not None and not self._v2:
            raise ValueError(f"conditions.navigation is flight-v2's: it needs "
                             f"navigation='flight-v2', got navigation={s.navigation!r}")
        dispersion = conditions.dispersion
        check_step_s("physics_dt_s", s.physics_dt_s, stable_step_limit_s(s.vehicle),
                     f"conditions.dispersion.mass = {dispersion.mass}", dispersion.mass)
        vehicle = dispersion.apply(s.vehicle)
        if self._aerodynamics_limited:  # at speed: the dispersed start's own modes
            check_step_s("physics_dt_s", s.physics_dt_s, start_step_limit_s(
                vehicle, s.canopy_altitude_m, s.descent_speed_m_s, dispersion.density,
                dispersion.drag), f"the canopy's start at {s.descent_speed_m_s} m/s with "
                f"conditions.dispersion (density {dispersion.density}, drag {dispersion.drag}, "
                f"mass {dispersion.mass})", margin=START_MARGIN)
        wind_params, table = conditions.wind_field(s.handover_altitude_m).build(
            None, *self._z_range)
        # the wind at the start's force point (above the canopy's COM), refused before the slot
        # changes
        check_start_wind(float(kernel.wind_speed(
            wind_params, table, s.canopy_altitude_m + s.vehicle.cop_distance_m, 0.0)),
            s.descent_speed_m_s)
        if self._aero is None:
            from chute_env.aerodynamics import coefficient_table

            self._aero = coefficient_table(s.vehicle.parachute)
        self.params[i] = pack(vehicle, density_scale=dispersion.density,
                              aero_scale=dispersion.drag)
        self.wind_params[i], self.tables[i] = wind_params, table
        self.states[i] = initial_state(s.vehicle, s.canopy_altitude_m, s.descent_speed_m_s,
                                       conditions.offset_m)
        self.compression[i] = -np.inf
        self.status[i] = kernel.OK
        b = self.book[i]
        b[:] = 0.0
        b[E.ERROR_M] = abs(conditions.offset_m)
        b[E.FINAL_Y_M] = conditions.offset_m
        b[E.MAX_THRUST_N] = vehicle.thrusters.max_thrust_n
        b[E.EXHAUST_SPEED_M_S] = vehicle.thrusters.isp_s * STANDARD_GRAVITY_M_S2
        _load_thrusters(b, conditions.thrusters)
        self.outcome[i] = False
        self.terms[i] = 0.0
        self._fuel_kg[i] = 0.0
        self.conditions[i] = conditions
        rng = np.random.default_rng(conditions.noise_seed)
        self._noise_rngs[i] = rng
        self._draw_noise(i)
        E.start_slot(i, self.states, self.wind_params, self.tables, self.book, self._settings,
                     self._obs_index, self._obs_offset, self._inv_scale, self.noise, self.obs)
        if self._flight_nav:
            start_draws = rng.standard_normal(N.N_START_DRAWS)
            if conditions.prior_error_m is not None:  # drawn with the offset (a Delivery)
                start_draws[0] = conditions.prior_error_m / self._sensors[N.N_PRIOR_M]
            self._nav_draws[i] = rng.standard_normal(self._step_draws)
            if self._v2:
                navigation = conditions.navigation or NavigationConditions()
                N.start_slot_v2(i, self.nav, self._sensors, np.array(
                    [float(getattr(navigation, f.name)) for f in fields(navigation)]),
                    start_draws, self._nav_draws[i], self.states, self._obs_index,
                    self._obs_offset, self._inv_scale, OBS_LIMIT, self.obs,
                    self.navigation_error, s.observe_canopy)
            else:
                N.start_slot(i, self.nav, self._sensors, start_draws, self._nav_draws[i],
                             self.states, self._obs_index, self._obs_offset, self._inv_scale,
                             OBS_LIMIT, self.obs, self.navigation_error)
            self._history[i] = self.obs[i]

    # every per-slot array: a slot's whole episode state (snapshot/restore)
    SLOT_ARRAYS = ("states", "params", "wind_params", "tables", "compression", "status", "book",
                   "outcome", "terms", "noise", "obs", "nav", "_nav_draws", "navigation_error",
                   "_history", "_fuel_kg")

    def _slot(self, i: Any) -> int:
        """A slot index: an integer in [0, num_slots - 1] (ValueError otherwise)."""
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) or not (
                0 <= i < self.num_slots):
            raise ValueError(f"the slot must be an integer in [0, {self.num_slots - 1}], got "
                             f"{i!r}"[:200])
        return int(i)

    def snapshot(self, i: int) -> dict[str, Any]:
        """Slot i's episode as it stands (copies, its noise stream included): ``restore`` puts
        it into a slot of a ``Descents`` of the same settings, which then flies on bit for bit
        as slot i would (a branch of the episode)."""
        i = self._slot(i)
        if self.conditions[i] is None:
            raise ValueError(f"slot {i} holds no episode yet: load() one before a snapshot")
        out: dict[str, Any] = {name: getattr(self, name)[i].copy() for name in self.SLOT_ARRAYS}
        out["conditions"] = self.conditions[i]
        out["noise_rng"] = copy.deepcopy(self._noise_rngs[i])
        out["settings"] = self.settings
        return out

    def restore(self, i: int, snapshot: dict[str, Any]) -> None:
        """Slot i continues the episode ``snapshot`` (from ``snapshot``) holds."""
        i = self._slot(i)
        keys = {*self.SLOT_ARRAYS, "conditions", "noise_rng", "settings"}
        if not isinstance(snapshot, dict) or set(snapshot) != keys:
            raise ValueError("restore() takes a snapshot() of a Descents (a dict of its slot's "
                             "arrays, conditions, noise stream and settings)")
        if snapshot["settings"] != self.settings:
            raise ValueError("the snapshot was taken in a Descents of other settings")
        for name in self.SLOT_ARRAYS:
            value, slot = snapshot[name], getattr(self, name)[i]  # an array or a scalar
            if not (isinstance(value, (np.ndarray, np.generic)) and value.shape == slot.shape
                    and value.dtype == slot.dtype):
                raise ValueError(f"the snapshot's {name} is not a slot's (shape {slot.shape}, "
                                 f"{slot.dtype})")
        if not isinstance(snapshot["conditions"], Conditions):
            raise ValueError("the snapshot's conditions are not a Conditions")
        if not isinstance(snapshot["noise_rng"], np.random.Generator):
            raise ValueError("the snapshot's noise_rng is not a numpy Generator")
        # a flying descent: finite states and observations; nav, book hold infinities of their
        # own, and only the navigation error a NaN (the canopy's unobserved attitude)
        for name in self.SLOT_ARRAYS if snapshot["status"] == kernel.OK else ():
            value = snapshot[name]
            if name in ("states", "obs", "_history") and not np.all(np.isfinite(value)):
                raise ValueError(f"the snapshot's {name} are not finite in a descent still "
                                 "flying")
            if name != "navigation_error" and value.dtype.kind == "f" and np.isnan(value).any():
                raise ValueError(f"the snapshot's {name} hold NaN in a descent still flying")
        if self._aero is None:
            from chute_env.aerodynamics import coefficient_table

            self._aero = coefficient_table(self.settings.vehicle.parachute)
        for name in self.SLOT_ARRAYS:
            getattr(self, name)[i] = snapshot[name]
        self.conditions[i] = snapshot["conditions"]
        self._noise_rngs[i] = copy.deepcopy(snapshot["noise_rng"])

    def _draw_noise(self, i: int) -> None:
        if self._noisy:
            size = self.noise.shape[1]
            self.noise[i] = self._noise_rngs[i].standard_normal(size) * self._noise_sigma

    def step(self, actions: np.ndarray) -> None:
        """One control step of every slot; ``actions`` (N,) float64, finite, in [-1, 1]
        (ValueError otherwise: the compiled step reads N of them)."""
        if not (isinstance(actions, np.ndarray) and actions.shape == (self.num_slots,)
                and actions.dtype == np.float64):
            raise ValueError(f"actions must be a float64 array of shape ({self.num_slots},), "
                             f"got {getattr(actions, 'shape', type(actions).__name__)} "
                             f"{getattr(actions, 'dtype', '')}".rstrip())
        if not (np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)):
            raise ValueError("actions must be finite and in [-1, 1]")
        if self._noisy:
            for i in range(self.num_slots):
                self._draw_noise(i)
        step = E.step_batch
        if self.threads > 1:
            step = E.step_batch_parallel
            set_num_threads(self.threads)
        step(kernel.MULTIBODY, self.states, self.params, self._aero, self.wind_params,
             self.tables, self.compression, self.status, actions, self.book, self.outcome,
             self.terms, self._settings, self._obs_index, self._obs_offset, self._inv_scale,
             self.noise, self.obs)
        if self._flight_nav:
            self._navigate()
        if self._mission:
            self._mission_rewards()

    def touchdown(self, i: int) -> Touchdown | None:
        """Slot i's touchdown through the lander's divert (``chute_env.mission``) from its
        hand-over state; None before the hand-over, after a numerical failure or when the time
        limit cut the episode off."""
        if not self.outcome[i, E.TERMINATED] or self.outcome[i, E.FAILED]:
            return None
        b = self.book[i]
        payload = self.states[i].reshape(L.N_BODIES, L.BODY)[BODY_NAMES.index("payload")]
        theta, omega = (payload[STATE_KEYS.index(k)] for k in ("theta_rad", "omega_rad_s"))
        return mission.touchdown(b[E.FINAL_Y_M], b[E.FINAL_VY_M_S],
                                 math.degrees(E.attitude_from_vertical(float(theta))),
                                 math.degrees(float(omega)), self.settings.powered_descent)

    def _mission_rewards(self) -> None:
        """reward="mission": each step's parachute propellant per MISSION_MASS_SCALE_KG, and at
        the end of an episode the touchdown's terminal reward (``mission_reward``)."""
        b = self.book
        fuel = b[:, E.IMPULSE_N_S] / b[:, E.EXHAUST_SPEED_M_S]
        reward = (self._fuel_kg - fuel) / MISSION_MASS_SCALE_KG
        self._fuel_kg = fuel
        for i in np.flatnonzero(self.outcome[:, E.TERMINATED] | self.outcome[:, E.TRUNCATED]):
            reward[i] += mission.mission_reward(self.touchdown(int(i)),
                                                self.settings.powered_descent)
        self.terms[:, E.REWARD] = reward

    def _navigate(self) -> None:
        """The navigation solution in place of the truth, seen ``latency_steps`` late."""
        for i in range(self.num_slots):
            self._nav_draws[i] = self._noise_rngs[i].standard_normal(self._step_draws)
        arguments = (self.nav, self._sensors, self._nav_draws, self.states, self.book[:, E.T_S],
                     self.settings.control_period_s, self._obs_index, self._obs_offset,
                     self._inv_scale, OBS_LIMIT, self.obs, self.navigation_error, self._history)
        if self._v2:
            N.step_batch_v2(*arguments, self.settings.observe_canopy)
        else:
            N.step_batch(*arguments)

    @property
    def rewards(self) -> np.ndarray:
        """The last step's rewards (N,) (a copy)."""
        return self.terms[:, E.REWARD].copy()

    def final_metrics(self, rows: Any = slice(None)) -> dict[str, Any]:
        """The final-step metrics of the slots' episodes so far, as arrays over ``rows`` (a
        numerical failure has no miss distance or lateral speed: NaN)."""
        b = self.book[rows]
        failed = self.outcome[rows, E.FAILED]
        offset = np.where(failed, np.nan, b[..., E.FINAL_Y_M])
        steps = np.maximum(b[..., E.STEPS], 1.0)[..., None]
        peaks = b[..., E.PEAK_RAD:E.PEAK_RAD + L.N_BODIES]
        conditions = self.conditions[rows] if isinstance(rows, (int, np.integer)) else [
            self.conditions[i] for i in np.arange(self.num_slots)[rows]]
        return {"miss_distance_m": np.abs(offset), "final_offset_m": offset,
                "lateral_speed_m_s": np.where(failed, np.nan, b[..., E.FINAL_VY_M_S]),
                "impulse_n_s": b[..., E.IMPULSE_N_S].copy(),
                "fuel_kg": b[..., E.IMPULSE_N_S] / b[..., E.EXHAUST_SPEED_M_S],
                "max_attitude_excursion_deg": np.degrees(peaks),
                "payload_excursion_deg": np.degrees(peaks[..., 2]),
                "rms_attitude_excursion_deg": np.degrees(np.sqrt(
                    b[..., E.SUMSQ_RAD2:E.SUMSQ_RAD2 + L.N_BODIES] / steps)),
                "saturated_time_s": b[..., E.SATURATED_S].copy(),
                "descent_time_s": b[..., E.T_S].copy(),
                "is_success": self.outcome[rows, E.SUCCESS].copy(),
                "numerical_failure": failed.copy(),
                "riser_compression_m": self.compression[rows].clip(0.0),
                "conditions": conditions}

    def step_info(self) -> dict[str, Any]:
        """Per-step info arrays of every slot (copies)."""
        view = self.states.reshape(self.num_slots, L.N_BODIES, L.BODY)
        return {"state": {key: view[:, :, k].copy() for k, key in enumerate(STATE_KEYS)},
                "t_s": self.book[:, E.T_S].copy(), "thrust_n": self.book[:, E.THRUST_N].copy(),
                "wind_m_s": self.book[:, E.WIND_M_S].copy()}


def _load_thrusters(b: np.ndarray, c: ThrusterConditions) -> None:
    """The episode's pulsed-thruster conditions into its book row; valves closed, no thrust."""
    o = E.THRUSTERS
    b[o + T.TH_MIN_ON_S], b[o + T.TH_QUANTUM_S] = c.min_on_time_s, c.on_time_quantum_s
    b[o + T.TH_OPEN_DELAY_S], b[o + T.TH_CLOSE_DELAY_S] = c.open_delay_s, c.close_delay_s
    b[o + T.TH_RISE_TAU_S], b[o + T.TH_TAIL_TAU_S] = (c.rise_time_constant_s,
                                                      c.tail_time_constant_s)
    b[o + T.TH_SCALE:o + T.TH_SCALE + 2] = c.scale_plus, c.scale_minus
    b[o + T.TH_MISALIGN_RAD:o + T.TH_MISALIGN_RAD + 2] = (c.misalignment_plus_rad,
                                                          c.misalignment_minus_rad)
    b[o + T.TH_PROPELLANT_KG] = c.propellant_kg
    b[o + T.TH_FAILED] = THRUSTER_SIDES.index(c.failed_thruster) - 1  # -1, PLUS or MINUS
    b[o + T.TH_FAIL_ALTITUDE_M], b[o + T.TH_FAIL_FRACTION] = (c.failure_altitude_m,
                                                              c.failure_fraction)
    b[o + T.TH_LEVEL:o + T.TH_LEVEL + 2] = 0.0
    b[o + T.TH_PREV_OPEN_S:o + T.TH_CLOSE_S + 2] = -np.inf  # no valve interval yet
    b[o + T.TH_COMMAND_ON:o + T.TH_COMMAND_ON + 2] = 0.0


__all__ = ["EnvSettings", "env_settings", "Descents", "STATE_KEYS", "BODY_NAMES", "TIME_LIMIT_S"]
