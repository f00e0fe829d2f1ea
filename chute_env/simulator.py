"""Python-level handle on the compiled models: initial states, step-size selection, integration.

The env, the paper reproduction and the tests all go through :class:`Simulator`, which packs the
parameters once and then calls the kernel with float64 arrays only (one compiled signature).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from chute_env.aerodynamics import coefficient_table
from chute_env.params import Dispersion, Vehicle, pack
from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.validation import check_number
from chute_env.wind import WindField

RK4_STABILITY_LIMIT = 2.78  # |lambda| dt on the imaginary axis with margin (exact: 2 sqrt 2)
# The riser modes' limit is linearised with the chain hanging aligned; in flight the canopy swings
# across its riser (a crosswind at the start, gusts, turbulence, thrust) and the riser's axial
# spring then acts on the canopy's hinge 20.7 m from its COM, a mode several times stiffer.  A
# step above this margin of it is refused.  Measured (python -m eval.divergence, issue 31 item 7):
# the strongest validated winds at the corners of the dispersions diverge from 0.29 of the limit
# up (a 70 m/s start wind with a 30 m/s step gust and 10 m/s turbulence), a 40 m/s wind alone from
# 0.38; the default step (ACCURACY_FRACTION) stays accepted at the lightest mass dispersion,
# 0.25 / sqrt(0.8) = 0.2795.  0.7 (until 0.2.x) let a 40 m/s wind diverge within 0.2 s.
STABILITY_MARGIN = 0.28
# The canopy's aerodynamic modes at a fast start are linearised at the start itself: 300 and
# 1000 m/s starts with those winds at the dispersions' corners fly to 0.7 of their limit.
START_MARGIN = 0.7
# The largest wind at the canopy at the start (constant, shear, gust and turbulence together) per
# m/s of descent speed: the chain starts moving straight down, so the start wind turns the canopy's
# airflow at once, by up to atan(0.7) = 35 deg.  Measured with a 30 m/s step gust, 10 m/s
# turbulence and a 10 m/s vertical wind at the dispersions' corners: 0.7 flies at STABILITY_MARGIN
# from the terminal speed to 100 m/s (70 m/s at the default 100 m/s; 75-80 m/s there diverge
# from 0.27 of the limit), and so does the strongest start the bounds blow (120 m/s) at 200-500
# m/s; the presets' starts stay below 59 m/s (20,000 stress draws).
START_WIND_RATIO = 0.7
# The canopy swung across its riser: the upper riser's axial spring then pulls on the canopy's
# hinge with the whole hinge distance as arm (swing_step_limit_s: that mode's RK4 limit at 90 deg,
# the canopy's own inertia; a bound the flight never reaches).  The MPF's STABILITY_MARGIN, measured
# on its hanging limit, is 1.32 x its swing limit; a vehicle whose swing limit is the lower, in
# that proportion, takes its limit from it (stable_step_limit_s).  Measured (python -m
# eval.divergence, vehicle overrides at 0.5-2 x, issue 31 item 7): steps from 1.34 x the swing
# limit diverged at the lightest dispersion corner (canopy mass x 1.5), from 1.53 x without.
# Accuracy: the risers' axial modes are nearly undamped, so RK4's phase error accumulates over
# the descent.  A step of this fraction of the stability limit keeps positions within 1 mm and
# attitudes within 0.01 deg of a DOP853 reference over a whole descent (tests/test_physics.py;
# 0.35 gives 1.3 mm).  At this step RK4 also damps the riser ringing numerically, which the
# bilateral springs of the paper would not.
ACCURACY_FRACTION = 0.25
MODELS = {"multibody": kernel.MULTIBODY, "rigid": kernel.RIGID}


def initial_state(vehicle: Vehicle, canopy_altitude_m: float = 6000.0,
                  descent_speed_m_s: float = 100.0, offset_m: float = 0.0) -> np.ndarray:
    """Tables 5/6: all bodies hanging vertically (theta = -90 deg), moving straight down, risers
    unstretched; the backshell and payload altitudes follow from the hinge geometry."""
    pc, bs, pl, r = vehicle.parachute, vehicle.backshell, vehicle.payload, vehicle.risers
    z1 = canopy_altitude_m
    z2 = z1 - pc.hinge_distance_m - r.upper_length_m - bs.upper_hinge_m
    z3 = z2 - bs.lower_hinge_m - r.lower_length_m - pl.hinge_m
    state = np.zeros(L.N_STATE)
    for body, z in enumerate((z1, z2, z3)):
        state[body * L.BODY + L.Y] = offset_m
        state[body * L.BODY + L.Z] = z
        state[body * L.BODY + L.THETA] = -math.pi / 2
        state[body * L.BODY + L.VZ] = -descent_speed_m_s
    return state


def rigid_initial_state(altitude_m: float, speed_m_s: float, flight_path_deg: float,
                        attitude_deg: float | None = None, offset_m: float = 0.0) -> np.ndarray:
    """COM state of the rigid-body model: speed along the flight-path angle, attitude = gamma."""
    gamma = math.radians(flight_path_deg)
    theta = gamma if attitude_deg is None else math.radians(attitude_deg)
    return np.array([offset_m, altitude_m, theta, speed_m_s * math.cos(gamma),
                     speed_m_s * math.sin(gamma), 0.0])


def jacobian(model: str, state: np.ndarray, params: np.ndarray, aero: np.ndarray,
             thrust_n: float = 0.0, wind: tuple[np.ndarray, np.ndarray] | None = None,
             relative_step: float = 1e-6) -> np.ndarray:
    """Central-difference Jacobian of the model's state derivative at ``state``."""
    w, table = wind if wind is not None else WindField().build(None, 0.0, 1.0)
    code = MODELS[model]
    n = state.size
    jac = np.empty((n, n))
    plus, minus = np.empty(n), np.empty(n)
    for j in range(n):
        h = relative_step * max(1.0, abs(state[j]))
        x = state.copy()
        x[j] += h
        kernel.rhs(code, x, params, aero, w, table, thrust_n, 0.0, plus)
        x[j] -= 2 * h
        kernel.rhs(code, x, params, aero, w, table, thrust_n, 0.0, minus)
        jac[:, j] = (plus - minus) / (2 * h)
    return jac


