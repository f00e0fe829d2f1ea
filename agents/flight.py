"""``flight_law``: the guidance an EDL team would write for the flight setting.

It reads only what the vehicle observes (the navigation solution in the observation) and what
its designers know of the hardware (when terrain-relative fixes begin, the tank, the Isp).  Three
phases, switched per env row:

1. **Before the first fix** the lateral position is the inertial solution, about a kilometre
   wrong (``chute_env.hardware.NavigationSensors.prior_position_m``), while the velocity is good
   to a fraction of a metre per second.  The law nulls the drift on the measured velocity and
   leans on the prior with a moderate gain, T = -(k_v Vy + k_y y), within ``prefix_thrust_n`` and
   a propellant reserve: at most ``prefix_propellant_kg`` burned before the fix.
2. **At the fix** the navigation solution jumps onto the terrain-relative position.  A jump of
   the observed position larger than ``fix_gate_m`` against the one propagated on the observed
   velocity marks the fix (or, failing one, the payload passing ``fix_fallback_m`` below
   ``fix_altitude_m``, where the hardware's fixes begin); the
   estimator moves its position onto the fix and nothing else (``agents.guidance.WindEstimator``'s
   gate), so no thrust follows the jump the wrong way.
3. **After the fix**: the predicted-miss divert of ``zem`` (``agents.guidance.ZEMGuidance``: the
   least-energy thrust history that nulls the hand-over miss predicted by the scheduled rigid
   model with the estimated wind), with a thrust window that closes before the hand-over: the
   blocks whose time to go is below ``coast_s`` + ``taper_s`` carry a weight falling linearly to
   zero at ``coast_s`` (defaults 6 s and 10 s), so the command tapers off and the payload's
   swing settles before the separation (the separation-safety limits of ``chute_env.mission``).
   Two exceptions keep late gusts corrected: the window never falls below ``coast_floor`` (a
   fraction of the thrust, in [0, 1]; 0: a full coast), and a row whose predicted miss lies
   beyond ``coast_miss_m`` and within ``coast_miss_max_m`` keeps the whole window (no taper, no
   coast) while it does: a miss outside the 100 m radius that thrust can still bring in, where a
   miss beyond the band is left to the lander's divert and the coast keeps the separation safe
   (defaults 60 m and 200 m; ``coast_miss_m=inf``: the window alone). And within the tank: no
   thrust once ``tank_kg`` less ``reserve_kg`` has been burned (the law integrates its own
   commands at ``isp_s``).

The canopy is optional in the observation (flight-v2 leaves it out): a row whose canopy reads
exactly 0 is estimated on the payload alone.  Defaults: tuned on validation episodes only
(``agents.catalogue``'s entry states the grid and the episodes).
"""

from __future__ import annotations

import math

import numpy as np

from agents.baselines import (
    DEFAULT_CONTROL_PERIOD_S,
    DEFAULT_HANDOVER_ALTITUDE_M,
    NOMINAL_MAX_THRUST_N,
    VY_SCALE_M_S,
    VZ_SCALE_M_S,
    Y_SCALE_M,
    Z_SCALE_M,
)
from agents.guidance import (
    DEFAULT_FIX_GATE_M,
    EstimatingGuidance,
    EstimatorNoise,
    MissPredictor,
)
from chute_env.hardware import NavigationSensors
from chute_env.params import STANDARD_GRAVITY_M_S2, Vehicle
from chute_env.validation import check_number

# Mars 2020-class TRN: the first fix is expected below this payload altitude (the hardware's
# NavigationSensors.fix_below_altitude_m); the law assumes the fix has come 500 m lower at the
# latest (flight-v2 delays it by at most 6 s, ~400 m at the descent speed)
FIX_ALTITUDE_M = NavigationSensors().fix_below_altitude_m
FIX_FALLBACK_M = 500.0
# the flight presets' usable propellant is 12-18 kg (chute_env.distributions, flight): the law
# plans on the smallest tank; Isp 217.5 s (flight-v2's thrusters, 215-220 s)
DEFAULT_TANK_KG = 12.0
DEFAULT_ISP_S = 217.5
# extra state columns: propellant burned [kg], fix seen (0/1), last observed y [m] and Vy [m/s],
# the filtered altitude [m], the last wanted thrust [N], the pulse modulator's residue
FUEL, FIXED, LAST_Y, LAST_VY, ALTITUDE, LAST_THRUST, PULSES = range(7)


