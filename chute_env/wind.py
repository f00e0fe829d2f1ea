"""Wind inputs: constant, altitude profile (shear), gust, sinusoid, turbulence, vertical wind.

A :class:`WindField` describes the wind of one descent.  :meth:`WindField.build` turns it into the
kernel's inputs: a small parameter vector (gust, Eq. 10 sinusoid) and a table of wind against
altitude on a uniform grid (constant + profile + turbulence).  Random samples are drawn only in
``build``, from the generator the caller passes, so a seeded generator gives the same wind.

Stochastic turbulence: no Mars standard exists (NOTES), so we use the first-order Dryden form as a
frozen field in altitude: a stationary Gauss-Markov process with autocorrelation
sigma^2 exp(-|dz| / length), sampled exactly (AR(1)) on the table grid.  The vehicle flies through
it as it descends, so the field seen is the same whatever the guidance does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from chute_env.physics import layout as L
from chute_env.validation import check_number

TABLE_SPACING_M = 1.0
SEED_LIMIT = 2**31 - 1  # seeds of the per-episode random streams
# The largest gust, Eq. 10 amplitude, Dryden intensity and vertical wind [m/s] accepted.
# Measured (python -m eval.divergence, issue 31 item 7): a 60 m/s step gust, a 30 m/s sinusoid,
# a 20 m/s Dryden field (the limits until 0.2.x) and a 12 m/s vertical wind diverge at accepted
# steps; these fly with the strongest start winds at the dispersions' corners.  The frozen
# suites stay within 25, 4, 4 and 10 m/s.
GUST_LIMIT_M_S = 30.0
SINE_LIMIT_M_S = 10.0
DRYDEN_LIMIT_M_S = 10.0
VERTICAL_LIMIT_M_S = 10.0


@dataclass(frozen=True)
class Gust:
    """Altitude-band gust (Sec. II-D): speed inside [bottom, top], linear ramps of ``ramp_m``
    inside the band's edges."""

    speed_m_s: float = 20.0
    top_m: float = 4000.0
    bottom_m: float = 3900.0
    ramp_m: float = 10.0

    def __post_init__(self) -> None:
        check_number("gust.speed_m_s", self.speed_m_s, -GUST_LIMIT_M_S, GUST_LIMIT_M_S)
        check_number("gust.bottom_m", self.bottom_m, 0.0, 20000.0)
        check_number("gust.top_m", self.top_m, self.bottom_m, 20000.0)
        check_number("gust.ramp_m", self.ramp_m, 0.0, 0.5 * (self.top_m - self.bottom_m))


@dataclass(frozen=True)
class Sinusoid:
    """Eq. 10: V_w = A sin(omega t + phase), omega in rad/s (NOTES: the narrative needs rad/s)."""

    amplitude_m_s: float = 2.4
    omega_rad_s: float = 1.0
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        check_number("turbulence.amplitude_m_s", self.amplitude_m_s, 0.0, SINE_LIMIT_M_S)
        check_number("turbulence.omega_rad_s", self.omega_rad_s, 0.0, 500.0)
        check_number("turbulence.phase_rad", self.phase_rad, -2 * math.pi, 2 * math.pi)


@dataclass(frozen=True)
class Dryden:
    """Stochastic turbulence: first-order Dryden-form field in altitude, sigma and length user-set
    (Mars-scaled defaults: sigma = 2.4 m/s from the paper's Ref. 14).  ``seed`` names the
    realisation: an episode's field is drawn from ``default_rng(seed)``, so it can be replayed."""

    intensity_m_s: float = 2.4
    length_m: float = 100.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_number("turbulence.intensity_m_s", self.intensity_m_s, 0.0, DRYDEN_LIMIT_M_S)
        check_number("turbulence.length_m", self.length_m, 5.0, 5000.0)
        check_number("turbulence.seed", self.seed, 0, SEED_LIMIT, integer=True)

    def sample(self, rng: np.random.Generator, points: int, spacing_m: float) -> np.ndarray:
        from scipy.signal import lfilter  # imported here: `import chute_env` stays light

        phi = math.exp(-spacing_m / self.length_m)
        noise = rng.standard_normal(points) * (self.intensity_m_s * math.sqrt(1.0 - phi * phi))
        noise[0] *= 1.0 / math.sqrt(1.0 - phi * phi)  # start in the stationary distribution
        return lfilter([1.0], [1.0, -phi], noise)