@functools.lru_cache(maxsize=64)
def stable_step_limit_s(vehicle: Vehicle, canopy_altitude_m: float = 6000.0) -> float:
    """RK4 stability limit [s] of the riser geometry: the hanging one
    (:func:`hanging_step_limit_s`), or where the swung canopy's mode is the stiffer in the MPF's
    proportion (its hanging limit per swing limit), that mode's (cached per vehicle)."""
    hanging = hanging_step_limit_s(vehicle, canopy_altitude_m)
    mpf = Vehicle()
    return min(hanging, hanging_step_limit_s(mpf, canopy_altitude_m)
               * (swing_step_limit_s(vehicle) / swing_step_limit_s(mpf)))


@functools.lru_cache(maxsize=64)
def hanging_step_limit_s(vehicle: Vehicle, canopy_altitude_m: float = 6000.0) -> float:
    """RK4 stability limit [s] of the stiffest linearised mode of this riser geometry (computed
    once per vehicle: the result is cached, keyed by the frozen vehicle's parameters).

    The riser modes are computed from the Jacobian of the multibody at the hanging state with the
    risers loaded by the static weight (the lateral stiffness of a loaded riser is tension/length).
    """
    params = pack(vehicle)
    aero = coefficient_table(vehicle.parachute)
    state = hanging_state(vehicle, params, aero, canopy_altitude_m)
    stiffest = np.max(np.abs(np.linalg.eigvals(jacobian("multibody", state, params, aero))))
    return RK4_STABILITY_LIMIT / stiffest


def swing_step_limit_s(vehicle: Vehicle) -> float:
    """RK4 stability limit [s] of the canopy swung 90 deg across its upper riser: the riser's
    axial spring on the canopy's hinge (arm: the hinge distance) and on the backshell."""
    pc, bs = vehicle.parachute, vehicle.backshell
    rate2 = vehicle.risers.stiffness_n_m * (1.0 / pc.mass_kg + 1.0 / bs.mass_kg
                                            + pc.hinge_distance_m**2 / pc.inertia_kg_m2)
    return RK4_STABILITY_LIMIT / math.sqrt(rate2)