class FlightLaw(EstimatingGuidance):
    """``flight_law``: drift null and prior lean before the fix, a gated estimator at it, a
    tapering predicted-miss divert within the tank after it (module docstring)."""

    extra_state = 7
    # the defaults of the arguments given as None: the window's coast and taper (coast_s,
    # taper_s) and the band of predicted misses whose window is held open (coast_miss_m,
    # coast_miss_max_m)
    default_coast_s = 6.0
    default_taper_s = 10.0
    default_coast_miss_m = 60.0
    default_coast_miss_max_m = 200.0

    def __init__(self, prior_weight: float = 1.0,
                 prefix_thrust_n: float = 500.0, prefix_propellant_kg: float = 4.0,
                 divert_gain: float = 1.0, coast_s: float | None = None,
                 taper_s: float | None = None,
                 coast_floor: float = 0.0, coast_miss_m: float | None = None,
                 coast_miss_max_m: float | None = None,
                 slew_n_s: float = 250.0, altitude_gain: float = 0.1,
                 pulse_density: bool = True,
                 tank_kg: float = DEFAULT_TANK_KG, reserve_kg: float = 0.5,
                 isp_s: float = DEFAULT_ISP_S, fix_gate_m: float = DEFAULT_FIX_GATE_M,
                 fix_altitude_m: float = FIX_ALTITUDE_M, fix_fallback_m: float = FIX_FALLBACK_M,
                 plan_step_s: float = 1.0, control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                 max_thrust_n: float = NOMINAL_MAX_THRUST_N, vehicle: Vehicle | None = None,
                 handover_altitude_m: float = DEFAULT_HANDOVER_ALTITUDE_M,
                 noise: EstimatorNoise | None = None) -> None:
        check_number("fix_gate_m", fix_gate_m, 0.0, low_open=True)  # the fix detection's too
        # None: the class's default (MissionFlightLaw's differ from FlightLaw's)
        coast_s = self.default_coast_s if coast_s is None else coast_s
        taper_s = self.default_taper_s if taper_s is None else taper_s
        coast_miss_m = self.default_coast_miss_m if coast_miss_m is None else coast_miss_m
        if coast_miss_max_m is None:
            coast_miss_max_m = self.default_coast_miss_max_m
        super().__init__(control_period_s, max_thrust_n, vehicle, handover_altitude_m, noise,
                         fix_gate_m, canopy_optional=True)
        for name, value, low in (("prior_weight", prior_weight, 0.0),
                                 ("prefix_thrust_n", prefix_thrust_n, 0.0),
                                 ("prefix_propellant_kg", prefix_propellant_kg, 0.0),
                                 ("coast_s", coast_s, 0.0), ("taper_s", taper_s, 0.0),
                                 ("reserve_kg", reserve_kg, 0.0),
                                 ("fix_fallback_m", fix_fallback_m, 0.0)):
            check_number(name, value, low)
        for name, value in (("divert_gain", divert_gain), ("tank_kg", tank_kg),
                            ("isp_s", isp_s)):
            check_number(name, value, 0.0, low_open=True)
        check_number("altitude_gain", altitude_gain, 0.0, 1.0, low_open=True)
        check_number("coast_floor", coast_floor, 0.0, 1.0)
        for name, value in (("fix_altitude_m", fix_altitude_m), ("slew_n_s", slew_n_s),
                            ("coast_miss_m", coast_miss_m),
                            ("coast_miss_max_m", coast_miss_max_m)):
            if not (isinstance(value, float) and value == math.inf):  # inf: none to wait for
                check_number(f"{name} (or inf)", value, 0.0, low_open=True)
        if not isinstance(pulse_density, bool):
            raise ValueError(f"pulse_density must be True or False, got {pulse_density!r}")
        if coast_miss_m != math.inf and not coast_miss_max_m > coast_miss_m:
            raise ValueError(f"coast_miss_max_m must be above coast_miss_m ({coast_miss_m!r} m), "
                             f"got {coast_miss_max_m!r}")
        if not reserve_kg < tank_kg:
            raise ValueError(f"reserve_kg must be below tank_kg ({tank_kg!r} kg), got "
                             f"{reserve_kg!r}")
        self.prior_weight = float(prior_weight)
        self.prefix_thrust_n = float(prefix_thrust_n)
        self.prefix_propellant_kg = float(prefix_propellant_kg)
        self.divert_gain = float(divert_gain)
        self.coast_s = float(coast_s)
        self.taper_s = float(taper_s)
        self.coast_floor = float(coast_floor)
        self.coast_miss_m = float(coast_miss_m)
        self.coast_miss_max_m = float(coast_miss_max_m)
        self.slew_n_s = float(slew_n_s)
        self.pulse_density = bool(pulse_density)
        self.altitude_gain = float(altitude_gain)
        self.tank_kg = float(tank_kg)
        self.reserve_kg = float(reserve_kg)
        self.isp_s = float(isp_s)
        self.fix_gate_m = float(fix_gate_m)
        self.fix_altitude_m = float(fix_altitude_m)
        self.fix_fallback_m = float(fix_fallback_m)
        self._predictor = MissPredictor(self._descent, self.control_period_s, plan_step_s)
        self.plan_step_s = float(plan_step_s)

    def window(self, time_to_go_s: np.ndarray, open_: np.ndarray | bool = False) -> np.ndarray:
        """The thrust window: 1 above coast_s + taper_s to go, falling linearly to coast_floor
        at coast_s; 1 throughout where ``open_`` (a row, broadcast against the times to go)."""
        if self.taper_s > 0.0:
            ramp = np.clip((time_to_go_s - self.coast_s) / self.taper_s, 0.0, 1.0)
        else:
            ramp = (time_to_go_s > self.coast_s).astype(float)
        ramp = self.coast_floor + (1.0 - self.coast_floor) * ramp
        return np.where(open_, 1.0, ramp)

    def _divert_n(self, obs: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the first block of the least-energy history that nulls the predicted miss, each
        block weighted by the thrust window at its middle; whether the row's window is held
        open: its predicted miss beyond coast_miss_m and within coast_miss_max_m)."""
        zem, g, dt = self._predictor.predict(obs, x)
        open_ = (np.abs(zem) > self.coast_miss_m) & (np.abs(zem) <= self.coast_miss_max_m)
        block_end_s = np.cumsum(dt, axis=1)
        left_s = self._descent.time_to_go_s(obs)[:, None] - (block_end_s - 0.5 * dt)
        window = np.where(dt > 0, self.window(left_s, open_[:, None]), 0.0)
        weight = np.divide(window * g, dt, out=np.zeros_like(g), where=dt > 0)
        energy = np.sum(g * weight, axis=1)
        return np.where(energy > 1e-12,
                        -self.divert_gain * zem * weight[:, 0] / np.maximum(energy, 1e-12),
                        0.0), open_

    def command(self, obs, x, extra, start):
        extra = np.where(start[:, None], 0.0, extra)
        y, vy = obs[:, 0] * Y_SCALE_M, obs[:, 1] * VY_SCALE_M_S
        dt = self.control_period_s
        # the radar altitude (noise ~ 2 % of the range) filtered on the vertical speed
        measured_z = self._descent.altitude_m(obs)
        vz = obs[:, 3] * VZ_SCALE_M_S
        altitude = np.where(start, measured_z, extra[:, ALTITUDE] + vz * dt)
        altitude = altitude + self.altitude_gain * (measured_z - altitude)
        smooth = obs.copy()
        smooth[:, 2] = (altitude - self._descent.handover_altitude_m) / Z_SCALE_M
        propagated = extra[:, LAST_Y] + 0.5 * (vy + extra[:, LAST_VY]) * dt
        jumped = ~start & (np.abs(y - propagated) > self.fix_gate_m)
        fixed = (extra[:, FIXED] > 0.0) | jumped | (
            altitude < self.fix_altitude_m - self.fix_fallback_m)
        burned = extra[:, FUEL]
        # before the fix: the divert on the estimate with its position (the prior) weighted
        leaning = x.copy()
        leaning[:, 0] = np.where(fixed, x[:, 0], self.prior_weight * x[:, 0])
        divert, open_ = self._divert_n(smooth, leaning)
        limit = self.max_thrust_n * self.window(self._descent.time_to_go_s(smooth), open_)
        limit = np.where(fixed, limit, np.where(burned < self.prefix_propellant_kg,
                                                np.minimum(limit, self.prefix_thrust_n), 0.0))
        thrust = np.clip(divert, -limit, limit)
        thrust = np.where(burned < self.tank_kg - self.reserve_kg, thrust, 0.0)
        step = self.slew_n_s * dt  # no step in the command: the payload's swing is not kicked
        thrust = np.clip(thrust, extra[:, LAST_THRUST] - step, extra[:, LAST_THRUST] + step)
        wanted = np.clip(thrust, -self.max_thrust_n, self.max_thrust_n)
        pulses = extra[:, PULSES]
        if self.pulse_density:  # whole-period pulses whose running mean is the wanted thrust
            pulses = pulses + wanted / self.max_thrust_n
            fired = np.clip(np.rint(pulses), -1.0, 1.0)
            pulses = pulses - fired
            thrust = fired * self.max_thrust_n
        else:
            thrust = wanted
        burned = burned + np.abs(thrust) * dt / (self.isp_s * STANDARD_GRAVITY_M_S2)
        return thrust, np.column_stack([burned, fixed.astype(float), y, vy, altitude, wanted,
                                        pulses])


class MissionFlightLaw(FlightLaw):
    """``flight_law_mission``: ``flight_law`` for the mission.  The window is held open only for
    a predicted miss beyond ``coast_miss_m`` = 800 m (``coast_miss_max_m`` inf): a miss beyond
    the lander's divert, which reaches about 610 m from rest (``chute_env.mission``'s defaults:
    1.9 m/s^2 for 36 s), that thrust to the hand-over can still bring within it.  Below it the
    thrust tapers from 17 s to go and coasts from 12 s (``taper_s`` 5 s, ``coast_s`` 12 s) and
    the divert takes the miss.  ``flight_law`` holds the window open for a predicted miss of
    60-200 m and coasts from 6 s to go instead, which brings more hand-overs within 100 m and
    leaves more separations unsafe (the late thrust swings the payload).  Chosen on validation
    episodes (``agents/catalogue.json``)."""

    default_coast_s = 12.0
    default_taper_s = 5.0
    default_coast_miss_m = 800.0
    default_coast_miss_max_m = math.inf
