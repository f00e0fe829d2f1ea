"""Flight hardware: pulsed thrusters and a navigation system, as opt-in env settings.

``thrusters="pulsed"`` (env argument; default ``"ideal"``: a continuous, instantaneous,
perfectly aimed thrust) flies an opposed pair of on/off hydrazine thrusters on the backshell,
``plus`` pushing toward +y and ``minus`` toward -y when the backshell hangs vertically, each of
nominal thrust T_max (the episode's dispersed ``Thrusters.max_thrust_n``), driven by pulse-width
modulation: a command a in [-1, 1] opens the valve of the thruster on its side for
|a| x the control period at the start of the period.  The model (:class:`ThrusterConditions`,
each number an episode condition a suite can set):

* on-time quantised to ``on_time_quantum_s``; an on-time below ``min_on_time_s`` (the minimum
  impulse bit) is rounded to 0 or to the minimum, whichever is nearer, so the delivered impulse
  of a period is the commanded one to within half a minimum impulse bit plus half a quantum;
* valve opening and closing delays after the command edges; a command that runs to the end of
  a period and on into the next keeps the valve open (no edge);
* first-order thrust build-up (``rise_time_constant_s``) while the valve is open and tail-off
  (``tail_time_constant_s``) after it closes: a pulse whose valve is open for D delivers
  T_max (D - tau_rise L + tau_tail L), L = 1 - exp(-D / tau_rise) the level reached, part of it
  in the next period (with the defaults a long pulse delivers 5 ms of T_max more than its
  command, a short one less: within one minimum impulse bit either way);
* per-thruster thrust magnitude factors and in-plane misalignments (a misaligned thruster's
  force has a component T sin(delta) along the backshell axis and T cos(delta) across it);
* a usable-propellant capacity: no thrust once the tank is empty;
* a failure: one thruster left at ``failure_fraction`` of its thrust (0: failed off) once the
  payload is below ``failure_altitude_m``.

The thrust history is integrated within the control period at the physics step (each physics
step holds the exact mean thrust of that step), not averaged over the period.

Numbers: representative of several-hundred-newton hydrazine monopropellant engines of the
class flown for descent and attitude control (e.g. Aerojet Rocketdyne's MR-104 (440 N) and
MR-107 families; the valve and catalyst-bed figures of Sutton & Biblarz, *Rocket Propulsion
Elements*, 9th ed., ch. 8 on monopropellant thrusters): electrical minimum on-time 20 ms,
valve opening delay 15 ms and closing delay 10 ms, thrust build-up to 90 % in about 45 ms
(first order, 20 ms) and tail-off with 30 ms, thrust repeatability of a few per cent and a
thrust-vector alignment tolerance of about 0.25 deg (the ``flight`` preset's 3-sigma spreads).
They are rounded class values, not one data sheet: every one is a condition to override.

``navigation="flight"`` (default ``"truth"``) observes a navigation solution instead of the
truth: :class:`NavigationSensors`, fused by an error-state Kalman filter in the env (see
``chute_env.physics.navigation``).  ``navigation="flight-v2"`` is the second navigation model
(flight setting v2): the same IMU and filter, with the terrain-relative fixes and the radar of
:class:`NavigationConditions`, an episode condition.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from chute_env.validation import check_number

THRUSTER_SIDES = ("none", "plus", "minus")  # the failed thruster of ThrusterConditions
THRUSTER_MODELS = ("ideal", "pulsed")
NAVIGATION_MODELS = ("truth", "flight", "flight-v2")
FLIGHT_NAVIGATION = ("flight", "flight-v2")  # the models that observe a navigation solution


# the accepted range of each numeric field of ThrusterConditions (the suite schema's too)
THRUSTER_RANGES = {
    "min_on_time_s": (0.0, 0.5), "on_time_quantum_s": (0.0, 0.1), "open_delay_s": (0.0, 0.5),
    "close_delay_s": (0.0, 0.5), "rise_time_constant_s": (0.0, 0.5),
    "tail_time_constant_s": (0.0, 0.5), "scale_plus": (0.0, 1.5), "scale_minus": (0.0, 1.5),
    "misalignment_plus_rad": (-0.2, 0.2), "misalignment_minus_rad": (-0.2, 0.2),
    "propellant_kg": (0.0, 1.0e4), "failure_altitude_m": (0.0, 2.0e4),
    "failure_fraction": (0.0, 1.0)}


@dataclass(frozen=True)
class ThrusterConditions:
    """One episode's pulsed-thruster model (ignored by the ideal thrusters)."""

    min_on_time_s: float = 0.020
    on_time_quantum_s: float = 0.002
    open_delay_s: float = 0.015
    close_delay_s: float = 0.010
    rise_time_constant_s: float = 0.020
    tail_time_constant_s: float = 0.030
    scale_plus: float = 1.0  # thrust magnitude factor of the +y thruster
    scale_minus: float = 1.0
    misalignment_plus_rad: float = 0.0  # in-plane thrust misalignment of the +y thruster
    misalignment_minus_rad: float = 0.0
    propellant_kg: float = 1000.0  # usable propellant (the default never runs out)
    failed_thruster: str = "none"  # "none", "plus" or "minus"
    failure_altitude_m: float = 0.0  # the failure acts while the payload is below this
    failure_fraction: float = 0.0  # thrust left to the failed thruster (0: failed off)

    def __post_init__(self) -> None:
        for name, (low, high) in THRUSTER_RANGES.items():
            check_number(f"thrusters.{name}", getattr(self, name), low, high)
        if self.failed_thruster not in THRUSTER_SIDES:
            raise ValueError(f"thrusters.failed_thruster must be one of {list(THRUSTER_SIDES)}, "
                             f"got {self.failed_thruster!r}")


