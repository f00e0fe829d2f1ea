"""Independent plain-Python reference of the physics, for the verification tests.

Written directly from the paper (Trovarelli & Mooij, AIAA 2019-0665) and its reading notes
(/work/shared/paper/NOTES.md), *without* importing the compiled kernel: only the parameter
dataclasses of ``chute_env.params`` are used, for the numbers.

* :class:`ReferenceMultibody` -- Eqs. 6-8 in the paper's own form: hinge positions (Eq. 7),
  ``cart2pol`` of the hinge differences, F_e = -k (rho - L) along the riser angle theta_r, hinge
  torques -F_e sin(theta_r - theta_i) l_i, canopy aerodynamics with the airspeed taken at the force
  point z_COP = l1a beyond the canopy COM (on the side away from the risers) including omega x r,
  added mass (Eq. 1-2) on the canopy translational inertia only, I_a = 0.4 m_a R^2, gravity (Eq. 11)
  on the gravitational masses only, lateral thrust on the backshell along (-sin th2, cos th2).
* :func:`double_pendulum_rhs` -- a Lagrange derivation of the rigid double pendulum formed by the
  backshell and the payload hanging from a fixed pin (test of Sec. III).
* :func:`gust_wind` -- the altitude-band gust of Sec. II-D.
* energy / momentum of the conservative multibody.

State layout (same as the kernel's, but restated here): per body i = canopy, backshell, payload,
[y, z, theta, vy, vz, omega] at offset 6 i.
"""

from __future__ import annotations

import math

import numpy as np

from chute_env.params import MarsAtmosphere, Vehicle

DATA_LIMIT_RAD = math.radians(20.0)


def wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def cart2pol(dy: float, dz: float) -> tuple[float, float]:
    """MATLAB's cart2pol, returned as (rho, theta) as in Eq. 8."""
    return math.hypot(dy, dz), math.atan2(dz, dy)


def mars_density(atm: MarsAtmosphere, h: float) -> float:
    """Eq. 9 (NASA Glenn Mars model, p read as 0.699 exp(-0.00009 h))."""
    p_kpa = atm.pressure_ref_kpa * math.exp(-atm.pressure_decay_1_m * h)
    if h > atm.layer_altitude_m:
        t_c = atm.temp_upper_c + atm.temp_upper_slope_c_m * h
    else:
        t_c = atm.temp_lower_c + atm.temp_lower_slope_c_m * h
    return p_kpa / (atm.gas_constant_kj_kg_k * (t_c + 273.1))


def mars_gravity(atm: MarsAtmosphere, h: float) -> float:
    """Eq. 11, z up: g = -mu / (R + h)^2."""
    return -atm.mu_m3_s2 / (atm.radius_m + h) ** 2


def gust_wind(z: float, speed: float = 20.0, bottom: float = 3900.0, top: float = 4000.0,
              ramp: float = 10.0) -> float:
    """Sec. II-D: ``speed`` between ``bottom`` and ``top``, reached through linear ramps of
    ``ramp`` metres inside the band."""
    if z < bottom or z > top:
        return 0.0
    if z < bottom + ramp:
        return speed * (z - bottom) / ramp
    if z > top - ramp:
        return speed * (top - z) / ramp
    return speed


def no_wind(z: float, t: float) -> float:
    return 0.0


class AngleOfAttackOutOfRange(RuntimeError):
    """The reference only knows the linear aerodynamics of Sec. IV (|alpha| <= 20 deg)."""


