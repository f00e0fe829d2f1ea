"""The distributions the per-episode conditions are drawn from (public place:
``chute_env.conditions``).

The distributions are data: a frozen :class:`Randomization` passed to the env, with named
:data:`PRESETS`.  Draws happen only in :func:`draw_conditions`, in a fixed order that does not
depend on the policy, so every policy evaluated on the same seed meets the same conditions.
:meth:`Randomization.outside` says which fields of a record lie outside what a randomization
can draw (its support): the test of whether an episode is in a policy's training distribution.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from chute_env.hardware import THRUSTER_SIDES, NavigationConditions, ThrusterConditions
from chute_env.params import DISPERSION_RANGES, Dispersion, check_fields
from chute_env.record import (
    DISPERSION_KEYS,
    DRYDEN_KEYS,
    GUST_KEYS,
    NAVIGATION_KEYS,
    SHEAR_LIMIT_M_S_PER_KM,
    SINE_KEYS,
    THRUSTER_KEYS,
    VERTICAL_WIND_KEYS,
    Conditions,
)
from chute_env.validation import check_number
from chute_env.wind import (
    DRYDEN_LIMIT_M_S,
    GUST_LIMIT_M_S,
    SEED_LIMIT,
    SINE_LIMIT_M_S,
    VERTICAL_LIMIT_M_S,
    Dryden,
    Gust,
    Sinusoid,
    VerticalWind,
)


def _range(name: str, pair: tuple[float, float], low: float, high: float) -> None:
    if not (isinstance(pair, (tuple, list)) and len(pair) == 2
            and all(isinstance(v, (int, float)) and math.isfinite(v) for v in pair)
            and low <= pair[0] <= pair[1] <= high):
        raise ValueError(f"Randomization.{name} must be a (low, high) pair of Python numbers "
                         f"(int or float) with {low} <= low <= high <= {high}, got {pair!r}")


_SPREAD_LIMIT = 0.45  # the largest 3-sigma spread of a factor, where its range leaves room


@dataclass(frozen=True)
class DispersionSpread:
    """3-sigma relative spreads of the scale factors (normal, truncated at 3 sigma); each at
    most what keeps its factor in ``params.DISPERSION_RANGES``."""

    density: float = 0.0
    drag: float = 0.0
    mass: float = 0.0
    thrust: float = 0.0
    isp: float = 0.0

    def __post_init__(self) -> None:
        for name, (low, high) in DISPERSION_RANGES.items():
            check_fields(self, "DispersionSpread", 0.0,
                         round(min(_SPREAD_LIMIT, 1.0 - low, high - 1.0), 9), names=(name,))


@dataclass(frozen=True)
class HardwareSpread:
    """Distributions of the pulsed thrusters' episode conditions (chute_env.hardware): 3-sigma
    relative spread of each thruster's magnitude and 3-sigma misalignment (normal, truncated at
    3 sigma), the probability of a thruster failure (the side and the altitude uniform, the
    remaining thrust fraction uniform in ``failure_fraction``) and the usable propellant."""

    scale: float = 0.0
    misalignment_rad: float = 0.0
    failure_probability: float = 0.0
    failure_altitude_m: tuple[float, float] = (1000.0, 6000.0)
    failure_fraction: tuple[float, float] = (0.0, 0.0)
    propellant_kg: tuple[float, float] = (1000.0, 1000.0)
    # the minimum on-time, uniform (None: ThrusterConditions' default); drawn from the v2 stream
    min_on_time_s: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_fields(self, "HardwareSpread", 0.0, 0.2, names=("scale", "misalignment_rad"))
        if self.min_on_time_s is not None:
            _range("hardware.min_on_time_s", self.min_on_time_s, 0, 0.5)
        check_number("Randomization.hardware.failure_probability", self.failure_probability, 0.0,
                     1.0)
        _range("hardware.failure_altitude_m", self.failure_altitude_m, 0, 20000)
        _range("hardware.failure_fraction", self.failure_fraction, 0, 1)
        _range("hardware.propellant_kg", self.propellant_kg, 0, 10000)


@dataclass(frozen=True)
class Delivery:
    """How a flown vehicle arrives at the parachute phase: it aims with its own estimate, so its
    true offset is the execution error of the entry guidance about where it believes the target
    is, less its knowledge error.  Per episode e ~ N(0, knowledge_sigma_m) is the navigation
    prior's error (the estimate is truth + e) and x ~ N(0, execution_sigma_m) the execution
    error, each truncated at 3 sigma as the dispersions are; the true offset is x - e, so the
    estimate (truth + e) is x and the true dispersion is sqrt(knowledge^2 + execution^2), never
    tighter than the knowledge.

    knowledge_sigma_m 1000 m: the flight navigation's prior (chute_env.hardware,
    NavigationSensors.prior_position_m; the MSL-heritage inertial prior is up to 3.2 km,
    shared/REFERENCES.md).  execution_sigma_m 300 m: an assumption, stated: a guided entry's
    residual range error about its own target, small beside the knowledge error."""

    knowledge_sigma_m: float = 1000.0
    execution_sigma_m: float = 300.0

    def __post_init__(self) -> None:
        check_fields(self, "Randomization.delivery", 0.0, 1500.0)
        if self.offset_limit_m > 5000.0:
            raise ValueError(f"Randomization.delivery: 3 x (knowledge_sigma_m + "
                             f"execution_sigma_m) must be at most 5000 m (the offset's range), "
                             f"got {self.offset_limit_m!r}")

    @property
    def offset_limit_m(self) -> float:
        """The largest |true offset| the draw makes (both errors at 3 sigma)."""
        return 3.0 * (self.knowledge_sigma_m + self.execution_sigma_m)


@dataclass(frozen=True)
class VerticalWindSpread:
    """Distribution of the vertical wind band (chute_env.wind.VerticalWind): present with
    ``probability``, its speed's magnitude uniform in ``speed_m_s`` (an updraft or a downdraft
    with equal chance), its bottom, depth and ramp uniform in their ranges."""

    probability: float = 0.0
    speed_m_s: tuple[float, float] = (0.0, 0.0)
    bottom_m: tuple[float, float] = (1000.0, 1000.0)
    depth_m: tuple[float, float] = (1000.0, 1000.0)
    ramp_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        check_number("Randomization.vertical_wind.probability", self.probability, 0.0, 1.0)
        _range("vertical_wind.speed_m_s", self.speed_m_s, 0, VERTICAL_LIMIT_M_S)
        _range("vertical_wind.bottom_m", self.bottom_m, 0, 20000)
        _range("vertical_wind.depth_m", self.depth_m, 0, 20000)
        _range("vertical_wind.ramp_m", self.ramp_m, 0, 5000)
        if 2 * self.ramp_m[1] > self.depth_m[0]:
            raise ValueError("Randomization.vertical_wind.ramp_m must be at most half of depth_m")
        if self.bottom_m[1] + self.depth_m[1] > 20000:
            raise ValueError("Randomization.vertical_wind: bottom_m + depth_m must be at most "
                             "20000 m")


@dataclass(frozen=True)
class NavigationSpread:
    """Distribution of the flight-v2 navigation conditions (chute_env.hardware.
    NavigationConditions): the map-tie bias normal (truncated at 3 sigma), the first fix's
    delay uniform; the other fields at the record's defaults."""

    map_tie_sigma_m: float = 0.0
    first_fix_delay_s: tuple[float, float] = (3.0, 3.0)

    def __post_init__(self) -> None:
        check_number("Randomization.navigation.map_tie_sigma_m", self.map_tie_sigma_m, 0.0,
                     500.0 / 3.0)
        _range("navigation.first_fix_delay_s", self.first_fix_delay_s, 0, 60)


