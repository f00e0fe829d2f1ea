"""Per-episode conditions of MarsParachute-v0 and the distributions they are drawn from.

A *condition dict* describes one episode completely; it is what ``info["conditions"]`` reports,
what ``env.reset(options=...)`` accepts, and what a scenario suite (a JSON list of them) stores:

=================== ======================================================================
key                 meaning (SI units)
=================== ======================================================================
offset_m            initial lateral position of the vehicle relative to the target [m]
wind_m_s            constant horizontal wind [m/s], positive toward +y
shear_m_s_per_km    linear wind shear: wind grows by this much per km of altitude above the
                    hand-over altitude, up to SHEAR_DEPTH_M above it [m/s/km]
gust                None or {"speed_m_s", "top_m", "bottom_m", "ramp_m"} (Sec. II-D)
turbulence          None; {"amplitude_m_s", "omega_rad_s", "phase_rad"} for the Eq. 10
                    sinusoid; or {"intensity_m_s", "length_m", "seed"} for the stochastic
                    Dryden-form field (the seed makes it replayable)
dispersion          {"density", "drag", "mass", "thrust", "isp"}: scale factors
noise_seed          seed of the navigation-noise stream (used only when noise is on)
=================== ======================================================================

The distributions are data: a frozen :class:`Randomization` passed to the env, with named
:data:`PRESETS`.  Draws happen only in :func:`draw_conditions`, in a fixed order that does not
depend on the policy, so every policy evaluated on the same seed meets the same conditions.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from chute_env.params import Dispersion, check_fields
from chute_env.wind import Dryden, Gust, Sinusoid, WindField

SEED_LIMIT = 2**31 - 1
SHEAR_DEPTH_M = 6000.0  # the shear layer spans the descent; the wind is constant above it
SHEAR_LIMIT_M_S_PER_KM = 10.0  # 60 m/s across the layer, the WindField limit


def _range(name: str, pair: tuple[float, float], low: float, high: float) -> None:
    if not (isinstance(pair, (tuple, list)) and len(pair) == 2
            and all(isinstance(v, (int, float)) and math.isfinite(v) for v in pair)
            and low <= pair[0] <= pair[1] <= high):
        raise ValueError(f"Randomization.{name} must be a (low, high) pair with "
                         f"{low} <= low <= high <= {high}, got {pair!r}")


def _probability(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
        raise ValueError(f"Randomization.{name} must be a probability in [0, 1], got {value!r}")


@dataclass(frozen=True)
class DispersionSpread:
    """3-sigma relative spreads of the scale factors (normal, truncated at 3 sigma)."""

    density: float = 0.0
    drag: float = 0.0
    mass: float = 0.0
    thrust: float = 0.0
    isp: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "DispersionSpread", 0.0, 0.45)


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

    def __post_init__(self) -> None:
        for name, low, high in (("offset_m", 0, 5000), ("wind_m_s", 0, 40),
                                ("shear_m_s_per_km", 0, SHEAR_LIMIT_M_S_PER_KM),
                                ("gust_speed_m_s", 0, 40),
                                ("gust_bottom_m", 0, 20000), ("gust_width_m", 0, 5000),
                                ("gust_ramp_m", 0, 1000), ("dryden_intensity_m_s", 0, 20),
                                ("dryden_length_m", 5, 5000), ("sine_amplitude_m_s", 0, 30),
                                ("sine_omega_rad_s", 0, 500)):
            _range(name, getattr(self, name), low, high)
        for name in ("shear_probability", "gust_probability", "dryden_probability",
                     "sine_probability"):
            _probability(name, getattr(self, name))
        if self.dryden_probability + self.sine_probability > 1.0:
            raise ValueError("Randomization.dryden_probability + sine_probability must be <= 1")
        if 2 * self.gust_ramp_m[1] > self.gust_width_m[0]:
            raise ValueError("Randomization.gust_ramp_m must be at most half of gust_width_m")

    def to_dict(self) -> dict:
        return asdict(self)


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
}


def resolve_randomization(randomization: str | Randomization | None) -> Randomization:
    if randomization is None:
        return PRESETS["train"]
    if isinstance(randomization, Randomization):
        return randomization
    if randomization not in PRESETS:
        raise ValueError(f"randomization must be a Randomization or one of {sorted(PRESETS)}, "
                         f"got {randomization!r}")
    return PRESETS[randomization]


def nominal_conditions() -> dict:
    return {"offset_m": 0.0, "wind_m_s": 0.0, "shear_m_s_per_km": 0.0, "gust": None,
            "turbulence": None, "dispersion": asdict(Dispersion()), "noise_seed": 0}


def draw_conditions(rng: np.random.Generator, r: Randomization) -> dict:
    """One episode's conditions.  Every draw is made whether or not it is used, so the stream
    position after this call is the same for every outcome (and every policy)."""
    u = rng.uniform(size=16)
    signs = [-1.0 if x < 0.5 and r.random_signs else 1.0 for x in rng.uniform(size=4)]
    spread = (rng.standard_normal(5).clip(-3.0, 3.0) / 3.0).tolist()
    seeds = rng.integers(0, SEED_LIMIT, size=2).tolist()
    u = u.tolist()

    def pick(pair: tuple[float, float], x: float) -> float:
        return float(pair[0] + (pair[1] - pair[0]) * x)

    conditions = nominal_conditions()
    conditions["offset_m"] = signs[0] * pick(r.offset_m, u[0])
    conditions["wind_m_s"] = signs[1] * pick(r.wind_m_s, u[1])
    if u[2] < r.shear_probability:
        conditions["shear_m_s_per_km"] = signs[2] * pick(r.shear_m_s_per_km, u[3])
    if u[4] < r.gust_probability:
        bottom = pick(r.gust_bottom_m, u[6])
        conditions["gust"] = {"speed_m_s": signs[3] * pick(r.gust_speed_m_s, u[5]),
                              "top_m": bottom + pick(r.gust_width_m, u[7]), "bottom_m": bottom,
                              "ramp_m": pick(r.gust_ramp_m, u[8])}
    if u[9] < r.dryden_probability:
        conditions["turbulence"] = {"intensity_m_s": pick(r.dryden_intensity_m_s, u[10]),
                                    "length_m": pick(r.dryden_length_m, u[11]),
                                    "seed": int(seeds[0])}
    elif u[9] < r.dryden_probability + r.sine_probability:
        conditions["turbulence"] = {"amplitude_m_s": pick(r.sine_amplitude_m_s, u[12]),
                                    "omega_rad_s": pick(r.sine_omega_rad_s, u[13]),
                                    "phase_rad": 2 * math.pi * u[14] - math.pi}
    d = r.dispersion
    conditions["dispersion"] = {name: float(1.0 + getattr(d, name) * x)
                                for name, x in zip(("density", "drag", "mass", "thrust", "isp"),
                                                   spread)}
    conditions["noise_seed"] = int(seeds[1])
    return conditions


_KEYS = ("offset_m", "wind_m_s", "shear_m_s_per_km", "gust", "turbulence", "dispersion",
         "noise_seed", "nominal")
_SINE_KEYS = {"amplitude_m_s", "omega_rad_s", "phase_rad"}
_DRYDEN_KEYS = {"intensity_m_s", "length_m", "seed"}


def _number(key: str, value, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and low <= value <= high):
        raise ValueError(f"conditions[{key!r}] must be a number in [{low}, {high}], "
                         f"got {value!r}")
    return float(value)


def _subdict(key: str, value, allowed: set[str], required: set[str]) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"conditions[{key!r}] must be None or a dict with keys "
                         f"{sorted(allowed)}, got {value!r}")
    unknown = set(value) - allowed
    if unknown:
        raise ValueError(f"conditions[{key!r}] has unknown key(s) {sorted(unknown)}; allowed: "
                         f"{sorted(allowed)}")
    missing = required - set(value)
    if missing:
        raise ValueError(f"conditions[{key!r}] is missing key(s) {sorted(missing)}")
    return dict(value)


def merge_conditions(drawn: dict, options: dict | None) -> dict:
    """Apply ``reset(options=...)`` overrides to the drawn conditions, validating every key.

    ``nominal: True`` first replaces every condition not given explicitly by its nominal value.
    Raises ValueError naming the key and the allowed range.
    """
    if not options:
        return drawn
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict of conditions, got {type(options).__name__}")
    unknown = set(options) - set(_KEYS)
    if unknown:
        raise ValueError(f"unknown condition key(s) {sorted(unknown)}; allowed: {list(_KEYS)}")
    nominal = options.get("nominal", False)
    if not isinstance(nominal, bool):
        raise ValueError(f"conditions['nominal'] must be True or False, got {nominal!r}")
    conditions = dict(drawn)
    if nominal:  # physical conditions nominal; the noise stream stays the drawn one
        conditions = {**nominal_conditions(), "noise_seed": drawn["noise_seed"]}
    conditions.update({k: v for k, v in options.items() if k != "nominal"})
    return validate_conditions(conditions)


def validate_conditions(c: dict) -> dict:
    """Check a complete condition dict; returns a normalised copy (floats, fresh sub-dicts)."""
    out = dict(c)
    out["offset_m"] = _number("offset_m", c["offset_m"], -5000.0, 5000.0)
    out["wind_m_s"] = _number("wind_m_s", c["wind_m_s"], -40.0, 40.0)
    out["shear_m_s_per_km"] = _number("shear_m_s_per_km", c["shear_m_s_per_km"],
                                      -SHEAR_LIMIT_M_S_PER_KM, SHEAR_LIMIT_M_S_PER_KM)
    seed = c.get("noise_seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (
            0 <= seed <= SEED_LIMIT):
        raise ValueError(f"conditions['noise_seed'] must be an integer in [0, {SEED_LIMIT}], "
                         f"got {seed!r}")
    out["noise_seed"] = int(seed)
    if c["gust"] is not None:
        g = _subdict("gust", c["gust"], {"speed_m_s", "top_m", "bottom_m", "ramp_m"},
                     {"speed_m_s", "top_m", "bottom_m", "ramp_m"})
        _check_constructs("gust", lambda: Gust(**{k: float(v) for k, v in g.items()}))
        out["gust"] = {k: float(v) for k, v in g.items()}
    if c["turbulence"] is not None:
        t = c["turbulence"]
        if isinstance(t, dict) and "intensity_m_s" in t:
            t = _subdict("turbulence", t, _DRYDEN_KEYS, _DRYDEN_KEYS)
            _seed_check(t["seed"])
            _check_constructs("turbulence", lambda: Dryden(float(t["intensity_m_s"]),
                                                           float(t["length_m"])))
            out["turbulence"] = {"intensity_m_s": float(t["intensity_m_s"]),
                                 "length_m": float(t["length_m"]), "seed": int(t["seed"])}
        else:
            t = _subdict("turbulence", t, _SINE_KEYS | _DRYDEN_KEYS,
                         {"amplitude_m_s", "omega_rad_s"})
            if set(t) - _SINE_KEYS:
                raise ValueError("conditions['turbulence'] mixes sinusoid keys "
                                 f"{sorted(_SINE_KEYS)} with Dryden keys {sorted(_DRYDEN_KEYS)}")
            t.setdefault("phase_rad", 0.0)
            _check_constructs("turbulence", lambda: Sinusoid(**{k: float(v)
                                                                for k, v in t.items()}))
            out["turbulence"] = {k: float(v) for k, v in t.items()}
    d = c["dispersion"]
    names = {f.name for f in fields(Dispersion)}
    d = _subdict("dispersion", d, names, set())
    full = asdict(Dispersion())
    full.update({k: float(v) if isinstance(v, (int, float)) else v for k, v in d.items()})
    _check_constructs("dispersion", lambda: Dispersion(**full))
    out["dispersion"] = full
    return out


def _seed_check(seed) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (
            0 <= seed <= SEED_LIMIT):
        raise ValueError(f"conditions['turbulence']['seed'] must be an integer in "
                         f"[0, {SEED_LIMIT}], got {seed!r}")


def _check_constructs(key: str, build) -> None:
    try:
        build()
    except (ValueError, TypeError) as error:
        raise ValueError(f"conditions[{key!r}]: {error}") from None


def wind_field(c: dict, handover_altitude_m: float) -> WindField:
    """The WindField of validated conditions (shear referenced to the hand-over altitude)."""
    profile = None
    if c["shear_m_s_per_km"] != 0.0:
        profile = ((handover_altitude_m, 0.0), (handover_altitude_m + SHEAR_DEPTH_M,
                                                c["shear_m_s_per_km"] * SHEAR_DEPTH_M / 1000.0))
    turbulence = None
    t = c["turbulence"]
    if t is not None:
        turbulence = (Dryden(t["intensity_m_s"], t["length_m"]) if "intensity_m_s" in t
                      else Sinusoid(t["amplitude_m_s"], t["omega_rad_s"], t["phase_rad"]))
    gust = Gust(**c["gust"]) if c["gust"] is not None else None
    return WindField(constant_m_s=c["wind_m_s"], profile=profile, gust=gust,
                     turbulence=turbulence)