class ReferenceMultibody:
    """Eqs. 6-8 of the paper, plain Python, one call per derivative."""

    def __init__(self, vehicle: Vehicle | None = None, wind=None, gravity_on: bool | None = None,
                 aerodynamics_on: bool | None = None, beyond_data: str = "raise") -> None:
        """``beyond_data``: what to do when |alpha| > 20 deg (no wind-tunnel data, Fig. 1):
        "raise" (default) or "table": interpolate ``chute_env.aerodynamics.coefficient_table``
        (the documented data-free continuation) linearly on its own grid."""
        v = vehicle or Vehicle()
        self.vehicle = v
        pc, bs, pl, r = v.parachute, v.backshell, v.payload, v.risers
        self.atm = v.atmosphere
        self.m1, self.m2, self.m3 = pc.mass_kg, bs.mass_kg, pl.mass_kg
        self.i1, self.i2, self.i3 = pc.inertia_kg_m2, bs.inertia_kg_m2, pl.inertia_kg_m2
        # Sec. II-C: the suspension lines projected on the canopy axis
        self.l1a = pc.suspension_length_m * math.cos(math.radians(pc.suspension_half_cone_deg))
        self.l2a, self.l2b, self.l3b = bs.upper_hinge_m, bs.lower_hinge_m, pl.hinge_m
        self.ka = self.kb = r.stiffness_n_m
        self.len_a, self.len_b = r.upper_length_m, r.lower_length_m
        self.sref, self.d0 = pc.reference_area_m2, pc.diameter_m
        self.z_cop = self.l1a if v.force_point_m is None else v.force_point_m
        self.cd0, self.kcl, self.kcm = pc.cd0, pc.kcl_1_rad, pc.kcm_1_rad
        # Eq. 2
        p = pc.porosity
        self.k_added = 1.068 * (1.0 - 1.465 * p - 0.25975 * p**2 + 1.2626 * p**3)
        self.radius = pc.diameter_m / 2.0
        self.gravity_on = v.gravity if gravity_on is None else gravity_on
        self.aero_on = v.aerodynamics if aerodynamics_on is None else aerodynamics_on
        self.wind = wind or no_wind
        self.max_alpha = 0.0
        if beyond_data not in ("raise", "table"):
            raise ValueError(beyond_data)
        self.beyond_data = beyond_data
        self._table = None
        if beyond_data == "table":
            from chute_env.aerodynamics import coefficient_table

            self._table = coefficient_table(pc)
            self._grid = np.linspace(-math.pi, math.pi, self._table.shape[1])

    # --- environment ---------------------------------------------------------------------
    def density(self, z: float) -> float:
        return mars_density(self.atm, z)

    def g(self, z: float) -> float:
        return mars_gravity(self.atm, z) if self.gravity_on else 0.0

    def added_mass(self, rho: float) -> float:
        """Eq. 1."""
        return 2.0 / 3.0 * math.pi * self.radius**3 * rho * self.k_added

    def coefficients(self, alpha: float) -> tuple[float, float, float]:
        """Sec. IV linear aerodynamics (the table is exactly these lines within +-20 deg)."""
        if abs(alpha) > DATA_LIMIT_RAD + 1e-12:
            if self._table is not None:
                return tuple(float(np.interp(alpha, self._grid, row)) for row in self._table)
            raise AngleOfAttackOutOfRange(f"alpha = {math.degrees(alpha):.3f} deg")
        return self.cd0, self.kcl * alpha, self.kcm * alpha

    # --- Eq. 6-8 --------------------------------------------------------------------------
    def hinges(self, s):
        y1, z1, th1 = s[0], s[1], s[2]
        y2, z2, th2 = s[6], s[7], s[8]
        y3, z3, th3 = s[12], s[13], s[14]
        h1a = (y1 + self.l1a * math.cos(th1), z1 + self.l1a * math.sin(th1))
        h2a = (y2 - self.l2a * math.cos(th2), z2 - self.l2a * math.sin(th2))
        h2b = (y2 + self.l2b * math.cos(th2), z2 + self.l2b * math.sin(th2))
        h3b = (y3 - self.l3b * math.cos(th3), z3 - self.l3b * math.sin(th3))  # Eq. 7 with theta3
        return h1a, h2a, h2b, h3b

    def risers(self, s):
        """Eq. 8: (rho_a, theta_ra, F_ea, rho_b, theta_rb, F_eb)."""
        h1a, h2a, h2b, h3b = self.hinges(s)
        rho_a, th_ra = cart2pol(h2a[0] - h1a[0], h2a[1] - h1a[1])
        rho_b, th_rb = cart2pol(h3b[0] - h2b[0], h3b[1] - h2b[1])
        fe_a = -self.ka * (rho_a - self.len_a)
        fe_b = -self.kb * (rho_b - self.len_b)
        return rho_a, th_ra, fe_a, rho_b, th_rb, fe_b

    def canopy_aero(self, s, t):
        """(D, L, M, gamma, alpha, rho) at the force point z_COP beyond the canopy COM."""
        y1, z1, th1, vy1, vz1, w1 = s[0:6]
        # force point: z_cop from the COM along -axis (away from the risers)
        r_y, r_z = -self.z_cop * math.cos(th1), -self.z_cop * math.sin(th1)
        z_point = z1 + r_z
        rho = self.density(z_point)
        if not self.aero_on:
            return 0.0, 0.0, 0.0, 0.0, 0.0, rho
        # velocity of the force point: v + omega x r
        vp_y = vy1 - w1 * r_z
        vp_z = vz1 + w1 * r_y
        va_y = vp_y - self.wind(z_point, t)
        va_z = vp_z
        gamma = math.atan2(va_z, va_y)
        alpha = wrap(th1 - gamma)
        self.max_alpha = max(self.max_alpha, abs(alpha))
        cd, cl, cm = self.coefficients(alpha)
        q = 0.5 * rho * (va_y**2 + va_z**2)
        return (q * self.sref * cd, q * self.sref * cl, q * self.sref * self.d0 * cm, gamma, alpha,
                rho)

    def rhs(self, t, s, thrust: float = 0.0) -> np.ndarray:
        th1, th2, th3 = s[2], s[8], s[14]
        _, th_ra, fe_a, _, th_rb, fe_b = self.risers(s)
        drag, lift, moment, gamma, alpha, rho = self.canopy_aero(s, t)
        ma = self.added_mass(rho) if self.aero_on else 0.0
        ia = 0.4 * ma * self.radius**2
        cg, sg = math.cos(gamma), math.sin(gamma)
        m1, m2, m3 = self.m1, self.m2, self.m3
        g1, g2, g3 = self.g(s[1]), self.g(s[7]), self.g(s[13])
        d = np.empty(18)
        d[0:3] = s[3:6]
        d[6:9] = s[9:12]
        d[12:15] = s[15:18]
        # Eq. 6, canopy
        d[3] = (-drag * cg - lift * sg - fe_a * math.cos(th_ra)) / (m1 + ma)
        d[4] = (g1 * m1 - drag * sg + lift * cg - fe_a * math.sin(th_ra)) / (m1 + ma)
        d[5] = (-drag * math.sin(alpha) * self.z_cop - lift * math.cos(alpha) * self.z_cop + moment
                - fe_a * math.sin(th_ra - th1) * self.l1a) / (self.i1 + ia)
        # backshell, with the lateral thrust along (-sin th2, cos th2) through its COM
        d[9] = (fe_a * math.cos(th_ra) - fe_b * math.cos(th_rb) - thrust * math.sin(th2)) / m2
        d[10] = (g2 * m2 + fe_a * math.sin(th_ra) - fe_b * math.sin(th_rb)
                 + thrust * math.cos(th2)) / m2
        d[11] = (-fe_a * math.sin(th_ra - th2) * self.l2a
                 - fe_b * math.sin(th_rb - th2) * self.l2b) / self.i2
        # payload
        d[15] = fe_b * math.cos(th_rb) / m3
        d[16] = (g3 * m3 + fe_b * math.sin(th_rb)) / m3
        d[17] = -fe_b * math.sin(th_rb - th3) * self.l3b / self.i3
        return d

    # --- invariants of the conservative system (aerodynamics off) -------------------------
    def masses(self):
        return (self.m1, self.m2, self.m3), (self.i1, self.i2, self.i3)

    def energy(self, s) -> float:
        """Kinetic + riser strain (+ uniform-field-free gravity is not included: use only with
        gravity off, or add :meth:`gravity_potential`)."""
        (m, inertia) = self.masses()
        kinetic = sum(0.5 * m[i] * (s[6 * i + 3] ** 2 + s[6 * i + 4] ** 2)
                      + 0.5 * inertia[i] * s[6 * i + 5] ** 2 for i in range(3))
        rho_a, _, _, rho_b, _, _ = self.risers(s)
        strain = (0.5 * self.ka * (rho_a - self.len_a) ** 2
                  + 0.5 * self.kb * (rho_b - self.len_b) ** 2)
        return kinetic + strain

    def gravity_potential(self, s) -> float:
        """sum m_i * U(z_i) with U = -mu / (R + z) (Eq. 11 is its gradient)."""
        (m, _) = self.masses()
        mu, radius = self.atm.mu_m3_s2, self.atm.radius_m
        return sum(-m[i] * mu / (radius + s[6 * i + 1]) for i in range(3))

    def momentum(self, s) -> np.ndarray:
        (m, _) = self.masses()
        return np.array([sum(m[i] * s[6 * i + 3] for i in range(3)),
                         sum(m[i] * s[6 * i + 4] for i in range(3))])

    def angular_momentum(self, s) -> float:
        """About the inertial origin: sum m (r x v) + I omega."""
        (m, inertia) = self.masses()
        return sum(m[i] * (s[6 * i] * s[6 * i + 4] - s[6 * i + 1] * s[6 * i + 3])
                   + inertia[i] * s[6 * i + 5] for i in range(3))


