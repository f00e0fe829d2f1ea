"""The per-episode conditions record of MarsParachute-v0 (public place: ``chute_env.conditions``).

One episode is described completely by a frozen :class:`Conditions` record, validated once at
construction.  It is what ``reset(options=...)`` accepts (a record, or a dict of overrides),
what ``info["conditions"]`` reports (``Conditions.to_dict()``), what the randomisation presets
draw and what a scenario suite stores.  ``to_dict()`` has the same keys and nesting for every
episode (an absent gust or turbulence is ``{"kind": "none", ...}`` with zeros), so Gymnasium's
vector envs can batch it:

=================== ======================================================================
key                 meaning (SI units)
=================== ======================================================================
offset_m            initial lateral position of the vehicle relative to the target [m]
wind_m_s            constant horizontal wind [m/s], positive toward +y
shear_m_s_per_km    linear wind shear: wind grows by this much per km of altitude above the
                    hand-over altitude, up to SHEAR_DEPTH_M above it [m/s/km]
gust                {"kind": "none" | "band", "speed_m_s", "top_m", "bottom_m", "ramp_m"}
                    (Sec. II-D altitude-band gust)
turbulence          {"kind": "none" | "sine" | "dryden", "amplitude_m_s", "omega_rad_s",
                    "phase_rad" (Eq. 10 sinusoid), "intensity_m_s", "length_m", "seed"
                    (stochastic Dryden-form field; the seed makes it replayable)}
dispersion          {"density", "drag", "mass", "thrust", "isp"}: scale factors
noise_seed          seed of the navigation-noise stream (used only when noise is on)
thrusters           the pulsed thrusters' conditions (chute_env.hardware.ThrusterConditions)
prior_error_m       optional: the navigation prior's error, drawn with the offset
vertical_wind       optional: {"speed_m_s", "top_m", "bottom_m", "ramp_m"}, an updraft
                    (positive) or downdraft band (chute_env.wind.VerticalWind)
navigation          optional: the TRN fixes and the radar of ``navigation="flight-v2"``
                    (chute_env.hardware.NavigationConditions)
=================== ======================================================================

The optional keys are present only in the records of a randomization that draws them (the
flight setting v2), so a record of the earlier settings keeps its dict form and its suite's hash.

:meth:`Conditions.from_dict` also reads the compact form of earlier suite files: ``null`` for
no gust or turbulence, a turbulence dict without ``kind`` recognised by its keys, and a
sinusoid's ``phase_rad`` defaulting to 0.  :func:`json_schema` is the suite-file schema,
generated from the record.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from chute_env.hardware import (
    THRUSTER_RANGES,
    THRUSTER_SIDES,
    NavigationConditions,
    ThrusterConditions,
)
from chute_env.params import Dispersion
from chute_env.validation import check_number
from chute_env.wind import SEED_LIMIT, Dryden, Gust, Sinusoid, VerticalWind, WindField

SHEAR_DEPTH_M = 6000.0  # the shear layer spans the descent; the wind is constant above it
SHEAR_LIMIT_M_S_PER_KM = 10.0  # 60 m/s across the layer, the WindField limit
# Allowed ranges of the record's own numbers; the gust, turbulence and dispersion records check
# theirs (chute_env.wind, chute_env.params).
RANGES = {"offset_m": (-5000.0, 5000.0), "wind_m_s": (-40.0, 40.0),
          "shear_m_s_per_km": (-SHEAR_LIMIT_M_S_PER_KM, SHEAR_LIMIT_M_S_PER_KM),
          "noise_seed": (0, SEED_LIMIT)}
GUST_KEYS = ("speed_m_s", "top_m", "bottom_m", "ramp_m")
SINE_KEYS = ("amplitude_m_s", "omega_rad_s", "phase_rad")
DRYDEN_KEYS = ("intensity_m_s", "length_m", "seed")
DISPERSION_KEYS = tuple(f.name for f in fields(Dispersion))
THRUSTER_KEYS = tuple(f.name for f in fields(ThrusterConditions))
VERTICAL_WIND_KEYS = tuple(f.name for f in fields(VerticalWind))
NAVIGATION_KEYS = tuple(f.name for f in fields(NavigationConditions))
NULLABLE = ("gust", "turbulence", "vertical_wind", "navigation")
PRIOR_ERROR_LIMIT_M = 5000.0  # |Conditions.prior_error_m|, as the offset
TURBULENCE_KINDS = {"sine": (Sinusoid, SINE_KEYS), "dryden": (Dryden, DRYDEN_KEYS)}
NONE = "none"


def _typed(name: str, build):
    """Build a gust/turbulence/dispersion record; its own range errors name the condition."""
    try:
        return build()
    except (ValueError, TypeError) as error:
        raise ValueError(f"conditions.{name}: {error}") from None


@dataclass(frozen=True)
class Conditions:
    """One episode's conditions (see the module docstring); validated at construction."""

    offset_m: float = 0.0
    wind_m_s: float = 0.0
    shear_m_s_per_km: float = 0.0
    gust: Gust | None = None
    turbulence: Sinusoid | Dryden | None = None
    dispersion: Dispersion = field(default_factory=Dispersion)
    noise_seed: int = 0
    thrusters: ThrusterConditions = field(default_factory=ThrusterConditions)
    # the navigation prior's error [m] (the estimate is truth + it) when the delivery drew it
    # with the offset (Randomization.delivery); None: the flight navigation draws its own
    prior_error_m: float | None = None
    vertical_wind: VerticalWind | None = None  # None: no vertical wind, and not in the dict
    navigation: NavigationConditions | None = None  # None: not in the dict (flight-v2: defaults)

    def __post_init__(self) -> None:
        for name, (low, high) in RANGES.items():
            value = check_number(f"conditions.{name}", getattr(self, name), low, high,
                                 integer=name == "noise_seed")
            object.__setattr__(self, name, value)
        if self.prior_error_m is not None:
            object.__setattr__(self, "prior_error_m", check_number(
                "conditions.prior_error_m", self.prior_error_m, -PRIOR_ERROR_LIMIT_M,
                PRIOR_ERROR_LIMIT_M))
        for name, allowed in (("gust", (Gust,)), ("turbulence", (Sinusoid, Dryden)),
                              ("dispersion", (Dispersion,)), ("thrusters", (ThrusterConditions,)),
                              ("vertical_wind", (VerticalWind,)),
                              ("navigation", (NavigationConditions,))):
            value = getattr(self, name)
            if not (isinstance(value, allowed) or (value is None and name in NULLABLE)):
                raise ValueError(f"conditions.{name} must be one of "
                                 f"{[c.__name__ for c in allowed]}, got {value!r}")

    # --- dict form -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The fixed-shape dict form (the same keys and nesting for every episode)."""
        gust = {"kind": NONE, **dict.fromkeys(GUST_KEYS, 0.0)}
        if self.gust is not None:
            gust = {"kind": "band", **asdict(self.gust)}
        turbulence = {"kind": NONE, **dict.fromkeys(SINE_KEYS + DRYDEN_KEYS[:2], 0.0),
                      "seed": 0}
        t = self.turbulence
        if t is not None:
            kind = "dryden" if isinstance(t, Dryden) else "sine"
            turbulence.update(kind=kind, **asdict(t))
        return {"offset_m": self.offset_m, "wind_m_s": self.wind_m_s,
                "shear_m_s_per_km": self.shear_m_s_per_km, "gust": gust,
                "turbulence": turbulence, "dispersion": asdict(self.dispersion),
                "noise_seed": self.noise_seed, "thrusters": asdict(self.thrusters),
                **({} if self.prior_error_m is None else {"prior_error_m": self.prior_error_m}),
                **({} if self.vertical_wind is None
                   else {"vertical_wind": asdict(self.vertical_wind)}),
                **({} if self.navigation is None else {"navigation": asdict(self.navigation)})}

    @classmethod
    def from_dict(cls, data: dict, base: Conditions | None = None) -> Conditions:
        """A record from a (possibly partial) dict: missing keys keep ``base``'s values (the
        nominal conditions when None).  ``"nominal": True`` first resets every physical
        condition of ``base`` to nominal (its noise seed stays).  Raises ValueError naming the
        key, the value and the allowed range."""
        if isinstance(data, Conditions):
            return data
        if not isinstance(data, dict):
            raise ValueError(f"options (the episode's conditions) must be a dict or a "
                             f"Conditions record, got {type(data).__name__}")
        _check_nesting(data)
        unknown = set(data) - set(KEYS) - {"nominal"}
        if unknown:
            raise ValueError(f"unknown condition key(s) {sorted(unknown)}; allowed: "
                             f"{[*KEYS, 'nominal']}")
        base = base or Conditions()
        nominal = data.get("nominal", False)
        if not isinstance(nominal, bool):
            raise ValueError(f"conditions.nominal must be True or False, got {nominal!r}")
        if nominal:
            base = Conditions(noise_seed=base.noise_seed)
        changes = {key: data[key] for key in (*RANGES, "prior_error_m") if key in data}
        if "gust" in data:
            changes["gust"] = _gust(data["gust"])
        if "turbulence" in data:
            changes["turbulence"] = _turbulence(data["turbulence"])
        if "dispersion" in data:
            changes["dispersion"] = _dispersion(data["dispersion"], base.dispersion)
        if "thrusters" in data:
            changes["thrusters"] = _thrusters(data["thrusters"], base.thrusters)
        for key, record, keys in (("vertical_wind", VerticalWind, VERTICAL_WIND_KEYS),
                                  ("navigation", NavigationConditions, NAVIGATION_KEYS)):
            if key in data:
                changes[key] = _optional_record(key, data[key], record, keys, getattr(base, key))
        return replace(base, **changes)

    # --- what the physics needs --------------------------------------------------------
    def wind_field(self, handover_altitude_m: float) -> WindField:
        """The WindField of the episode (shear referenced to the hand-over altitude)."""
        profile = None
        if self.shear_m_s_per_km != 0.0:
            top = handover_altitude_m + SHEAR_DEPTH_M
            profile = ((handover_altitude_m, 0.0),
                       (top, self.shear_m_s_per_km * SHEAR_DEPTH_M / 1000.0))
        return WindField(constant_m_s=self.wind_m_s, profile=profile, gust=self.gust,
                         turbulence=self.turbulence, vertical=self.vertical_wind)