@dataclass(frozen=True)
class VerticalWind:
    """An updraft (``speed_m_s`` > 0) or downdraft band: the vertical wind is ``speed_m_s``
    inside [bottom_m, top_m], with linear ramps of ``ramp_m`` inside the edges, 0 outside.
    Convective updrafts of about 10 m/s reach 5 km over some Mars landing sites (Rafkin &
    Michaels, JGR 2003); the limit is that (VERTICAL_LIMIT_M_S)."""

    speed_m_s: float = 0.0
    top_m: float = 4000.0
    bottom_m: float = 1000.0
    ramp_m: float = 500.0

    def __post_init__(self) -> None:
        check_number("vertical_wind.speed_m_s", self.speed_m_s, -VERTICAL_LIMIT_M_S,
                     VERTICAL_LIMIT_M_S)
        check_number("vertical_wind.bottom_m", self.bottom_m, 0.0, 20000.0)
        check_number("vertical_wind.top_m", self.top_m, self.bottom_m, 20000.0)
        check_number("vertical_wind.ramp_m", self.ramp_m, 0.0, 0.5 * (self.top_m - self.bottom_m))


@dataclass(frozen=True)
class WindField:
    """The wind of one descent, sampled at the canopy force point: horizontal (positive toward
    +y) and an optional ``vertical`` band (positive up).

    ``profile``: optional (altitude_m, speed_m_s) knots, linearly interpolated (held constant
    outside) and added to ``constant_m_s``: shear layers, jets, any measured profile.
    """

    constant_m_s: float = 0.0
    profile: tuple[tuple[float, float], ...] | None = None
    gust: Gust | None = None
    turbulence: Sinusoid | Dryden | None = None
    vertical: VerticalWind | None = None

    def __post_init__(self) -> None:
        check_number("wind_m_s", self.constant_m_s, -60.0, 60.0)
        if self.profile is not None:
            altitudes = [float(a) for a, _ in self.profile]
            if len(altitudes) < 2 or any(b <= a for a, b in zip(altitudes, altitudes[1:])):
                raise ValueError("wind profile needs >= 2 knots with strictly increasing altitude")
            for altitude, speed in self.profile:
                check_number("wind profile altitude_m", altitude, 0.0, 20000.0)
                check_number("wind profile speed_m_s", speed, -60.0, 60.0)

    def build(self, rng: np.random.Generator | None, z_min_m: float, z_max_m: float,
              spacing_m: float = TABLE_SPACING_M) -> tuple[np.ndarray, np.ndarray]:
        """Kernel inputs (wind parameters, altitude table) covering [z_min_m, z_max_m]."""
        points = int(math.ceil((z_max_m - z_min_m) / spacing_m)) + 1
        altitude = z_min_m + spacing_m * np.arange(points)
        table = np.full(points, float(self.constant_m_s))
        if self.profile is not None:
            knots = np.array(self.profile, dtype=float)
            table += np.interp(altitude, knots[:, 0], knots[:, 1])
        w = np.zeros(L.N_WIND)
        if isinstance(self.turbulence, Dryden):
            if rng is None:  # the realisation named by the turbulence's own seed
                rng = np.random.default_rng(self.turbulence.seed)
            table += self.turbulence.sample(rng, points, spacing_m)
        elif isinstance(self.turbulence, Sinusoid):
            w[L.SINE_AMPLITUDE] = self.turbulence.amplitude_m_s
            w[L.SINE_OMEGA] = self.turbulence.omega_rad_s
            w[L.SINE_PHASE] = self.turbulence.phase_rad
        if self.gust is not None:
            w[L.GUST_SPEED], w[L.GUST_TOP] = self.gust.speed_m_s, self.gust.top_m
            w[L.GUST_BOTTOM], w[L.GUST_RAMP] = self.gust.bottom_m, self.gust.ramp_m
        if self.vertical is not None:
            v = self.vertical
            w[L.UPDRAFT_SPEED], w[L.UPDRAFT_TOP] = v.speed_m_s, v.top_m
            w[L.UPDRAFT_BOTTOM], w[L.UPDRAFT_RAMP] = v.bottom_m, v.ramp_m
        w[L.TABLE_Z0], w[L.TABLE_DZ] = z_min_m, spacing_m
        return w, table