@dataclass(frozen=True)
class Randomization:
    """Distributions of the per-episode conditions.  Magnitudes are uniform in the given range;
    the signs of offset, wind, shear and gust are random where ``random_signs`` is True."""

    offset_m: tuple[float, float] = (0.0, 0.0)
    wind_m_s: tuple[float, float] = (0.0, 0.0)
    shear_probability: float = 0.0
    shear_m_s_per_km: tuple[float, float] = (0.0, 0.0)
    gust_probability: float = 0.0
    gust_speed_m_s: tuple[float, float] = (0.0, 0.0)
    gust_bottom_m: tuple[float, float] = (1500.0, 5000.0)
    gust_width_m: tuple[float, float] = (100.0, 100.0)
    gust_ramp_m: tuple[float, float] = (10.0, 10.0)
    dryden_probability: float = 0.0
    dryden_intensity_m_s: tuple[float, float] = (0.0, 0.0)
    dryden_length_m: tuple[float, float] = (100.0, 100.0)
    sine_probability: float = 0.0
    sine_amplitude_m_s: tuple[float, float] = (0.0, 0.0)
    sine_omega_rad_s: tuple[float, float] = (0.1, 10.0)
    dispersion: DispersionSpread = field(default_factory=DispersionSpread)
    random_signs: bool = True
    hardware: HardwareSpread | None = None  # thruster conditions drawn only when given
    # the offset and the navigation prior's error drawn together (Delivery) instead of offset_m
    delivery: Delivery | None = None
    # the flight setting v2's conditions, drawn from their own stream (draw_conditions)
    vertical_wind: VerticalWindSpread | None = None
    navigation: NavigationSpread | None = None

    def __post_init__(self) -> None:
        if self.hardware is not None and not isinstance(self.hardware, HardwareSpread):
            raise ValueError(f"Randomization.hardware must be a HardwareSpread or None, got "
                             f"{self.hardware!r}")
        for name, cls in (("delivery", Delivery), ("vertical_wind", VerticalWindSpread),
                          ("navigation", NavigationSpread)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, cls):
                raise ValueError(f"Randomization.{name} must be a {cls.__name__} or None, got "
                                 f"{value!r}")
        if not isinstance(self.random_signs, bool):
            raise ValueError(f"Randomization.random_signs must be True or False, got "
                             f"{self.random_signs!r}")
        if self.delivery is not None and self.offset_m != (0.0, 0.0):
            raise ValueError(f"Randomization.offset_m must be (0, 0) with a delivery (the "
                             f"delivery draws the offset), got {self.offset_m!r}")
        for name, low, high in (("offset_m", 0, 5000), ("wind_m_s", 0, 40),
                                ("shear_m_s_per_km", 0, SHEAR_LIMIT_M_S_PER_KM),
                                ("gust_speed_m_s", 0, GUST_LIMIT_M_S),
                                ("gust_bottom_m", 0, 20000), ("gust_width_m", 0, 5000),
                                ("gust_ramp_m", 0, 1000),
                                ("dryden_intensity_m_s", 0, DRYDEN_LIMIT_M_S),
                                ("dryden_length_m", 5, 5000),
                                ("sine_amplitude_m_s", 0, SINE_LIMIT_M_S),
                                ("sine_omega_rad_s", 0, 500)):
            _range(name, getattr(self, name), low, high)
        for name in ("shear_probability", "gust_probability", "dryden_probability",
                     "sine_probability"):
            check_number(f"Randomization.{name}", getattr(self, name), 0.0, 1.0)
        if self.dryden_probability + self.sine_probability > 1.0:
            raise ValueError("Randomization.dryden_probability + sine_probability must be <= 1")
        if 2 * self.gust_ramp_m[1] > self.gust_width_m[0]:
            raise ValueError("Randomization.gust_ramp_m must be at most half of gust_width_m")

    def to_dict(self) -> dict:
        """The fields as a dict (``delivery``, ``vertical_wind``, ``navigation`` and the
        hardware's ``min_on_time_s`` only when set: a frozen suite's generator record stays as
        it was)."""
        out = asdict(self)
        for name in ("delivery", "vertical_wind", "navigation"):
            if getattr(self, name) is None:
                del out[name]
        if self.hardware is not None and self.hardware.min_on_time_s is None:
            del out["hardware"]["min_on_time_s"]
        return out

    @property
    def second_stream(self) -> bool:
        """Whether the draw needs the flight setting v2's own stream."""
        return (self.vertical_wind is not None or self.navigation is not None
                or (self.hardware is not None and self.hardware.min_on_time_s is not None))

    def outside(self, conditions: Conditions) -> tuple[str, ...]:
        """The fields of ``conditions`` that :func:`draw_conditions` cannot produce with this
        randomization, in the record's order (empty: the record lies inside its support).

        The support is exactly what the draw makes: a magnitude in its range (either sign where
        ``random_signs``, else positive); shear, gust, turbulence kind and thruster failure
        present only where their probability is above 0, absent only where it is below 1 (a
        wrong presence or kind is reported as ``gust``, ``turbulence`` or
        ``thrusters.failed_thruster``); a sinusoid's phase in [-pi, pi]; each dispersion factor
        within 1 +- its 3-sigma spread (the draw truncates at 3 sigma); seeds below
        ``SEED_LIMIT``; the thruster conditions at their defaults unless ``hardware`` is set
        (then scales within 1 +- ``scale``, misalignments within +- ``misalignment_rad``, the
        failure altitude and fraction in their ranges when failed and 0 otherwise; the valve
        and build-up figures, never drawn, at their defaults).  A field the randomization
        never varies is inside only at its nominal value.  Bounds carry a tolerance of float
        round-off only (:data:`ROUND_OFF` relative).  A gust band's width (``top_m - bottom_m``
        against ``gust_width_m``) is reported as ``gust.top_m``."""
        c = conditions
        out: list[str] = []
        for name in ("offset_m", "wind_m_s"):
            if name == "offset_m" and self.delivery is not None:
                inside = abs(c.offset_m) <= self.delivery.offset_limit_m * (1 + ROUND_OFF)
            else:
                inside = _signed_within(getattr(c, name), getattr(self, name), self.random_signs)
            if not inside:
                out.append(name)
        delivery = self.delivery
        if (c.prior_error_m is None) != (delivery is None) or (
                c.prior_error_m is not None and delivery is not None
                and abs(c.prior_error_m) > 3 * delivery.knowledge_sigma_m * (1 + ROUND_OFF)):
            out.append("prior_error_m")
        if not _optional(c.shear_m_s_per_km, self.shear_probability,
                         lambda v: _signed_within(v, self.shear_m_s_per_km, self.random_signs)):
            out.append("shear_m_s_per_km")
        g = c.gust
        if not _present_allowed(g is not None, self.gust_probability):
            out.append("gust")
        elif g is not None:
            for name, ok in (
                    ("speed_m_s", _signed_within(g.speed_m_s, self.gust_speed_m_s,
                                                 self.random_signs)),
                    ("top_m", _within(g.top_m - g.bottom_m, *self.gust_width_m)),
                    ("bottom_m", _within(g.bottom_m, *self.gust_bottom_m)),
                    ("ramp_m", _within(g.ramp_m, *self.gust_ramp_m))):
                if not ok:
                    out.append(f"gust.{name}")
        out += self._turbulence_outside(c.turbulence)
        for name in DISPERSION_KEYS:
            spread = getattr(self.dispersion, name)
            if not _within(getattr(c.dispersion, name), 1.0 - spread, 1.0 + spread):
                out.append(f"dispersion.{name}")
        if not c.noise_seed < SEED_LIMIT:
            out.append("noise_seed")
        out += [f"thrusters.{name}" for name in _thrusters_outside(c.thrusters, self.hardware)]
        out += _vertical_wind_outside(c.vertical_wind, self.vertical_wind)
        out += _navigation_outside(c.navigation, self.navigation)
        return tuple(out)

    def _turbulence_outside(self, t: Sinusoid | Dryden | None) -> list[str]:
        dryden, sine = self.dryden_probability, self.sine_probability
        if t is None:
            return [] if dryden + sine < 1.0 else ["turbulence"]
        if isinstance(t, Dryden):
            if dryden <= 0.0:
                return ["turbulence"]
            checks = (("intensity_m_s", _within(t.intensity_m_s, *self.dryden_intensity_m_s)),
                      ("length_m", _within(t.length_m, *self.dryden_length_m)),
                      ("seed", t.seed < SEED_LIMIT))
        else:
            if sine <= 0.0:
                return ["turbulence"]
            checks = (("amplitude_m_s", _within(t.amplitude_m_s, *self.sine_amplitude_m_s)),
                      ("omega_rad_s", _within(t.omega_rad_s, *self.sine_omega_rad_s)),
                      ("phase_rad", _within(t.phase_rad, -math.pi, math.pi)))
        return [f"turbulence.{name}" for name, ok in checks if not ok]