# --- Lagrange double pendulum (Sec. III) ---------------------------------------------------

def double_pendulum_rhs(t, x, m2, i2, a2, b2, m3, i3, c3, g):
    """Two rigid bodies hanging from a fixed pin O, derived with Lagrange's equations.

    Body 2 (backshell): pin at O, COM at a2 along its axis u(th2) = (cos th2, sin th2), lower pin
    at b2.  Body 3 (payload): pinned at O + b2 u(th2), COM at c3 along u(th3).  g < 0 (z up).
    Coordinates q = (th2, th3), x = (th2, th3, th2', th3').

        T = 1/2 (m2 a2^2 + i2 + m3 b2^2) th2'^2 + 1/2 (m3 c3^2 + i3) th3'^2
            + m3 b2 c3 cos(th2 - th3) th2' th3'
        V = -g [(m2 a2 + m3 b2) sin th2 + m3 c3 sin th3]

    d/dt dT/dq' - dT/dq + dV/dq = 0 gives
        M11 th2'' + C cos(d) th3'' + C sin(d) th3'^2 - g (m2 a2 + m3 b2) cos th2 = 0
        C cos(d) th2'' + M22 th3'' - C sin(d) th2'^2 - g m3 c3 cos th3 = 0
    with d = th2 - th3, C = m3 b2 c3.
    """
    th2, th3, w2, w3 = x
    m11 = m2 * a2**2 + i2 + m3 * b2**2
    m22 = m3 * c3**2 + i3
    c = m3 * b2 * c3
    d = th2 - th3
    m12 = c * math.cos(d)
    r1 = -c * math.sin(d) * w3**2 + g * (m2 * a2 + m3 * b2) * math.cos(th2)
    r2 = c * math.sin(d) * w2**2 + g * m3 * c3 * math.cos(th3)
    det = m11 * m22 - m12 * m12
    acc2 = (m22 * r1 - m12 * r2) / det
    acc3 = (m11 * r2 - m12 * r1) / det
    return np.array([w2, w3, acc2, acc3])


