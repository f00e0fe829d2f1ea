"""The linearised rigid body of Sec. IV: x_dot = A dx + B T (Eqs. 12-14, 21-22).

The gains of the classical baselines (``agents.gains``), the stability analysis
(``eval.stability``) and the estimator's model schedule (``agents.guidance``) all start here.

Linearisation (Sec. IV, Eqs. 12-14, 21-22)
------------------------------------------
* Point (Eq. 12, read as in NOTES): y = 0, z = 1000 m (COM altitude), theta = gamma = -90 deg,
  Vy = 0, Vz = -70 m/s, omega = 0.
* ``A = df/dx`` is the central-difference Jacobian of the compiled rigid-body right-hand side
  (``chute_env.simulator.jacobian``); ``B = df/dT`` the central difference in the thrust [N]
  (Eq. 22: B = [0, 0, 0, -sin x3 / m, cos x3 / m, -z_bs / I_tot]).
* "rho and g frozen at 1000 m" (Sec. IV): the kernel evaluates the density at the canopy, z_pc =
  23.7 m above the COM.  We (i) rescale the density so that the canopy sees rho(1000 m) at the
  linearisation point (``DENSITY_SCALE`` = rho(1000) / rho(1023.7), a 0.2 % change), and (ii)
  drop the z-column of the Jacobian, i.e. differentiate only with respect to the other states: that
  column holds the density and gravity gradients (df5/dz = -3.4e-4 1/s^2, the only non-zero
  entry), which the paper's frozen-atmosphere model does not have.  The horizontal block does not
  depend on z at all, so (ii) affects only the vertical eigenvalue.
* The inertial mass is m = m_g + m_a and I_tot includes the added inertia (Eq. 3), as in the
  kernel; gravity acts on m_g only (NOTES, Eq. 4).

Second-order modes
------------------
:func:`horizontal_pair` picks the horizontal eigenmotion out of a (closed-loop) A;
:func:`omega_zeta` and :func:`target_eigenvalue` convert between an eigenpair and its natural
frequency omega [rad/s] and damping ratio zeta (the definitions of Table 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from chute_env.aerodynamics import coefficient_table
from chute_env.params import Vehicle, pack
from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.simulator import jacobian
from chute_env.validation import check_number
from chute_env.wind import WindField

THRUST_STEP_N = 1.0  # central-difference step of B = df/dT (the thrust enters linearly)
MASS_CHOICES = ("inertial", "gravitational")
HORIZONTAL_STATES = [L.Y, L.THETA, L.VY, L.OMEGA]  # decoupled from (z, Vz) at theta = -90 deg


@dataclass(frozen=True)
class LinearisationPoint:
    """The steady-state point of Eq. 12 and the modelling choices of the linearisation.

    ``density_altitude_m``: altitude [m] whose Eq. 9 density is frozen into the model (None: the
    COM altitude ``altitude_m``, the paper's "rho frozen at 1000 m").  ``mass``: "inertial" uses
    m = m_g + m_a (the kernel's Eq. 4), "gravitational" uses m_g alone (the added mass then acts on
    the rotation only).
    """

    altitude_m: float = 1000.0  # Eq. 12, x2
    vz_m_s: float = -70.0  # Eq. 12, x5 (NOTES: -70 m/s, descending)
    theta_deg: float = -90.0  # Eq. 12, x3 = gamma (NOTES: -90 deg, hanging)
    density_altitude_m: float | None = None
    mass: str = "inertial"

    def __post_init__(self) -> None:
        if self.mass not in MASS_CHOICES:
            raise ValueError(f"mass must be one of {MASS_CHOICES}, got {self.mass!r}")
        for name in ("altitude_m", "vz_m_s", "theta_deg"):
            check_number(f"LinearisationPoint.{name}", getattr(self, name))
        if self.vz_m_s >= 0.0:
            raise ValueError(f"vz_m_s must be negative (descending), got {self.vz_m_s!r}")

    def state(self) -> np.ndarray:
        """The 6-element rigid-body state x_ss (Eq. 12)."""
        x = np.zeros(L.N_RIGID)
        x[L.Z] = self.altitude_m
        x[L.THETA] = math.radians(self.theta_deg)
        x[L.VZ] = self.vz_m_s
        return x


@dataclass(frozen=True)
class LinearModel:
    """x_dot = A dx + B T (Eq. 21) of ``vehicle`` at ``point``; T in N.  ``params`` are the kernel
    parameters the Jacobian was taken with (density frozen, mass choice applied)."""

    a: np.ndarray
    b: np.ndarray
    vehicle: Vehicle
    point: LinearisationPoint
    params: np.ndarray
    density_kg_m3: float
    inertial_mass_kg: float
    inertia_kg_m2: float


def linearisation_params(vehicle: Vehicle, point: LinearisationPoint) -> tuple[np.ndarray, float]:
    """Kernel parameters with the density frozen at the point's density altitude and the chosen
    inertial mass; returns (params, frozen density [kg/m^3])."""
    p = pack(vehicle)
    arm_pc = vehicle.rigid_arms_m[0]
    z_canopy = point.altitude_m + arm_pc * -math.sin(math.radians(point.theta_deg))
    z_rho = point.altitude_m if point.density_altitude_m is None else point.density_altitude_m
    rho = float(kernel.density(p, z_rho))
    p[L.DENSITY_SCALE] *= rho / float(kernel.density(p, z_canopy))
    if point.mass == "gravitational":
        # rigid_rhs divides by RB_MASS + m_a: remove m_a so that the inertial mass is m_g.  RB_MASS
        # also weighs gravity, which enters only f5's constant term and its z-column (dropped).
        p[L.RB_MASS] -= vehicle.parachute.added_mass_kg(rho)
    return p, rho


def linear_model(vehicle: Vehicle | None = None,
                 point: LinearisationPoint | None = None) -> LinearModel:
    """A (Eq. 14, numerically, z-column dropped: rho and g frozen) and B (Eq. 22) of the rigid
    body at ``point`` (default: Eq. 12)."""
    vehicle = vehicle or Vehicle()
    point = point or LinearisationPoint()
    params, rho = linearisation_params(vehicle, point)
    aero = coefficient_table(vehicle.parachute)
    wind = WindField().build(None, 0.0, 1.0)
    x = point.state()
    a = jacobian("rigid", x, params, aero, 0.0, wind)
    a[:, L.Z] = 0.0  # frozen atmosphere and gravity (Sec. IV): no z-dependence
    plus, minus = np.empty(L.N_RIGID), np.empty(L.N_RIGID)
    kernel.rhs(kernel.RIGID, x, params, aero, wind[0], wind[1], THRUST_STEP_N, 0.0, plus)
    kernel.rhs(kernel.RIGID, x, params, aero, wind[0], wind[1], -THRUST_STEP_N, 0.0, minus)
    b = (plus - minus) / (2.0 * THRUST_STEP_N)  # Eq. 22
    added_mass = vehicle.parachute.added_mass_kg(rho)
    mass = params[L.RB_MASS] + added_mass
    inertia = params[L.RB_INERTIA] + vehicle.parachute.added_inertia_kg_m2(
        rho, vehicle.rigid_arms_m[0])
    return LinearModel(a, b, vehicle, point, params, rho, float(mass), float(inertia))


def terminal_speed_m_s(vehicle: Vehicle, altitude_m: float) -> float:
    """Steady vertical descent speed at an altitude: m_g g = q S C_D0 (rho at the COM)."""
    p = pack(vehicle)
    rho = float(kernel.density(p, altitude_m))
    g = -float(kernel.gravity(p, altitude_m))
    chute = vehicle.parachute
    return math.sqrt(2.0 * vehicle.total_mass_kg * g / (rho * chute.reference_area_m2 * chute.cd0))


def horizontal_pair(a: np.ndarray) -> tuple[complex, complex]:
    """The two eigenvalues of the horizontal eigenmotion of a (closed-loop) rigid-body A.

    At the symmetric point the (y, theta, Vy, omega) block is decoupled from (z, Vz) (Eq. 14:
    df4/dx5 = df6/dx5 = 0); of its four eigenvalues the attitude pair is ~40x faster, so the
    horizontal motion is the pair of smallest modulus (complex conjugate, or two reals when
    overdamped).
    """
    block = a[np.ix_(HORIZONTAL_STATES, HORIZONTAL_STATES)]
    eig = sorted(np.linalg.eigvals(block), key=abs)
    first, second = complex(eig[0]), complex(eig[1])
    if first.imag < 0.0:
        first, second = second, first
    return first, second


def omega_zeta(pair: tuple[complex, complex]) -> tuple[float, float]:
    """Natural frequency [rad/s] and damping ratio of a second-order pair of eigenvalues:
    omega^2 = lambda1 lambda2, 2 zeta omega = -(lambda1 + lambda2) (valid when overdamped too)."""
    product = (pair[0] * pair[1]).real
    omega = math.sqrt(product)
    return float(omega), float(-(pair[0] + pair[1]).real / (2.0 * omega))


def target_eigenvalue(omega_rad_s: float, zeta: float) -> complex:
    """lambda = -zeta omega + i omega sqrt(1 - zeta^2) (underdamped second-order pair)."""
    if not (omega_rad_s > 0.0 and 0.0 < zeta < 1.0):
        raise ValueError(f"need omega > 0 and 0 < zeta < 1, got {omega_rad_s!r}, {zeta!r}")
    return complex(-zeta * omega_rad_s, omega_rad_s * math.sqrt(1.0 - zeta * zeta))