KEYS = tuple(f.name for f in fields(Conditions))
_MAX_NESTING = 8  # a condition is a number or a dict of numbers: two levels below the options


def _check_nesting(data: dict) -> None:
    """Refuse options nested deeper than _MAX_NESTING levels of dicts and lists, walked without
    recursion (a hostile depth would otherwise exhaust the interpreter's stack in the messages'
    reprs).  ValueError names the key path."""
    stack: list[tuple[object, str, int]] = [(data, "options", 1)]
    while stack:
        value, where, depth = stack.pop()
        if depth > _MAX_NESTING:
            raise ValueError(f"{where} is nested more than {_MAX_NESTING} levels deep (a "
                             f"condition is a number, or a dict of numbers)")
        items = (value.items() if isinstance(value, dict)
                 else enumerate(value) if isinstance(value, (list, tuple)) else ())
        for key, item in items:
            if isinstance(item, (dict, list, tuple)):
                stack.append((item, f"{where}.{key}" if isinstance(value, dict)
                              else f"{where}[{key}]", depth + 1))


def _subdict(name: str, value, allowed: tuple[str, ...], required: tuple[str, ...]) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"conditions.{name} must be null or a dict with keys "
                         f"{list(allowed)}, got {value!r}")
    unknown = set(value) - set(allowed)
    if unknown:
        raise ValueError(f"conditions.{name} has unknown key(s) {sorted(unknown)}; allowed: "
                         f"{list(allowed)}")
    missing = [k for k in required if k not in value]
    if missing:
        raise ValueError(f"conditions.{name} is missing key(s) {missing}")
    return value


