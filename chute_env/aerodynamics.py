"""Disk-gap-band canopy aerodynamics: C_D, C_L, C_m against the angle of attack.

Inside |alpha| <= 20 deg (the range of Fig. 1, wind-tunnel data at M = 0.29 from Cruz et al.) the
table *is* the straight-line fit the paper linearises with (Sec. IV): C_D = C_D,0,
C_L = k_CL alpha, C_m = k_Cm alpha, so the least-squares lines of the table over +-20 deg return
exactly the paper's coefficients.  Beyond 20 deg, where no data exist, the curves continue
smoothly (C1 cubic Hermite through the knots below) to a bluff-body behaviour: the drag rises to a
broadside value at 90 deg, the lift decays to zero at 90 deg and stays zero, and the pitching moment
stays restoring up to the unstable trim at 180 deg.  All three are even/odd in alpha.  Large angles
therefore never leave the model; they simply sit in a documented, data-free region.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from chute_env.params import Parachute

TABLE_POINTS = 721  # 0.5 deg spacing over [-180, 180] deg
DATA_LIMIT_DEG = 20.0  # Fig. 1

# Knots beyond the data (deg, value, slope per rad).  Chosen for a smooth, bounded bluff body.
_CD_BROADSIDE, _CD_REVERSED = 0.60, 0.40
_CL_PEAK_DEG, _CL_PEAK = 45.0, 0.22
_CM_PEAK_DEG, _CM_PEAK = 70.0, -0.45


def _hermite(knots: list[tuple[float, float, float]]) -> CubicHermiteSpline:
    deg, value, slope = (np.array(column, dtype=float) for column in zip(*knots))
    return CubicHermiteSpline(np.radians(deg), value, slope)


def _curves(chute: Parachute) -> tuple[CubicHermiteSpline, ...]:
    a20 = math.radians(DATA_LIMIT_DEG)
    drag = _hermite([(0, chute.cd0, 0), (20, chute.cd0, 0), (90, _CD_BROADSIDE, 0),
                     (180, _CD_REVERSED, 0)])
    lift = _hermite([(0, 0, chute.kcl_1_rad), (20, chute.kcl_1_rad * a20, chute.kcl_1_rad),
                     (_CL_PEAK_DEG, _CL_PEAK, 0), (90, 0, 0), (180, 0, 0)])
    moment = _hermite([(0, 0, chute.kcm_1_rad), (20, chute.kcm_1_rad * a20, chute.kcm_1_rad),
                       (_CM_PEAK_DEG, _CM_PEAK, 0), (180, 0, 0)])
    return drag, lift, moment


def coefficients(alpha_rad: np.ndarray | float, chute: Parachute | None = None) -> np.ndarray:
    """(C_D, C_L, C_m) at the given angles of attack [rad] (any range: wrapped to [-pi, pi])."""
    chute = chute or Parachute()
    alpha = np.angle(np.exp(1j * np.asarray(alpha_rad, dtype=float)))
    drag, lift, moment = _curves(chute)
    magnitude, sign = np.abs(alpha), np.sign(alpha)
    return np.stack([drag(magnitude), sign * lift(magnitude), sign * moment(magnitude)])


def coefficient_table(chute: Parachute | None = None, points: int = TABLE_POINTS) -> np.ndarray:
    """The (3, points) table the kernel interpolates linearly, on a uniform grid [-pi, pi]."""
    return np.ascontiguousarray(coefficients(np.linspace(-math.pi, math.pi, points), chute))


def linear_fit(chute: Parachute | None = None) -> dict[str, float]:
    """Straight-line least-squares fits of the table over +-20 deg (= Sec. IV's values)."""
    grid = np.linspace(-math.pi, math.pi, TABLE_POINTS)
    inside = np.abs(grid) <= math.radians(DATA_LIMIT_DEG) + 1e-12
    table = coefficient_table(chute)[:, inside]
    alpha = grid[inside]
    (_, cd0), (kcl, _), (kcm, _) = (np.polyfit(alpha, row, 1) for row in table)
    return {"cd0": float(cd0), "kcl_1_rad": float(kcl), "kcm_1_rad": float(kcm)}