ROUND_OFF = 1e-9  # relative tolerance of Randomization.outside's bounds: float round-off only


def _within(value: float, low: float, high: float) -> bool:
    tolerance = ROUND_OFF * max(1.0, abs(low), abs(high))
    return low - tolerance <= value <= high + tolerance


def _signed_within(value: float, pair: tuple[float, float], random_signs: bool) -> bool:
    """A magnitude drawn from ``pair`` with a random sign (or a positive one)."""
    return _within(abs(value) if random_signs else value, *pair)


def _present_allowed(present: bool, probability: float) -> bool:
    """Drawn when ``u < probability``, u uniform in [0, 1): present only where the probability
    is above 0, absent only where it is below 1."""
    return probability > 0.0 if present else probability < 1.0


def _optional(value: float, probability: float, inside) -> bool:
    """A number that is 0 when its event is not drawn, ``inside`` when it is."""
    return ((probability < 1.0 and _within(value, 0.0, 0.0))
            or (probability > 0.0 and inside(value)))


CALM = VerticalWind(0.0, 0.0, 0.0, 0.0)  # no vertical wind, in a randomization that draws it


def _vertical_wind_outside(v: VerticalWind | None, spread: VerticalWindSpread | None
                           ) -> list[str]:
    """``vertical_wind`` where the record's presence does not match the randomization's (its
    field absent exactly when the randomization has none; a calm one has speed 0), else the
    band's fields outside their ranges."""
    if (v is None) != (spread is None):
        return ["vertical_wind"]
    if v is None or spread is None:
        return []
    if v == CALM:
        return [] if spread.probability < 1.0 else ["vertical_wind"]
    checks = (("speed_m_s", spread.probability > 0.0
               and _within(abs(v.speed_m_s), *spread.speed_m_s)),
              ("bottom_m", _within(v.bottom_m, *spread.bottom_m)),
              ("top_m", _within(v.top_m - v.bottom_m, *spread.depth_m)),
              ("ramp_m", _within(v.ramp_m, *spread.ramp_m)))
    return [f"vertical_wind.{name}" for name, ok in checks if not ok]