def _kind(name: str, value: dict, kinds: tuple[str, ...]) -> str | None:
    kind = value.get("kind")
    if kind is not None and kind not in kinds:
        raise ValueError(f"conditions.{name}.kind must be one of {list(kinds)}, got {kind!r}")
    return kind


def _unused_zero(name: str, value: dict, used: tuple[str, ...]) -> None:
    """The fixed-shape form carries every field; those of another kind must be 0."""
    for key, v in value.items():
        if key not in (*used, "kind") and v != 0:
            raise ValueError(f"conditions.{name}.{key} does not apply to kind "
                             f"{value.get('kind')!r} and must be 0 or absent, got {v!r}")


def _gust(value) -> Gust | None:
    if value is None:
        return None
    value = _subdict("gust", value, ("kind", *GUST_KEYS), ())
    kind = _kind("gust", value, (NONE, "band"))
    if kind == NONE:
        _unused_zero("gust", value, ())
        return None
    _subdict("gust", value, ("kind", *GUST_KEYS), GUST_KEYS)
    numbers = {k: check_number(f"conditions.gust.{k}", value[k]) for k in GUST_KEYS}
    return _typed("gust", lambda: Gust(**numbers))


def _turbulence(value) -> Sinusoid | Dryden | None:
    if value is None:
        return None
    value = _subdict("turbulence", value, ("kind", *SINE_KEYS, *DRYDEN_KEYS), ())
    kind = _kind("turbulence", value, (NONE, *TURBULENCE_KINDS))
    if kind is None:  # the compact form: recognised by its keys
        if set(value) & set(SINE_KEYS) and set(value) & set(DRYDEN_KEYS):
            raise ValueError(f"conditions.turbulence mixes sinusoid keys {list(SINE_KEYS)} "
                             f"with Dryden keys {list(DRYDEN_KEYS)}")
        kind = "dryden" if set(value) & set(DRYDEN_KEYS) else "sine"
    if kind == NONE:
        _unused_zero("turbulence", value, ())
        return None
    cls, keys = TURBULENCE_KINDS[kind]
    _unused_zero("turbulence", value, keys)
    required = keys[:2] if kind == "sine" else keys  # a sinusoid's phase defaults to 0
    _subdict("turbulence", {k: v for k, v in value.items() if k in keys}, keys, required)
    numbers = {}
    for k in keys:
        name = f"conditions.turbulence.{k}"
        if k == "seed" and k in value:
            numbers[k] = check_number(name, value[k], 0, SEED_LIMIT, integer=True)
        elif k in value:
            numbers[k] = check_number(name, value[k])
    return _typed("turbulence", lambda: cls(**numbers))


