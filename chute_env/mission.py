"""The mission after the parachute phase: backshell avoidance, the powered divert, touchdown.

At the hand-over altitude (1000 m) the lander (the env's payload) separates from the backshell
and the parachute, falls free, flies the backshell-avoidance manoeuvre and then its powered
descent to touchdown.  Whatever lateral offset y0 and lateral velocity v0 the parachute phase
hands over, the powered descent must null them before touchdown.  This module is the one model
of that: :class:`PoweredDescent` (the lander's engines and timeline, every number a setting with
its source), :func:`touchdown` (the outcome of one hand-over state), :func:`landed_mass_kg` and
:func:`mission_reward` (the env's opt-in ``reward="mission"``).

Model (closed form, kept from 0.2.0 and extended by the avoidance and the budget)
--------------------------------------------------------------------------------
1. Avoidance: for ``avoidance_time_s`` after separation (free fall, then the sideways move away
   from the backshell) the lander coasts in the plane of the model: y1 = y0 + v0 t_avoid.  The
   sideways move is flown out of that plane (Phoenix and InSight move away from the backshell,
   whose drift is not in the plane of the target), so it costs ``avoidance_dv_m_s`` and moves
   nothing toward the target.
2. Divert: the lateral channel of the rest of the descent, T = separation_to_touchdown_s -
   avoidance_time_s, as a double integrator y'' = u, |u| <= a (``divert_acceleration_m_s2``),
   uncoupled from the vertical channel, with the cost int |u| dt (minimum fuel, fixed final
   time; Athans & Falb, *Optimal Control*, 1966, Sec. 8-7): bang-off-bang, or burns of one sign
   on the singular arc (:func:`divert_dv_m_s`).  Feasible when (y1, v0) lies inside the
   minimum-time isochrone of T (:func:`minimum_time_s`).
3. Touchdown: a feasible divert lands on the target (it aims there, not at the edge of the
   pinpoint circle).  Otherwise the lander flies the divert of
   least landing error (the first stage of Acikmese, Blackmore & Scharf's two-stage landing
   guidance): full authority toward the target, then braking to zero lateral speed at T; the
   touchdown miss is the distance left (:func:`least_miss_m`).  A lateral speed the engines
   cannot null within T (|v0| > a T) is no safe touchdown: miss None.
4. Propellant: vertical (the separation speed plus the gravity loss over the whole powered
   descent, g T_sep, an ideal lower bound), avoidance and divert Delta-v at the engines' Isp for
   the lander mass (Tsiolkovsky).  More than ``propellant_budget_kg`` is no safe touchdown.

Parameters and their sources (each a field of :class:`PoweredDescent`)
----------------------------------------------------------------------
* ``lander_mass_kg`` 287.8 kg: the env's payload (Trovarelli & Mooij Table 2, m_pl, a Mars
  Pathfinder-class mass; Phoenix landed about 350 kg).
* ``engine_count`` 12, ``engine_thrust_n`` 302 N: InSight's twelve descent engines, "each
  generating about 68 pounds of thrust as they pulse on and off 10 times per second, first
  moving the spacecraft to one side to avoid the falling parachute and aeroshell" (NASA's
  landing press material, Nov. 2018; 68 lbf = 302 N); Phoenix flew twelve pulse-firing descent
  thrusters of the same class (Lockheed Martin, Space.com 2008).
* ``engine_isp_s`` 215 s: pulse-mode hydrazine engines of this class; the 400 N engine flown on
  ExoMars 2016's EDM gave 212-220 s (shared/REFERENCES.md); the middle of that range, pulsed.
* ``separation_to_touchdown_s`` 41 s: InSight, "the lander separates from its backshell and
  parachute with 41 seconds remaining to touchdown" (NASA/JPL InSight EDL timeline); Phoenix
  43 s from about 1 km (NASA/JPL landing timeline, 4:53:09 to 4:53:52).
* ``separation_speed_m_s`` 60 m/s: InSight at separation, "descending at about 134 mph"
  (60 m/s); Phoenix about 56 m/s.
* ``avoidance_time_s`` 5 s and ``avoidance_dv_m_s`` 10 m/s: InSight falls free for 1 s before
  its engines fire (Phoenix 0.5 s, throttling up 3 s after separation), then moves sideways
  first.  Assumption, stated: 5 s in all (free fall, throttle-up and the move), a sideways
  speed of 5 m/s built up and taken out again (10 m/s).
* ``max_tilt_deg`` 20 deg and the divert authority: the lander's engines are fixed to it, so it
  accelerates sideways by tilting: a = (g + a_brake) tan(tilt), with a_brake the mean vertical
  braking (``separation_speed_m_s / separation_to_touchdown_s``) and g the Mars surface gravity
  (3.7114 m/s^2, Acikmese & Ploen 2007), capped by what the engines give beside the vertical
  need, sqrt(a_T^2 - (g + a_brake)^2).  The tilt limit is an assumption, stated: the radar
  beams and the landing camera must keep the ground in view.  ``divert_acceleration_m_s2``
  overrides the derived authority (the crossover of ``python -m eval.crossover`` sweeps it).
* ``propellant_budget_kg`` 40 kg: an assumption, stated: the ideal vertical need of this
  timeline (about 27 kg) with a margin of about 50 % for the avoidance and the divert.

Landed mass (:func:`landed_mass_kg`): at a fixed entry mass, the mass on the surface is the
lander's separation mass less its powered-descent propellant, less the backshell guidance
system a guided policy needs, whose mass comes out of the lander's: the thrusters and the
propellant loaded for the parachute phase (both jettisoned with the backshell, used or not).
Hardware model: six 500 N-class hydrazine thrusters of about 2 kg each (Trovarelli & Mooij
Sec. IV: "a 500 N hydrazine thruster weighs about 2 kg"; their 20 kg system is 8 kg of
propellant, six thrusters and the tank; ``backshell_hardware_kg`` 12 kg: the thrusters, the
tank's mass left in the 20 kg).  An unguided descent (no thrust at all) carries none of it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from chute_env.params import STANDARD_GRAVITY_M_S2, Payload
from chute_env.validation import check_number

MARS_GRAVITY_M_S2 = 3.7114  # Acikmese & Ploen 2007, g
BACKSHELL_HARDWARE_KG = 12.0  # Trovarelli & Mooij Sec. IV: six ~2 kg thrusters (20 kg less 8 kg)
PINPOINT_RADIUS_M = 100.0  # Trovarelli & Mooij Sec. I: NASA's pinpoint-landing requirement
# separation safety (assumptions, stated; the report's sensitivity table varies them): the lander
# separates with its engines and radar fixed to it; beyond these the first burn pushes it back
# toward the backshell before its attitude control captures it (Phoenix: 0.5 s free fall,
# engines up 3 s after separation)
SEPARATION_ATTITUDE_DEG = 15.0
SEPARATION_RATE_DEG_S = 15.0
# reward="mission": the terminal reward of a mission success and the mass [kg] worth one unit
MISSION_SUCCESS_REWARD = 10.0
MISSION_MASS_SCALE_KG = 10.0
# below any touchdown's terminal reward (at least -1 - a divert's lateral propellant / 10 kg)
MISSION_LOST_REWARD = -5.0


# field -> allowed range (PoweredDescent checks each with chute_env.validation.check_number)
_RANGES = {"lander_mass_kg": (1.0, 100000.0), "engine_count": (1, 100),
           "engine_thrust_n": (0.0, 1e7), "engine_isp_s": (1.0, 1000.0),
           "separation_to_touchdown_s": (1.0, 600.0), "separation_speed_m_s": (0.0, 500.0),
           "avoidance_time_s": (0.0, 600.0), "avoidance_dv_m_s": (0.0, 1000.0),
           "max_tilt_deg": (0.0, 89.0), "propellant_budget_kg": (0.0, 100000.0),
           "separation_attitude_deg": (0.0, 180.0), "separation_rate_deg_s": (0.0, 10000.0),
           "pinpoint_radius_m": (0.0, 10000.0), "backshell_hardware_kg": (0.0, 10000.0),
           "divert_acceleration_m_s2": (0.0, 1000.0)}


@dataclass(frozen=True)
class PoweredDescent:
    """The lander after the hand-over (the module docstring: model and sources)."""

    lander_mass_kg: float = Payload().mass_kg  # Trovarelli & Mooij Table 2, m_pl
    engine_count: int = 12  # InSight, Phoenix: twelve pulsed descent engines
    engine_thrust_n: float = 302.0  # InSight: "about 68 pounds of thrust" each
    engine_isp_s: float = 215.0  # 212-220 s, the flown 400 N class (ExoMars EDM)
    separation_to_touchdown_s: float = 41.0  # InSight EDL timeline
    separation_speed_m_s: float = 60.0  # InSight: about 134 mph at separation
    avoidance_time_s: float = 5.0  # assumption: free fall (InSight 1 s) + throttle-up + move
    avoidance_dv_m_s: float = 10.0  # assumption: 5 m/s sideways, built up and taken out
    max_tilt_deg: float = 20.0  # assumption: radar and camera keep the ground in view
    propellant_budget_kg: float = 40.0  # assumption: ~27 kg vertical need + ~50 % margin
    separation_attitude_deg: float = SEPARATION_ATTITUDE_DEG
    separation_rate_deg_s: float = SEPARATION_RATE_DEG_S
    pinpoint_radius_m: float = PINPOINT_RADIUS_M
    backshell_hardware_kg: float = BACKSHELL_HARDWARE_KG
    divert_acceleration_m_s2: float | None = None  # None: derived from the tilt and thrust

    def __post_init__(self) -> None:
        for name, (low, high) in _RANGES.items():
            value = getattr(self, name)
            if name == "divert_acceleration_m_s2" and value is None:
                continue
            object.__setattr__(self, name, check_number(f"powered_descent.{name}", value, low, high,
                                                        whole=name == "engine_count"))
        if self.avoidance_time_s >= self.separation_to_touchdown_s:
            raise ValueError(f"powered_descent.avoidance_time_s must be less than "
                             f"separation_to_touchdown_s ({self.separation_to_touchdown_s:g} s), "
                             f"got {self.avoidance_time_s!r}")
        thrust = self.engine_count * self.engine_thrust_n / self.lander_mass_kg
        if thrust <= self.vertical_acceleration_m_s2:
            raise ValueError(f"powered_descent.engine_thrust_n: {self.engine_count} x "
                             f"{self.engine_thrust_n:g} N on {self.lander_mass_kg:g} kg "
                             f"({thrust:.3g} m/s^2) cannot hold Mars gravity and brake from "
                             f"{self.separation_speed_m_s:g} m/s "
                             f"({self.vertical_acceleration_m_s2:.3g} m/s^2): give more thrust")
        carried = self.propellant_budget_kg + self.backshell_hardware_kg
        if carried >= self.lander_mass_kg:
            raise ValueError(f"powered_descent.lander_mass_kg must exceed its propellant budget "
                             f"and the backshell hardware ({carried:g} kg), got "
                             f"{self.lander_mass_kg:g}")
        if self.vertical_propellant_kg > self.propellant_budget_kg:
            raise ValueError(f"powered_descent.propellant_budget_kg must hold at least the "
                             f"vertical need of {self.vertical_propellant_kg:.3f} kg, got "
                             f"{self.propellant_budget_kg!r}")

    # --- derived figures ------------------------------------------------------------------
    @property
    def divert_time_s(self) -> float:
        """The time the divert has: separation to touchdown less the avoidance."""
        return self.separation_to_touchdown_s - self.avoidance_time_s

    @property
    def vertical_acceleration_m_s2(self) -> float:
        """Gravity plus the mean braking the vertical channel needs."""
        return MARS_GRAVITY_M_S2 + self.separation_speed_m_s / self.separation_to_touchdown_s

    @property
    def lateral_acceleration_m_s2(self) -> float:
        """The divert authority: ``divert_acceleration_m_s2`` when given, else the tilt-limited
        lateral acceleration, capped by the thrust left beside the vertical need."""
        if self.divert_acceleration_m_s2 is not None:
            return self.divert_acceleration_m_s2
        vertical = self.vertical_acceleration_m_s2
        thrust = self.engine_count * self.engine_thrust_n / self.lander_mass_kg
        spare = math.sqrt(max(thrust ** 2 - vertical ** 2, 0.0))
        return min(vertical * math.tan(math.radians(self.max_tilt_deg)), spare)

    @property
    def exhaust_speed_m_s(self) -> float:
        return self.engine_isp_s * STANDARD_GRAVITY_M_S2

    @property
    def vertical_dv_m_s(self) -> float:
        """The ideal vertical Delta-v: the separation speed and the gravity loss."""
        return self.separation_speed_m_s + MARS_GRAVITY_M_S2 * self.separation_to_touchdown_s

    @property
    def vertical_propellant_kg(self) -> float:
        return self.propellant_kg(self.vertical_dv_m_s)

    def propellant_kg(self, dv_m_s: float) -> float:
        """Tsiolkovsky: what the lander burns for ``dv_m_s``."""
        return self.lander_mass_kg * -math.expm1(-dv_m_s / self.exhaust_speed_m_s)

    def to_dict(self) -> dict:
        """The settings and the derived authority, for summary.json."""
        return {**asdict(self), "lateral_acceleration_m_s2": self.lateral_acceleration_m_s2,
                "divert_time_s": self.divert_time_s,
                "vertical_propellant_kg": self.vertical_propellant_kg}


def powered_descent(value: PoweredDescent | dict | None) -> PoweredDescent:
    """A PoweredDescent from itself, a dict of overrides of the defaults, or None (defaults);
    an unknown key or a bad value raises ValueError naming it."""
    if value is None:
        return PoweredDescent()
    if isinstance(value, PoweredDescent):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"powered_descent must be a PoweredDescent, a dict of overrides or "
                         f"None, got {value!r}")
    allowed = [f.name for f in fields(PoweredDescent)]
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ValueError(f"unknown powered_descent key(s) {unknown}; allowed: {allowed}")
    return PoweredDescent(**value)


# --- the divert -----------------------------------------------------------------------------
def minimum_time_s(offset_m: float, speed_m_s: float, acceleration_m_s2: float) -> float:
    """The least time in which |u| <= a takes (y0, v0) to (0, 0): bang-bang with one switch on
    the curve y = -v |v| / (2 a) (the time-optimal double integrator); inf for a = 0 and a
    state off the origin."""
    a = acceleration_m_s2
    if a == 0.0:
        return 0.0 if offset_m == 0.0 and speed_m_s == 0.0 else math.inf
    if offset_m + speed_m_s * abs(speed_m_s) / (2.0 * a) < 0.0:  # mirror: first burn is +a
        offset_m, speed_m_s = -offset_m, -speed_m_s
    # first burn -a until the switching curve, then +a to the origin
    return (speed_m_s + 2.0 * math.sqrt(a * offset_m + 0.5 * speed_m_s ** 2)) / a


def divert_dv_m_s(offset_m: float, speed_m_s: float, time_s: float,
                  acceleration_m_s2: float) -> tuple[float, bool]:
    """(least lateral Delta-v [m/s], feasible) of the divert that nulls the offset and the
    velocity within ``time_s`` under |u| <= a (the module docstring's model).  Infeasible: the
    Delta-v a T of the least-miss divert (:func:`least_miss_m`), never a silent number."""
    y0, v0, t, a = float(offset_m), float(speed_m_s), float(time_s), float(acceleration_m_s2)
    if minimum_time_s(y0, v0, a) > t:
        return a * t, False
    if y0 == 0.0 and v0 == 0.0:
        return 0.0, True
    candidates = []
    # Singular arc: burns of the sign -sign(v0) only, of total length |v0| / a, split between
    # the start (tau1) and the end; the position at T fixes the split.
    if v0 != 0.0:
        c, tau = -math.copysign(a, v0), abs(v0) / a
        if tau < t:
            tau1 = (-(y0 + v0 * t) / c - 0.5 * tau ** 2) / (t - tau)
            if -1e-12 <= tau1 <= tau + 1e-12:
                candidates.append(abs(v0))
    # Bang-off-bang: sigma a for tau1 at the start, -sigma a for tau2 at the end.
    # velocity: v0 + sigma a (tau1 - tau2) = 0; position: y0 + v0 T + sigma a (T tau1 - tau1^2/2
    # - tau2^2/2) = 0, a quadratic in tau1 whose smaller root leaves the longer coast.
    for sigma in (1.0, -1.0):
        d = -sigma * v0 / a  # tau1 - tau2
        p = -sigma * (y0 + v0 * t) / a
        discriminant = (t + d) ** 2 - 4.0 * p - 2.0 * d ** 2
        if discriminant < 0.0:
            continue
        tau1 = 0.5 * ((t + d) - math.sqrt(discriminant))
        tau2 = tau1 - d
        if tau1 >= -1e-12 and tau2 >= -1e-12:
            candidates.append(a * (max(tau1, 0.0) + max(tau2, 0.0)))
    return min(candidates), True


def _reach_m(speed_m_s: float, time_s: float, a: float) -> float:
    """The largest displacement toward +y that ends at zero speed after ``time_s``: +a until
    the velocity meets the braking line a (T - t), then -a (needs v0 <= a T)."""
    switch = (a * time_s - speed_m_s) / (2.0 * a)
    return speed_m_s * switch + 0.5 * a * switch ** 2 + 0.5 * a * (time_s - switch) ** 2


def least_miss_m(offset_m: float, speed_m_s: float, time_s: float,
                 acceleration_m_s2: float) -> float | None:
    """The least |y(T)| with v(T) = 0 under |u| <= a from (y0, v0): 0 inside the isochrone;
    None when the speed cannot be nulled in time (|v0| > a T)."""
    a, t = float(acceleration_m_s2), float(time_s)
    if abs(speed_m_s) > a * t:
        return None
    if a == 0.0:
        return abs(offset_m + speed_m_s * t)
    low = offset_m - _reach_m(-speed_m_s, t, a)
    high = offset_m + _reach_m(speed_m_s, t, a)
    return 0.0 if low <= 0.0 <= high else min(abs(low), abs(high))


@dataclass(frozen=True)
class Touchdown:
    """The outcome of one hand-over state (:func:`touchdown`)."""

    touchdown_miss_m: float | None  # None: no safe touchdown (speed not nulled)
    divert_dv_m_s: float
    divert_feasible: bool  # reaches the target within the authority and the propellant budget
    lander_propellant_kg: float  # vertical + avoidance + divert
    separation_safe: bool
    mission_success: bool


def touchdown(offset_m: float, speed_m_s: float, attitude_deg: float, rate_deg_s: float,
              descent: PoweredDescent) -> Touchdown:
    """The touchdown outcome of a hand-over (payload offset [m] and lateral velocity [m/s], its
    attitude from vertical [deg] and swing rate [deg/s]): the module docstring's model.
    ``divert_feasible``: the divert reaches the target within the authority and the budget.
    Mission success: a safe separation, the propellant within the budget and a touchdown
    within the pinpoint radius (a divert that falls short of the target may still end inside
    it)."""
    y1 = offset_m + speed_m_s * descent.avoidance_time_s
    t, a = descent.divert_time_s, descent.lateral_acceleration_m_s2
    dv, feasible = divert_dv_m_s(y1, speed_m_s, t, a)
    miss = 0.0 if feasible else least_miss_m(y1, speed_m_s, t, a)
    propellant = descent.propellant_kg(descent.vertical_dv_m_s + descent.avoidance_dv_m_s + dv)
    within_budget = propellant <= descent.propellant_budget_kg
    safe = bool(abs(attitude_deg) <= descent.separation_attitude_deg
                and abs(rate_deg_s) <= descent.separation_rate_deg_s)
    success = bool(safe and within_budget and miss is not None
                   and miss <= descent.pinpoint_radius_m)
    return Touchdown(None if miss is None else float(miss), float(dv),
                     bool(feasible and within_budget), float(propellant), safe, success)


def landed_mass_kg(lander_propellant_kg: float, guided: bool, loaded_propellant_kg: float,
                   descent: PoweredDescent) -> float:
    """The mass on the surface at a fixed entry mass (the module docstring): the lander less
    its powered-descent propellant, less the backshell guidance system (hardware and the
    parachute-phase propellant loaded) when the policy is guided."""
    system = descent.backshell_hardware_kg + loaded_propellant_kg if guided else 0.0
    return descent.lander_mass_kg - lander_propellant_kg - system


def mission_reward(outcome: Touchdown | None, descent: PoweredDescent) -> float:
    """The terminal reward of ``reward="mission"`` (the env adds -propellant /
    MISSION_MASS_SCALE_KG at each step for the parachute phase): MISSION_SUCCESS_REWARD for a
    mission success, less the lander's avoidance and divert propellant per
    MISSION_MASS_SCALE_KG (its vertical need is the same for every policy), less the touchdown
    miss per km (capped at 1; 1 for no safe touchdown).  ``outcome`` None (an episode cut off by
    the time limit, or a numerical failure): MISSION_LOST_REWARD, below any touchdown's."""
    if outcome is None:
        return MISSION_LOST_REWARD
    miss = outcome.touchdown_miss_m
    shortfall = 1.0 if miss is None else min(miss / 1000.0, 1.0)
    lateral_kg = outcome.lander_propellant_kg - descent.vertical_propellant_kg
    return ((MISSION_SUCCESS_REWARD if outcome.mission_success else 0.0) - shortfall
            - lateral_kg / MISSION_MASS_SCALE_KG)