def _navigation_outside(n: NavigationConditions | None, spread: NavigationSpread | None
                        ) -> list[str]:
    """The navigation fields the randomization cannot draw (the record present exactly when
    the randomization draws it; the undrawn fields at their defaults)."""
    if (n is None) != (spread is None):
        return ["navigation"]
    if n is None or spread is None:
        return []
    nominal = NavigationConditions()
    out = []
    for name in NAVIGATION_KEYS:
        value = getattr(n, name)
        if name == "map_tie_bias_m":
            ok = _within(abs(value), 0.0, 3.0 * spread.map_tie_sigma_m)
        elif name == "first_fix_delay_s":
            ok = _within(value, *spread.first_fix_delay_s)
        else:
            ok = _within(value, getattr(nominal, name), getattr(nominal, name))
        if not ok:
            out.append(f"navigation.{name}")
    return out


def _thrusters_outside(t: ThrusterConditions, h: HardwareSpread | None) -> list[str]:
    """The thruster fields :func:`_draw_thrusters` cannot produce (all at their defaults when
    ``h`` is None: :func:`draw_conditions` then draws none)."""
    nominal = ThrusterConditions()
    allowed: dict[str, bool] = {}
    if h is not None:
        failed = t.failed_thruster != "none"
        allowed = {
            "scale_plus": _within(t.scale_plus, 1.0 - h.scale, 1.0 + h.scale),
            "scale_minus": _within(t.scale_minus, 1.0 - h.scale, 1.0 + h.scale),
            "misalignment_plus_rad": _within(t.misalignment_plus_rad, -h.misalignment_rad,
                                             h.misalignment_rad),
            "misalignment_minus_rad": _within(t.misalignment_minus_rad, -h.misalignment_rad,
                                              h.misalignment_rad),
            "propellant_kg": _within(t.propellant_kg, *h.propellant_kg),
            **({} if h.min_on_time_s is None
               else {"min_on_time_s": _within(t.min_on_time_s, *h.min_on_time_s)}),
            "failed_thruster": _present_allowed(failed, h.failure_probability),
            "failure_altitude_m": _within(t.failure_altitude_m, *h.failure_altitude_m)
            if failed else _within(t.failure_altitude_m, 0.0, 0.0),
            "failure_fraction": _within(t.failure_fraction, *h.failure_fraction)
            if failed else _within(t.failure_fraction, 0.0, 0.0)}
    out = []
    for name in THRUSTER_KEYS:
        value, default = getattr(t, name), getattr(nominal, name)
        ok = allowed.get(name)
        if ok is None:  # never drawn: inside only at its default
            ok = value == default if isinstance(value, str) else _within(value, default, default)
        if not ok:
            out.append(name)
    return out