# --- rigid-body model (Sec. IV, Eqs. 4-5) ----------------------------------------------------

class ReferenceRigid:
    """Eqs. 4-5 as NOTES reads them: COM from the gravitational masses and the Table 2 distances,
    inertial mass m_g + m_a, I = sum(I_i + m_i d_i^2) + I_a (Eq. 3 with the arm z_pc), parachute
    force at z_pc above the COM with the airspeed including omega x r, thrust at the backshell."""

    def __init__(self, vehicle: Vehicle | None = None, wind=None) -> None:
        v = vehicle or Vehicle()
        self.base = ReferenceMultibody(v, wind)
        b = self.base
        masses = (b.m1, b.m2, b.m3)
        self.mg = sum(masses)
        below = (0.0, v.rigid_pc_bs_m, v.rigid_pc_bs_m + v.rigid_bs_pl_m)  # below the canopy COM
        com_below = sum(m * d for m, d in zip(masses, below, strict=True)) / self.mg
        self.z_pc = com_below  # canopy above the COM
        self.z_bs = com_below - v.rigid_pc_bs_m  # backshell above the COM
        arms = [com_below - d for d in below]
        inertias = (b.i1, b.i2, b.i3)
        self.inertia = sum(i + m * d**2 for i, m, d in zip(inertias, masses, arms, strict=True))

    def rhs(self, t, s, thrust: float = 0.0) -> np.ndarray:
        b = self.base
        y, z, th, vy, vz, w = s
        r_y, r_z = -self.z_pc * math.cos(th), -self.z_pc * math.sin(th)
        z_chute = z + r_z
        rho = b.density(z_chute)
        va_y = vy - w * r_z - b.wind(z_chute, t)
        va_z = vz + w * r_y
        gamma = math.atan2(va_z, va_y)
        alpha = wrap(th - gamma)
        cd, cl, cm = b.coefficients(alpha)
        q = 0.5 * rho * (va_y**2 + va_z**2)
        drag, lift, moment = q * b.sref * cd, q * b.sref * cl, q * b.sref * b.d0 * cm
        ma = b.added_mass(rho)
        ia = 0.4 * ma * b.radius**2 + ma * self.z_pc**2  # Eq. 3
        m = self.mg + ma
        cg, sg = math.cos(gamma), math.sin(gamma)
        return np.array([
            vy, vz, w,
            (-lift * sg - drag * cg - thrust * math.sin(th)) / m,  # Eq. 4
            (self.mg * b.g(z) + lift * cg - drag * sg + thrust * math.cos(th)) / m,
            (moment - self.z_pc * (lift * math.cos(alpha) + drag * math.sin(alpha))
             - self.z_bs * thrust) / (self.inertia + ia),  # Eq. 5 + thrust torque
        ])