@functools.lru_cache(maxsize=256)
def start_step_limit_s(vehicle: Vehicle, canopy_altitude_m: float, descent_speed_m_s: float,
                       density_scale: float = 1.0, aero_scale: float = 1.0) -> float:
    """RK4 stability limit [s] of the stiffest linearised mode at the start of a descent: at high
    speed the canopy's aerodynamic modes (their rates grow with the dynamic pressure) are stiffer
    than the riser modes (at the default 100 m/s they are not: the limit is the hanging one).
    Cached, keyed by the arguments."""
    params = pack(vehicle, density_scale=density_scale, aero_scale=aero_scale)
    aero = coefficient_table(vehicle.parachute)
    state = initial_state(vehicle, canopy_altitude_m, descent_speed_m_s)
    stiffest = np.max(np.abs(np.linalg.eigvals(jacobian("multibody", state, params, aero))))
    return min(RK4_STABILITY_LIMIT / stiffest, stable_step_limit_s(vehicle))


def largest_step_s(limit_s: float, mass_scale: float = 1.0,
                   margin: float = STABILITY_MARGIN) -> float:
    """The largest physics step [s] :func:`check_step_s` accepts."""
    return margin * limit_s * math.sqrt(mass_scale)


def check_step_s(name: str, step_s: float, limit_s: float, where: str,
                 mass_scale: float = 1.0, margin: float = STABILITY_MARGIN) -> None:
    """Refuse a physics step ``step_s`` above ``margin`` x the RK4 stability limit ``limit_s``
    of the stiffest mode of ``where`` (the vehicle, or the condition that stiffens it):
    STABILITY_MARGIN for the riser modes, START_MARGIN for the start's aerodynamic modes.
    ``mass_scale``: a mass dispersion; the riser modes go as sqrt(k / m), so lighter bodies
    lower the limit by sqrt(mass_scale).  The error names the step's setting ``name``, the
    largest step allowed and the step."""
    largest = largest_step_s(limit_s, mass_scale, margin)
    if step_s > largest:
        raise ValueError(f"{name} must be at most {largest:.4g} s for {where} "
                         f"({margin} x the RK4 stability limit of its stiffest mode), "
                         f"got {step_s!r}")


def check_start_wind(wind_m_s: float, descent_speed_m_s: float) -> None:
    """Refuse a start whose wind at the canopy (``wind_m_s``, everything the conditions blow
    there at t = 0) is above START_WIND_RATIO x the descent speed."""
    largest = START_WIND_RATIO * descent_speed_m_s
    if abs(wind_m_s) > largest:
        raise ValueError(f"conditions: the wind at the canopy's start (wind_m_s, shear, gust and "
                         f"turbulence together) must be at most {START_WIND_RATIO} x the descent "
                         f"speed ({largest:.4g} m/s at {descent_speed_m_s:g} m/s), got "
                         f"{wind_m_s:.4g} m/s")


def terminal_speed_m_s(vehicle: Vehicle, altitude_m: float) -> float:
    """The vertical descent speed [m/s] at which the canopy's drag (C_D0, Sec. IV) carries the
    vehicle's weight at ``altitude_m`` (Eqs. 9 and 11).  A slower start falls with its risers
    barely loaded and the canopy's aerodynamics weak: thrust folds the chain, the canopy swings
    across its riser and diverges (measured, python -m eval.divergence: 0.6 of it at 6000 m and
    0.75 at 20000 m diverge at the default step; 0.9 of it flies)."""
    if not vehicle.aerodynamics:  # a verification vehicle: no drag, no floor
        return 0.0
    params = pack(vehicle)
    chute = vehicle.parachute
    weight_n = -vehicle.total_mass_kg * float(kernel.gravity(params, altitude_m))
    drag_n_s2_m2 = 0.5 * float(kernel.density(params, altitude_m)) * chute.reference_area_m2 \
        * chute.cd0
    return math.sqrt(weight_n / drag_n_s2_m2)