STANDARD_DISPERSION = DispersionSpread(density=0.10, drag=0.10, mass=0.02, thrust=0.03, isp=0.02)

PRESETS: dict[str, Randomization] = {
    # No randomness: the Table 6 vehicle straight above the target in still air.
    "nominal": Randomization(),
    # The paper's cases (Sec. V-B): offsets 100-900 m, constant winds up to 26 m/s.
    "paper": Randomization(offset_m=(100.0, 900.0), wind_m_s=(0.0, 26.0), random_signs=False),
    # Training distribution: winds up to 15 m/s with shear, gusts, turbulence and Mars EDL
    # Monte Carlo dispersions (NOTES: density +-10 %, C_D +-10 %, mass +-2 %, ... at 3 sigma).
    "train": Randomization(
        offset_m=(0.0, 900.0), wind_m_s=(0.0, 15.0),
        shear_probability=0.3, shear_m_s_per_km=(0.0, 3.0),
        gust_probability=0.3, gust_speed_m_s=(0.0, 15.0),
        gust_bottom_m=(1500.0, 5000.0), gust_width_m=(50.0, 300.0), gust_ramp_m=(5.0, 25.0),
        dryden_probability=0.5, dryden_intensity_m_s=(0.0, 2.4), dryden_length_m=(50.0, 300.0),
        sine_probability=0.2, sine_amplitude_m_s=(0.0, 2.4), sine_omega_rad_s=(0.5, 10.0),
        dispersion=STANDARD_DISPERSION),
    # Strong winds, shear, gusts and wide dispersions.
    "stress": Randomization(
        offset_m=(0.0, 1200.0), wind_m_s=(5.0, 25.0),
        shear_probability=0.6, shear_m_s_per_km=(0.0, 6.0),
        gust_probability=0.7, gust_speed_m_s=(5.0, 25.0),
        gust_bottom_m=(1500.0, 5000.0), gust_width_m=(50.0, 400.0), gust_ramp_m=(5.0, 25.0),
        dryden_probability=0.7, dryden_intensity_m_s=(1.0, 4.0), dryden_length_m=(30.0, 300.0),
        sine_probability=0.3, sine_amplitude_m_s=(1.0, 4.0), sine_omega_rad_s=(0.5, 10.0),
        dispersion=DispersionSpread(density=0.15, drag=0.15, mass=0.03, thrust=0.05, isp=0.03)),
    # Opt-in training distribution whose support holds every drawn frozen suite of the ideal
    # env (train, stress, ood, paper, nominal: eval.suites), so an agent trained on it flies
    # them in distribution: the union of their ranges, each kind of disturbance both present
    # and absent, the stress dispersions.
    "wide": Randomization(
        offset_m=(0.0, 1500.0), wind_m_s=(0.0, 26.0),
        shear_probability=0.45, shear_m_s_per_km=(0.0, 6.0),
        gust_probability=0.5, gust_speed_m_s=(0.0, 25.0),
        gust_bottom_m=(1500.0, 5000.0), gust_width_m=(50.0, 400.0), gust_ramp_m=(5.0, 25.0),
        dryden_probability=0.6, dryden_intensity_m_s=(0.0, 4.0), dryden_length_m=(30.0, 300.0),
        sine_probability=0.3, sine_amplitude_m_s=(0.0, 4.0), sine_omega_rad_s=(0.5, 10.0),
        dispersion=DispersionSpread(density=0.15, drag=0.15, mass=0.03, thrust=0.05, isp=0.03)),
}
# The flight setting's conditions: the train distribution and the pulsed thrusters' dispersions
# (per-thruster magnitude 5 % and misalignment 0.25 deg at 3 sigma, chute_env.hardware), a 2 %
# chance of a thruster failure (failed off or left at up to half its thrust, from an altitude
# between the hand-over and the start) and 12-18 kg of usable propellant (the PID uses about
# 8 kg on train-heldout, a bang-bang descent 15 kg).  Fly it with FLIGHT_SETTINGS.
FLIGHT_HARDWARE = HardwareSpread(scale=0.05, misalignment_rad=math.radians(0.25),
                                 failure_probability=0.02, failure_altitude_m=(1000.0, 6000.0),
                                 failure_fraction=(0.0, 0.5), propellant_kg=(12.0, 18.0))
