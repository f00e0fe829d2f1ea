"""Observation and reward definitions shared by the single and the vector env.

The reward terms themselves are computed by the compiled bookkeeping
(``chute_env.physics.episode``) from the weights here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from chute_env.params import check_fields
from chute_env.physics import layout as L

# Observation: (quantity, unit, scale).  obs[i] = quantity / scale, clipped to +-OBS_LIMIT.
OBSERVATION_TABLE = (
    ("payload lateral position relative to the target", "m", 1000.0),
    ("payload lateral velocity", "m/s", 20.0),
    ("payload altitude above the hand-over altitude", "m", 5000.0),
    ("payload vertical velocity (negative: descending)", "m/s", 100.0),
    # theta + 90 deg as integrated, not wrapped (the metrics' attitude_from_vertical wraps it)
    ("parachute tilt, theta + 90 deg (unwrapped)", "rad", 0.5),
    ("backshell tilt, theta + 90 deg (unwrapped)", "rad", 0.5),
    ("payload tilt, theta + 90 deg (unwrapped)", "rad", 0.5),
    ("parachute pitch rate", "rad/s", 2.0),
    ("backshell pitch rate", "rad/s", 2.0),
    ("payload pitch rate", "rad/s", 2.0),
)
WIND_ROW = ("horizontal wind at the canopy force point (only with observe_wind=True)", "m/s",
            20.0)
OBS_LIMIT = 10.0
OBS_SCALE = np.array([row[2] for row in OBSERVATION_TABLE])
WIND_SCALE = WIND_ROW[2]

PAYLOAD = 2 * L.BODY
# State indices of the observed quantities, in the order of OBSERVATION_TABLE
OBS_INDEX = np.array([PAYLOAD + L.Y, PAYLOAD + L.VY, PAYLOAD + L.Z, PAYLOAD + L.VZ]
                     + [b * L.BODY + L.THETA for b in range(L.N_BODIES)]
                     + [b * L.BODY + L.OMEGA for b in range(L.N_BODIES)])


def observation_offset(handover_altitude_m: float) -> np.ndarray:
    """Added to state[..., OBS_INDEX]: altitude above the hand-over, tilt theta + 90 deg."""
    offset = np.zeros(OBS_INDEX.size)
    offset[2] = -handover_altitude_m
    offset[4:7] = math.pi / 2
    return offset


def unscale_observation(obs: np.ndarray) -> np.ndarray:
    """Observation (..., 10 or 11) back to SI units (the inverse of the scaling)."""
    obs = np.asarray(obs, dtype=float)
    scale = np.append(OBS_SCALE, WIND_SCALE)[: obs.shape[-1]]
    return obs * scale


@dataclass(frozen=True)
class NavigationNoise:
    """1-sigma white noise added to the observed quantities (navigation errors)."""

    position_m: float = 0.0
    velocity_m_s: float = 0.0
    attitude_rad: float = 0.0
    rate_rad_s: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "navigation_noise", 0.0)

    @property
    def enabled(self) -> bool:
        return any(getattr(self, f.name) > 0 for f in fields(self))

    def sigma(self) -> np.ndarray:
        """Per observed quantity (10,)."""
        return np.array([self.position_m, self.velocity_m_s, self.position_m, self.velocity_m_s]
                        + [self.attitude_rad] * 3 + [self.rate_rad_s] * 3)


# A reward weight's largest value: far above any a training uses (10), and low enough that no
# episode's reward can overflow to infinity (a miss of 1e5 km costs 1e12 at this weight)
MAX_REWARD_WEIGHT = 1.0e6


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see the env docstring, section Rewards)."""

    progress: float = 1.0  # per 100 m of lateral error removed (dense, telescoping)
    miss: float = 1.0  # terminal, per 100 m of miss distance at the hand-over altitude
    lateral_speed: float = 0.1  # terminal, per m/s of payload lateral speed
    success: float = 1.0  # terminal bonus when the miss distance is within the success radius
    propellant: float = 0.5  # per kg of propellant
    attitude: float = 0.05  # per rad^2 s of attitude excursion, summed over the three bodies

    def __post_init__(self) -> None:
        check_fields(self, "reward_weights", 0.0, MAX_REWARD_WEIGHT)

    def to_dict(self) -> dict:
        return asdict(self)


def coerce(cls, value, name: str):
    """Accept an instance of ``cls``, a dict of its fields, or None (defaults)."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, dict):
        allowed = {f.name for f in fields(cls)}
        unknown = set(value) - allowed
        if unknown:
            raise ValueError(f"{name} has unknown key(s) {sorted(unknown)}; allowed: "
                             f"{sorted(allowed)}")
        return cls(**value)
    raise ValueError(f"{name} must be a {cls.__name__}, a dict or None, got {value!r}")


_REAL_KINDS = "iuf"  # numpy dtype kinds of real numbers (not bool, complex, str, object)


def real_actions(actions, size: int) -> np.ndarray:
    """The one check of the envs' actions: ``size`` real, finite numbers (any shape holding
    exactly that many), as float64 (size,), unclipped.  A string, a bool, a complex number, a
    wrong count or a NaN/inf raises ValueError naming what was given."""
    values = np.asarray(actions)
    if values.dtype.kind not in _REAL_KINDS:
        raise ValueError(f"actions must be real numbers in [-1, 1] (clipped), got "
                         f"{_brief(actions)} (dtype {values.dtype})")
    if values.size != size:
        raise ValueError(f"actions must hold exactly {size} value(s), got {_brief(actions)}")
    values = values.astype(np.float64).reshape(size)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"actions must be finite (values in [-1, 1], clipped), got "
                         f"{_brief(actions)}")
    return values


def _brief(actions) -> str:
    """What was given, on one line and short (an array of 64 rows printed 64 lines)."""
    text = " ".join(repr(actions).split())
    return text if len(text) <= 120 else text[:117] + "..."