def hanging_state(vehicle: Vehicle, params: np.ndarray, aero: np.ndarray,
                  canopy_altitude_m: float) -> np.ndarray:
    """Vertical chain with each riser stretched by the weight hanging below it."""
    state = initial_state(vehicle, canopy_altitude_m, 0.0)
    g = -float(kernel.gravity(params, canopy_altitude_m)) or 3.7
    k = vehicle.risers.stiffness_n_m
    lower = vehicle.payload.mass_kg * g / k
    upper = (vehicle.payload.mass_kg + vehicle.backshell.mass_kg) * g / k
    state[L.BODY + L.Z] -= upper
    state[2 * L.BODY + L.Z] -= upper + lower
    return state


def default_step_s(vehicle: Vehicle, control_period_s: float,
                   limit_s: float | None = None) -> tuple[float, int]:
    """(physics step, substeps per control period): the largest step that divides the control
    period into an integer number of substeps and is at most ACCURACY_FRACTION of the limit
    (``limit_s``, default the riser geometry's ``stable_step_limit_s``)."""
    limit = ACCURACY_FRACTION * (limit_s or stable_step_limit_s(vehicle))
    substeps = max(1, math.ceil(control_period_s / limit - 1e-9))
    return control_period_s / substeps, substeps


class Simulator:
    """One vehicle (multibody or rigid) with its packed parameters, state and wind.

    ``dt_s`` defaults to the accuracy step of the riser geometry; a step beyond the RK4 stability
    limit of the multibody's stiffest mode is rejected with a ValueError.
    """

    def __init__(self, vehicle: Vehicle | None = None, dt_s: float | None = None,
                 model: str = "multibody", dispersion: Dispersion | None = None) -> None:
        if model not in MODELS:
            raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}")
        self.nominal_vehicle = vehicle or Vehicle()
        self.model = model
        self._code = MODELS[model]
        limit = stable_step_limit_s(self.nominal_vehicle)
        self.dt_s = ACCURACY_FRACTION * limit if dt_s is None else check_number(
            "dt_s", dt_s, 0.0, low_open=True)
        check_step_s("dt_s", self.dt_s, limit, "this riser geometry")
        self.step_limit_s = limit
        self.aero = coefficient_table(self.nominal_vehicle.parachute)
        self.set_dispersion(dispersion or Dispersion())
        self.compression_m = np.zeros(2)
        self.state = np.zeros(L.N_STATE if model == "multibody" else L.N_RIGID)
        self.t_s = 0.0
        self.set_wind(WindField(), None, 0.0, 10000.0)

    def set_dispersion(self, dispersion: Dispersion) -> None:
        """Scale the vehicle (a mass dispersion that makes the step unstable is refused)."""
        check_step_s("dt_s", self.dt_s, self.step_limit_s,
                     f"dispersion.mass = {dispersion.mass}", dispersion.mass)
        self.dispersion = dispersion
        self.vehicle = dispersion.apply(self.nominal_vehicle)
        self.params = pack(self.vehicle, density_scale=dispersion.density,
                           aero_scale=dispersion.drag)

    def set_wind(self, wind: WindField, rng: np.random.Generator | None, z_min_m: float,
                 z_max_m: float) -> None:
        self.wind = wind
        self.wind_params, self.wind_table = wind.build(rng, z_min_m, z_max_m)

    def reset(self, state: np.ndarray, t_s: float = 0.0) -> None:
        self.state = np.array(state, dtype=float)
        self.t_s = float(t_s)
        self.compression_m[:] = -np.inf

    def advance(self, thrust_n: float, n_steps: int) -> int:
        """Integrate n_steps physics steps with constant thrust [N]; returns the kernel status."""
        status = kernel.integrate(self._code, self.state, self.params, self.aero,
                                  self.wind_params, self.wind_table, float(thrust_n), self.t_s,
                                  self.dt_s, n_steps, self.compression_m)
        self.t_s += n_steps * self.dt_s
        return status

    def wind_at(self, z_m: float, t_s: float | None = None) -> float:
        return float(kernel.wind_speed(self.wind_params, self.wind_table, z_m,
                                       self.t_s if t_s is None else t_s))

    def derivative(self, state: np.ndarray, thrust_n: float = 0.0, t_s: float = 0.0) -> np.ndarray:
        out = np.empty_like(state)
        kernel.rhs(self._code, np.asarray(state, dtype=float), self.params, self.aero,
                   self.wind_params, self.wind_table, float(thrust_n), float(t_s), out)
        return out