PRESETS["flight"] = replace(PRESETS["train"], hardware=FLIGHT_HARDWARE)
# The flight setting delivered as a flown vehicle would be (Delivery): the true offset is the
# entry's execution error less the navigation prior's error, drawn together.
PRESETS["flight-delivery"] = replace(PRESETS["flight"], offset_m=(0.0, 0.0),
                                     delivery=Delivery())
FLIGHT_SETTINGS = {"randomization": "flight", "thrusters": "pulsed", "navigation": "flight"}
# The flight setting v2 (docs/flight.md; sources: shared/REFERENCES.md), the consistent delivery
# of flight-delivery with:
# * winds within the measured and mesoscale-modelled envelope: descent winds below 8 m/s at
#   every site but Phoenix (> 20 m/s above 2 km; Paton et al., Icarus 2018), MER design winds
#   16-21 m/s: a constant wind up to 10 m/s and a shear up to 2 m/s/km (up to 22 m/s at the
#   top of the descent), the train preset's gusts and turbulence; the stronger shear of
#   `train` and `stress` stays a labelled stress;
# * vertical wind: half the episodes fly through a convective updraft or downdraft of up to
#   10 m/s from the ground to 2-6 km (Rafkin & Michaels, JGR 2003: about 10 m/s up to 5 km);
# * thrusters: minimum on-time 50-100 ms (400-600 N engines list 50-200 ms; above the 100 ms
#   control period a 10 Hz pulse-width modulation has no room, so the draw stops there, and a
#   suite may set up to 0.5 s as a stress), Isp 215-220 s (FLIGHT_V2_VEHICLE with a 3-sigma
#   spread of 1.15 %; the 400 N class flown on ExoMars 2016: 212-220 s);
# * navigation (navigation="flight-v2"): a map-tie bias of 15 m 1-sigma and a first fix 2-6 s
#   after the TRN start altitude (chute_env.hardware.NavigationConditions).
FLIGHT_V2_VEHICLE = {"thrusters": {"isp_s": 217.5}}
PRESETS["flight-v2"] = replace(
    PRESETS["flight-delivery"], wind_m_s=(0.0, 10.0), shear_m_s_per_km=(0.0, 2.0),
    dispersion=replace(STANDARD_DISPERSION, isp=0.0115),
    hardware=replace(FLIGHT_HARDWARE, min_on_time_s=(0.050, 0.100)),
    vertical_wind=VerticalWindSpread(probability=0.5, speed_m_s=(0.0, 10.0), bottom_m=(0.0, 0.0),
                                     depth_m=(2000.0, 6000.0), ramp_m=(200.0, 1000.0)),
    navigation=NavigationSpread(map_tie_sigma_m=15.0, first_fix_delay_s=(2.0, 6.0)))