def _dispersion(value, base: Dispersion) -> Dispersion:
    """A dispersion dict: missing factors keep ``base``'s values."""
    value = _subdict("dispersion", value, DISPERSION_KEYS, ())
    numbers = {k: check_number(f"conditions.dispersion.{k}", v) for k, v in value.items()}
    return _typed("dispersion", lambda: replace(base, **numbers))


def _thrusters(value, base: ThrusterConditions) -> ThrusterConditions:
    """A thruster dict: missing fields keep ``base``'s values."""
    value = _subdict("thrusters", value, THRUSTER_KEYS, ())
    changes: dict[str, Any] = {k: v if k == "failed_thruster" else check_number(
        f"conditions.thrusters.{k}", v) for k, v in value.items()}
    return _typed("thrusters", lambda: replace(base, **changes))


def _optional_record(name: str, value, cls, keys: tuple[str, ...], base):
    """An optional numeric record (vertical wind, navigation): null for none, or a dict whose
    missing fields keep ``base``'s values (the record's defaults when base is None)."""
    if value is None:
        return None
    value = _subdict(name, value, keys, ())
    numbers = {k: check_number(f"conditions.{name}.{k}", v) for k, v in value.items()}
    return _typed(name, lambda: replace(base or cls(), **numbers))


# --- the suite-file schema -------------------------------------------------------------------
def json_schema() -> dict:
    """JSON Schema (draft 2020-12) of one episode in the fixed-shape form of
    :meth:`Conditions.to_dict`, generated from the record's keys and ranges.  Limits that join
    two fields (a gust's top above its bottom, its ramp at most half its width, a dispersed mass
    within the physics step's stability limit) are checked by the record, not the schema."""
    def number(low, high, unit=""):
        return {"type": "number", "minimum": low, "maximum": high,
                **({"description": unit} if unit else {})}

    def record(properties: dict) -> dict:
        return {"type": "object", "properties": properties, "required": list(properties),
                "additionalProperties": False}

    seed = {"type": "integer", "minimum": 0, "maximum": SEED_LIMIT}
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "MarsParachute-v0 episode conditions",
        **record({
            "offset_m": number(*RANGES["offset_m"], "m"),
            "wind_m_s": number(*RANGES["wind_m_s"], "m/s"),
            "shear_m_s_per_km": number(*RANGES["shear_m_s_per_km"], "m/s per km"),
            "gust": record({"kind": {"enum": [NONE, "band"]},
                            "speed_m_s": number(-60.0, 60.0, "m/s"),
                            "top_m": number(0.0, 20000.0, "m"),
                            "bottom_m": number(0.0, 20000.0, "m"),
                            "ramp_m": number(0.0, 10000.0, "m")}),
            "turbulence": record({"kind": {"enum": [NONE, *TURBULENCE_KINDS]},
                                  "amplitude_m_s": number(0.0, 30.0, "m/s"),
                                  "omega_rad_s": number(0.0, 500.0, "rad/s"),
                                  "phase_rad": number(-2 * math.pi, 2 * math.pi, "rad"),
                                  "intensity_m_s": number(0.0, 20.0, "m/s"),
                                  "length_m": number(0.0, 5000.0, "m"), "seed": seed}),
            "dispersion": record({k: number(0.5, 1.5, "scale factor") for k in DISPERSION_KEYS}),
            "noise_seed": seed,
            "thrusters": record({**{k: number(*THRUSTER_RANGES[k],
                                              "pulsed thrusters: chute_env.hardware")
                                    for k in THRUSTER_KEYS if k != "failed_thruster"},
                                 "failed_thruster": {"enum": list(THRUSTER_SIDES)}}),
        }),
    }
    # optional: only a delivery's draws carry it (Randomization.delivery), and the flight
    # setting v2's the vertical wind and the navigation conditions
    schema["properties"]["prior_error_m"] = number(-PRIOR_ERROR_LIMIT_M, PRIOR_ERROR_LIMIT_M,
                                                   "m, the navigation prior's error")
    schema["properties"]["vertical_wind"] = record({
        "speed_m_s": number(-20.0, 20.0, "m/s, positive up"),
        **{k: number(0.0, 20000.0, "m") for k in VERTICAL_WIND_KEYS[1:]}})
    schema["properties"]["navigation"] = record({
        k: {"type": "number", "description": "flight-v2 navigation: chute_env.hardware"}
        for k in NAVIGATION_KEYS})
    return schema