@dataclass(frozen=True)
class NavigationSensors:
    """The navigation system of ``navigation="flight"`` (1-sigma figures, SI units).

    * Terrain-relative navigation (TRN) position fixes of the Mars 2020 Lander Vision System
      class (Johnson et al., "Mars 2020 Lander Vision System Flight Performance", AIAA SciTech
      2022): map-relative fixes below about 4.2 km (after heat-shield separation), within the
      40 m requirement (here 15 m 1-sigma, 1 Hz); before the first fix the lateral position
      relative to the target is the inertial solution propagated from entry, whose error the
      MSL-heritage system bounds at about 3.2 km (here 1 km 1-sigma).
    * Velocity and attitude from a tactical-grade IMU of the LN-200S class flown on MSL and
      Mars 2020 (accelerometer bias about 300 micro-g, gyro bias about 1 deg/h), aided by the
      fixes; pitch rates from its gyros (per-sample noise); the canopy's attitude and rate are
      inferred from riser geometry (a coarser figure).
    * Altitude and vertical speed from the radar altimeter / velocimeter (MSL Terminal Descent
      Sensor class).
    * A measurement-to-command latency of whole control periods.
    """

    prior_position_m: float = 1000.0
    prior_velocity_m_s: float = 0.5
    fix_position_m: float = 15.0
    fix_below_altitude_m: float = 4200.0  # payload altitude of the first fix
    fix_period_s: float = 1.0
    accelerometer_bias_m_s2: float = 2.9e-3  # 300 micro-g
    velocity_random_walk_m_s_sqrt_s: float = 1.0e-3
    attitude_rad: float = 0.0035  # 0.2 deg: backshell and payload (IMU alignment)
    gyro_bias_rad_s: float = 4.8e-6  # 1 deg/h
    rate_rad_s: float = 0.002
    canopy_attitude_rad: float = 0.035  # 2 deg: inferred from the riser geometry
    canopy_rate_rad_s: float = 0.02
    altitude_m: float = 5.0
    vertical_speed_m_s: float = 0.2
    latency_steps: int = 1

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name != "latency_steps":
                check_number(f"navigation_sensors.{f.name}", getattr(self, f.name), 0.0, 1.0e5,
                             low_open=f.name == "fix_period_s")
        check_number("navigation_sensors.latency_steps", self.latency_steps, 0, 10, integer=True)


@dataclass(frozen=True)
class NavigationConditions:
    """One episode's terrain-relative navigation and radar under ``navigation="flight-v2"``
    (1-sigma figures, SI units; the IMU, the prior and the latency stay
    :class:`NavigationSensors`').  Sources: shared/REFERENCES.md.

    * A TRN fix measures the payload's lateral position with an error that is a map-tie bias
      (``map_tie_bias_m``: the map's registration in the frame the target is defined in,
      constant over the episode) plus a first-order Gauss-Markov error (``trn_sigma_m``,
      correlation time ``trn_correlation_time_s``): the Lander Vision System's output is
      itself an EKF solution, correlated in time (Johnson et al., AAS GN&C 2017; AIAA SciTech
      2022-1214: TRN error budget 60 m, best pre-landing estimate 33 m, flown 5 m).  The env's
      filter fuses the fixes as white noise of ``trn_sigma_m``: it knows neither the bias nor
      the correlation.  The defaults put the 99th percentile of the hand-over knowledge error
      in the 33-60 m band of the best estimate and the budget (docs/flight.md).
    * Fixes start ``first_fix_delay_s`` after the payload crosses
      ``NavigationSensors.fix_below_altitude_m`` (coarse landmark matching begins at 4200 m,
      fine matching feeds the EKF a few seconds later), and a fix is valid only while the
      camera's body, the payload (the descent stage carries the LVS camera), is within
      ``fix_max_off_nadir_rad`` of nadir and turns slower than ``fix_max_rate_rad_s`` (the
      LVS's about 45 deg and 50 deg/s); a fix due while the camera swings is skipped.
    * Below ``radar_lock_altitude_m`` (Mars 2020: radar lock at about 6.6 km) the radar
      measures the payload's ground-relative velocity each control step with
      ``radar_velocity_m_s`` (MSL Terminal Descent Sensor class: decimetre per second; Pollard &
      Chen 2009) and its altitude with ``altitude_fraction`` of the range (better than 2 %);
      above the lock the altitude is the inertial solution's (``NavigationSensors.altitude_m``).
    * The canopy's attitude and rate are not observed (obs[4] and obs[7] hold 0; no flight
      sensor measures them) unless ``observe_canopy`` is True in the env's settings.
    """

    map_tie_bias_m: float = 0.0
    trn_sigma_m: float = 12.0
    trn_correlation_time_s: float = 30.0
    first_fix_delay_s: float = 3.0
    fix_max_off_nadir_rad: float = 0.785398163397448  # 45 deg
    fix_max_rate_rad_s: float = 0.872664625997165  # 50 deg/s
    radar_lock_altitude_m: float = 6600.0
    radar_velocity_m_s: float = 0.1
    altitude_fraction: float = 0.02

    def __post_init__(self) -> None:
        for name, low, high in (("map_tie_bias_m", -500.0, 500.0), ("trn_sigma_m", 0.0, 500.0),
                                ("trn_correlation_time_s", 0.1, 1.0e4),
                                ("first_fix_delay_s", 0.0, 60.0),
                                ("fix_max_off_nadir_rad", 0.0, 3.15),
                                ("fix_max_rate_rad_s", 0.0, 100.0),
                                ("radar_lock_altitude_m", 0.0, 2.0e4),
                                ("radar_velocity_m_s", 0.0, 10.0),
                                ("altitude_fraction", 0.0, 0.5)):
            check_number(f"navigation.{name}", getattr(self, name), low, high)