FLIGHT_V2_SETTINGS: dict[str, Any] = {"randomization": "flight-v2", "thrusters": "pulsed",
                                      "navigation": "flight-v2", "vehicle": FLIGHT_V2_VEHICLE}


def resolve_randomization(randomization: str | Randomization | None) -> Randomization:
    if randomization is None:
        return PRESETS["train"]
    if isinstance(randomization, Randomization):
        return randomization
    if not isinstance(randomization, str) or randomization not in PRESETS:
        raise ValueError(f"randomization must be a Randomization or one of {sorted(PRESETS)}, "
                         f"got {randomization!r}")
    return PRESETS[randomization]


# Every name Randomization.outside can return, in the record's (and its answer's) order
OUTSIDE_FIELDS = ("offset_m", "wind_m_s", "prior_error_m", "shear_m_s_per_km", "gust",
                  *(f"gust.{k}" for k in GUST_KEYS), "turbulence",
                  *(f"turbulence.{k}" for k in SINE_KEYS + DRYDEN_KEYS),
                  *(f"dispersion.{k}" for k in DISPERSION_KEYS), "noise_seed",
                  *(f"thrusters.{k}" for k in THRUSTER_KEYS), "vertical_wind",
                  *(f"vertical_wind.{k}" for k in VERTICAL_WIND_KEYS), "navigation",
                  *(f"navigation.{k}" for k in NAVIGATION_KEYS))


def draw_conditions(rng: np.random.Generator, r: Randomization) -> Conditions:
    """One episode's conditions.  Every draw is made whether or not it is used, so the stream
    position after this call is the same for every outcome (and every policy)."""
    u = rng.uniform(size=16)
    signs = [-1.0 if x < 0.5 and r.random_signs else 1.0 for x in rng.uniform(size=4)]
    spread = (rng.standard_normal(5).clip(-3.0, 3.0) / 3.0).tolist()
    seeds = rng.integers(0, SEED_LIMIT, size=2).tolist()
    u = u.tolist()

    def pick(pair: tuple[float, float], x: float) -> float:
        return float(pair[0] + (pair[1] - pair[0]) * x)

    shear = signs[2] * pick(r.shear_m_s_per_km, u[3]) if u[2] < r.shear_probability else 0.0
    gust = None
    if u[4] < r.gust_probability:
        bottom = pick(r.gust_bottom_m, u[6])
        gust = Gust(speed_m_s=signs[3] * pick(r.gust_speed_m_s, u[5]),
                    top_m=bottom + pick(r.gust_width_m, u[7]), bottom_m=bottom,
                    ramp_m=pick(r.gust_ramp_m, u[8]))
    turbulence: Sinusoid | Dryden | None = None
    if u[9] < r.dryden_probability:
        turbulence = Dryden(pick(r.dryden_intensity_m_s, u[10]), pick(r.dryden_length_m, u[11]),
                            int(seeds[0]))
    elif u[9] < r.dryden_probability + r.sine_probability:
        turbulence = Sinusoid(pick(r.sine_amplitude_m_s, u[12]), pick(r.sine_omega_rad_s, u[13]),
                              2 * math.pi * u[14] - math.pi)
    d = r.dispersion
    dispersion = Dispersion(**{name: float(1.0 + getattr(d, name) * x)
                               for name, x in zip(DISPERSION_KEYS, spread)})
    thrusters = ThrusterConditions() if r.hardware is None else _draw_thrusters(rng, r.hardware)
    # the flight setting v2's own stream, seeded before the delivery's draws: an episode's v2
    # fields are the same with and without a delivery, and a preset without them keeps its stream
    second = np.random.default_rng(int(rng.integers(0, SEED_LIMIT))) if r.second_stream else None
    offset, prior_error = signs[0] * pick(r.offset_m, u[0]), None
    if r.delivery is not None:  # drawn last, and only here: the other presets' streams stay
        knowledge, execution = (rng.standard_normal(2).clip(-3.0, 3.0)).tolist()
        prior_error = r.delivery.knowledge_sigma_m * knowledge
        offset = r.delivery.execution_sigma_m * execution - prior_error
    conditions = Conditions(offset, signs[1] * pick(r.wind_m_s, u[1]), shear, gust, turbulence,
                            dispersion, int(seeds[1]), thrusters, prior_error)
    if second is not None:
        return _draw_second(second, r, conditions)
    return conditions


def _draw_second(rng: np.random.Generator, r: Randomization, c: Conditions) -> Conditions:
    """The flight setting v2's conditions of one episode, from their own stream (every draw
    made whether or not it is used)."""
    u = rng.uniform(size=8).tolist()
    bias = min(max(float(rng.standard_normal()), -3.0), 3.0)

    def pick(pair: tuple[float, float], x: float) -> float:
        return float(pair[0] + (pair[1] - pair[0]) * x)

    changes: dict = {}
    v = r.vertical_wind
    if v is not None:
        speed = 0.0
        bottom, depth, ramp = pick(v.bottom_m, u[2]), pick(v.depth_m, u[3]), pick(v.ramp_m, u[4])
        if u[0] < v.probability:
            speed = (-1.0 if u[1] < 0.5 else 1.0) * pick(v.speed_m_s, u[5])
        changes["vertical_wind"] = (VerticalWind(speed, bottom + depth, bottom, ramp) if speed
                                    else CALM)
    n = r.navigation
    if n is not None:
        changes["navigation"] = NavigationConditions(
            map_tie_bias_m=n.map_tie_sigma_m * bias,
            first_fix_delay_s=pick(n.first_fix_delay_s, u[6]))
    h = r.hardware
    if h is not None and h.min_on_time_s is not None:
        changes["thrusters"] = replace(c.thrusters, min_on_time_s=pick(h.min_on_time_s, u[7]))
    return replace(c, **changes)


def _draw_thrusters(rng: np.random.Generator, h: HardwareSpread) -> ThrusterConditions:
    """The thruster conditions of one episode (drawn after everything else, and only for a
    randomization with ``hardware``: the other presets' streams are unchanged)."""
    normal = (rng.standard_normal(4).clip(-3.0, 3.0) / 3.0).tolist()
    u = rng.uniform(size=5).tolist()
    failed = u[0] < h.failure_probability

    def pick(pair: tuple[float, float], x: float) -> float:
        return float(pair[0] + (pair[1] - pair[0]) * x)

    return ThrusterConditions(
        scale_plus=1.0 + h.scale * normal[0], scale_minus=1.0 + h.scale * normal[1],
        misalignment_plus_rad=h.misalignment_rad * normal[2],
        misalignment_minus_rad=h.misalignment_rad * normal[3],
        propellant_kg=pick(h.propellant_kg, u[4]),
        failed_thruster=THRUSTER_SIDES[1 + int(u[1] < 0.5)] if failed else "none",
        failure_altitude_m=pick(h.failure_altitude_m, u[2]) if failed else 0.0,
        failure_fraction=pick(h.failure_fraction, u[3]) if failed else 0.0)


