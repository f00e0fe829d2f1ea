"""The compiled dynamics: Mars environment, canopy aerodynamics, wind, and the two models.

* ``multibody_rhs``: the planar 9-DOF parachute-backshell-payload multibody (Eqs. 6-8), three rigid
  bodies joined by massless spring risers, aerodynamics on the canopy, thrust on the backshell.
* ``rigid_rhs``: the 3-DOF rigid-body model of Sec. IV (Eqs. 4-5) with thrust (Eq. 22).
* ``integrate`` / ``integrate_batch``: fixed-step classical RK4 over n steps with thrust held
  constant (zero-order hold), for one vehicle or a batch of N vehicles in one call.

State and parameter layouts are in ``layout``.  Everything is float64 SI; no exceptions are raised
here: a non-finite state stops the integration and is reported through the return code.
"""

import math

import numba
import numpy as np

from chute_env.physics import layout as L
from chute_env.physics.jit import jit, jit_inline, jit_parallel

OK, NON_FINITE = 0, 1  # NON_FINITE: the state left the finite bounds below (a numerical failure)
# A state beyond these bounds has diverged (no descent reaches them): positions and angles
# [m, rad], velocities and rates [m/s, rad/s].  Catching it at the substep keeps the last state
# physical instead of letting it grow to 1e27 m before it overflows.
POSITION_BOUND = 1.0e6
RATE_BOUND = 1.0e4


@jit_inline
def density(p, z):
    """Eq. 9 (NASA Glenn Mars model): density [kg/m^3] at altitude z [m], times the dispersion."""
    pressure_kpa = p[L.P0] * math.exp(-p[L.P_DECAY] * z)
    if z > p[L.T_SWITCH]:
        temperature_c = p[L.T_UP0] + p[L.T_UP_SLOPE] * z
    else:
        temperature_c = p[L.T_LO0] + p[L.T_LO_SLOPE] * z
    return p[L.DENSITY_SCALE] * pressure_kpa / (p[L.GAS_R] * (temperature_c + 273.1))


@jit_inline
def gravity(p, z):
    """Eq. 11: vertical gravitational acceleration [m/s^2] (negative: z is up)."""
    r = p[L.R_MARS] + z
    return -p[L.GRAVITY_ON] * p[L.MU] / (r * r)


@jit_inline
def band_speed(speed, top, bottom, ramp, z):
    """``speed`` inside the altitude band [bottom, top] with linear ramps of ``ramp`` inside its
    edges, 0 outside it (the Sec. II-D gust; the vertical wind's band)."""
    if speed == 0.0 or not bottom <= z <= top:
        return 0.0
    edge = min(top - z, z - bottom)
    return speed * (min(edge / ramp, 1.0) if ramp > 0.0 else 1.0)


@jit_inline
def vertical_wind_speed(w, z):
    """Vertical wind [m/s] (positive up) at altitude z [m]: the updraft or downdraft band of
    ``chute_env.wind.VerticalWind``."""
    return band_speed(w[L.UPDRAFT_SPEED], w[L.UPDRAFT_TOP], w[L.UPDRAFT_BOTTOM],
                      w[L.UPDRAFT_RAMP], z)


@jit_inline
def wind_speed(w, table, z, t):
    """Horizontal wind [m/s] at altitude z [m] and time t [s].

    Altitude table (constant wind, shear profiles, frozen stochastic turbulence, linearly
    interpolated on a uniform grid) + the altitude-band gust of Sec. II-D (linear ramps inside the
    band) + the sinusoidal turbulence of Eq. 10.
    """
    x = (z - w[L.TABLE_Z0]) / w[L.TABLE_DZ]
    last = table.shape[0] - 1
    if not x > 0.0:  # also a NaN altitude: never index with it
        base = table[0]
    elif x >= last:
        base = table[last]
    else:
        i = int(x)
        frac = x - i
        base = table[i] + frac * (table[i + 1] - table[i])
    gust = band_speed(w[L.GUST_SPEED], w[L.GUST_TOP], w[L.GUST_BOTTOM], w[L.GUST_RAMP], z)
    if w[L.SINE_AMPLITUDE] != 0.0:
        gust += w[L.SINE_AMPLITUDE] * math.sin(w[L.SINE_OMEGA] * t + w[L.SINE_PHASE])
    return base + gust


@jit
def wind_speed_batch(w, tables, z, t, out):
    """wind_speed for N vehicles: row i of w and tables, altitude z[i], time t[i]."""
    for i in range(z.shape[0]):
        out[i] = wind_speed(w[i], tables[i], z[i], t[i])


@jit_inline
def canopy_force(p, aero, z, vy, vz, wind, wind_z, sin_t, cos_t):
    """Aerodynamic force and moment on the canopy (Sec. II-A, Eq. 6).

    (vy, vz): velocity of the point where the airspeed is taken; (wind, wind_z): the air's
    horizontal and vertical velocity there; (sin_t, cos_t): canopy axis.
    Drag along -V_air, lift perpendicular to it, M = q S D0 C_m.  Returns (F_y, F_z, M, rho).
    """
    rho = density(p, z)
    vay = vy - wind
    vaz = vz - wind_z
    speed = math.sqrt(vay * vay + vaz * vaz)
    if p[L.AERO_ON] == 0.0 or speed < 1e-9:
        return 0.0, 0.0, 0.0, rho
    cos_g = vay / speed
    sin_g = vaz / speed
    # alpha = theta - gamma, from the sines and cosines of both angles
    sin_a = sin_t * cos_g - cos_t * sin_g
    cos_a = cos_t * cos_g + sin_t * sin_g
    alpha = math.atan2(sin_a, cos_a)
    last = aero.shape[1] - 1
    x = (alpha + math.pi) * (last / (2.0 * math.pi))
    if not x > 0.0:  # also NaN: never index with it
        x = 0.0
    i = min(int(x), last - 1)
    frac = x - i
    cd = aero[L.CD_ROW, i] + frac * (aero[L.CD_ROW, i + 1] - aero[L.CD_ROW, i])
    cl = aero[L.CL_ROW, i] + frac * (aero[L.CL_ROW, i + 1] - aero[L.CL_ROW, i])
    cm = aero[L.CM_ROW, i] + frac * (aero[L.CM_ROW, i + 1] - aero[L.CM_ROW, i])
    qs = 0.5 * rho * speed * speed * p[L.SREF] * p[L.AERO_SCALE]
    drag = qs * cd
    lift = qs * cl
    fy = -drag * cos_g - lift * sin_g
    fz = -drag * sin_g + lift * cos_g
    return fy, fz, qs * p[L.D0] * cm, rho


@jit_inline
def riser_force(p, dy, dz, stiffness, length):
    """Eq. 8: spring force factor f, so that the force on the lower body is -f (dy, dz).

    (dy, dz) = lower hinge - upper hinge.  A zero-length riser is the vector spring F = k d (no
    direction singularity).  Tension-only risers carry no load when shorter than nominal.
    Returns (f, riser length).
    """
    rho = math.sqrt(dy * dy + dz * dz)
    if length == 0.0:
        return stiffness, rho
    if rho < 1e-12 or (p[L.TENSION_ONLY] != 0.0 and rho < length):
        return 0.0, rho
    return stiffness * (1.0 - length / rho), rho


@jit_inline
def multibody_rhs(s, p, aero, w, table, thrust, axial, t, out):
    """Eqs. 6-8: time derivative of the 18-element multibody state into ``out``.

    ``thrust`` [N]: on the backshell, perpendicular to its axis (Sec. IV-B); ``axial`` [N]: the
    component along its axis (down the chain) of a misaligned thruster, 0 for the ideal one.

    Returns the two riser lengths [m] (upper, lower), for the compression diagnostics.
    """
    y1, z1, th1, vy1, vz1, w1 = s[0], s[1], s[2], s[3], s[4], s[5]
    y2, z2, th2, vy2, vz2, w2 = s[6], s[7], s[8], s[9], s[10], s[11]
    y3, z3, th3 = s[12], s[13], s[14]
    c1, s1 = math.cos(th1), math.sin(th1)
    c2, s2 = math.cos(th2), math.sin(th2)
    c3, s3 = math.cos(th3), math.sin(th3)
    l1a, l2a, l2b, l3b = p[L.L1A], p[L.L2A], p[L.L2B], p[L.L3B]

    # Eq. 7: hinge offsets from each body's COM (down the chain along +axis)
    r1a_y, r1a_z = l1a * c1, l1a * s1
    r2a_y, r2a_z = -l2a * c2, -l2a * s2
    r2b_y, r2b_z = l2b * c2, l2b * s2
    r3b_y, r3b_z = -l3b * c3, -l3b * s3
    # Eq. 8: riser a (canopy-backshell) and b (backshell-payload)
    da_y, da_z = (y2 + r2a_y) - (y1 + r1a_y), (z2 + r2a_z) - (z1 + r1a_z)
    fa, rho_a = riser_force(p, da_y, da_z, p[L.K_A], p[L.LEN_A])
    db_y, db_z = (y3 + r3b_y) - (y2 + r2b_y), (z3 + r3b_z) - (z2 + r2b_z)
    fb, rho_b = riser_force(p, db_y, db_z, p[L.K_B], p[L.LEN_B])
    fa_y, fa_z = -fa * da_y, -fa * da_z  # riser a on the backshell (minus on the canopy)
    fb_y, fb_z = -fb * db_y, -fb * db_z  # riser b on the payload (minus on the backshell)

    # Canopy aerodynamics at the force point z_COP above the canopy COM (NOTES: Eq. 6 with the
    # airspeed at that point, including omega x r, is the stable reading).
    rc_y, rc_z = -p[L.Z_COP] * c1, -p[L.Z_COP] * s1
    vp_y, vp_z = vy1, vz1
    if p[L.AIRSPEED_AT_POINT] != 0.0:
        vp_y, vp_z = vy1 - w1 * rc_z, vz1 + w1 * rc_y
    wind = wind_speed(w, table, z1 + rc_z, t)
    fy, fz, moment, rho = canopy_force(p, aero, z1 + rc_z, vp_y, vp_z, wind,
                                       vertical_wind_speed(w, z1 + rc_z), s1, c1)
    added_mass = p[L.AERO_ON] * p[L.ADDED_VOLUME] * rho  # Eq. 1
    added_inertia = added_mass * p[L.ADDED_RADIUS2]  # Eq. 3 about the canopy COM

    m1, m2, m3 = p[L.M1], p[L.M2], p[L.M3]
    out[0], out[1], out[2] = vy1, vz1, w1
    out[3] = (fy - fa_y) / (m1 + added_mass)
    out[4] = (m1 * gravity(p, z1) + fz - fa_z) / (m1 + added_mass)
    out[5] = (rc_y * fz - rc_z * fy + moment - (r1a_y * fa_z - r1a_z * fa_y)) / (
        p[L.I1] + added_inertia)
    # Backshell: both risers and the lateral thrust, perpendicular to its axis (Sec. IV-B)
    out[6], out[7], out[8] = vy2, vz2, w2
    out[9] = (fa_y - fb_y - thrust * s2 + axial * c2) / m2
    out[10] = (m2 * gravity(p, z2) + fa_z - fb_z + thrust * c2 + axial * s2) / m2
    out[11] = ((r2a_y * fa_z - r2a_z * fa_y) - (r2b_y * fb_z - r2b_z * fb_y)) / p[L.I2]
    out[12], out[13], out[14] = s[15], s[16], s[17]
    out[15] = fb_y / m3
    out[16] = (m3 * gravity(p, z3) + fb_z) / m3
    out[17] = (r3b_y * fb_z - r3b_z * fb_y) / p[L.I3]
    return rho_a, rho_b


@jit_inline
def rigid_rhs(s, p, aero, w, table, thrust, axial, t, out):
    """Eqs. 4-5 with thrust (Eq. 22): the 6-element rigid-body state derivative into ``out``.

    Aerodynamics at the canopy (arm z_pc above the COM, airspeed including omega x r); gravity on
    the gravitational mass only, added mass as inertia only (NOTES, Eq. 4); thrust at the backshell
    (arm z_bs).  Returns (0, 0) to match the multibody's diagnostics.
    """
    th, vy, vz, om = s[2], s[3], s[4], s[5]
    c, sn = math.cos(th), math.sin(th)
    arm_pc, arm_bs = p[L.RB_ARM_PC], p[L.RB_ARM_BS]
    rc_y, rc_z = -arm_pc * c, -arm_pc * sn
    vp_y, vp_z = vy - om * rc_z, vz + om * rc_y
    z_chute = s[1] + rc_z
    wind = wind_speed(w, table, z_chute, t)
    fy, fz, moment, rho = canopy_force(p, aero, z_chute, vp_y, vp_z, wind,
                                       vertical_wind_speed(w, z_chute), sn, c)
    added_mass = p[L.AERO_ON] * p[L.ADDED_VOLUME] * rho  # Eq. 1
    added_inertia = added_mass * (p[L.ADDED_RADIUS2] + arm_pc * arm_pc)  # Eq. 3
    tb_y, tb_z = -arm_bs * c, -arm_bs * sn
    thrust_y, thrust_z = -thrust * sn + axial * c, thrust * c + axial * sn
    mass = p[L.RB_MASS] + added_mass
    out[0], out[1], out[2] = vy, vz, om
    out[3] = (fy + thrust_y) / mass
    out[4] = (p[L.RB_MASS] * gravity(p, s[1]) + fz + thrust_z) / mass
    out[5] = (rc_y * fz - rc_z * fy + moment + tb_y * thrust_z - tb_z * thrust_y) / (
        p[L.RB_INERTIA] + added_inertia)
    return 0.0, 0.0


MULTIBODY, RIGID = 0, 1


@jit_inline
def _rhs(model, s, p, aero, w, table, thrust, axial, t, out):
    if model == RIGID:
        return rigid_rhs(s, p, aero, w, table, thrust, axial, t, out)
    return multibody_rhs(s, p, aero, w, table, thrust, axial, t, out)


@jit_inline
def rhs(model, s, p, aero, w, table, thrust, t, out):
    """The state derivative with the ideal thruster (lateral ``thrust`` [N] only)."""
    return _rhs(model, s, p, aero, w, table, thrust, 0.0, t, out)


@jit_inline
def _rk4_step(model, state, p, aero, w, table, thrust, axial, t, dt, compression, k1, k2, k3,
              k4, tmp):
    """One classical RK4 step of ``state`` in place (unless it leaves the bounds: returns
    False, state untouched); thrust held over the step."""
    n = state.shape[0]
    half = 0.5 * dt
    rho_a, rho_b = _rhs(model, state, p, aero, w, table, thrust, axial, t, k1)
    if model == MULTIBODY:
        compression[0] = max(compression[0], p[L.LEN_A] - rho_a)
        compression[1] = max(compression[1], p[L.LEN_B] - rho_b)
    for j in range(n):
        tmp[j] = state[j] + half * k1[j]
    _rhs(model, tmp, p, aero, w, table, thrust, axial, t + half, k2)
    for j in range(n):
        tmp[j] = state[j] + half * k2[j]
    _rhs(model, tmp, p, aero, w, table, thrust, axial, t + half, k3)
    for j in range(n):
        tmp[j] = state[j] + dt * k3[j]
    _rhs(model, tmp, p, aero, w, table, thrust, axial, t + dt, k4)
    finite = True
    for j in range(n):
        tmp[j] = state[j] + dt / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        bound = RATE_BOUND if j % L.BODY >= L.VY else POSITION_BOUND
        finite = finite and abs(tmp[j]) < bound  # False for NaN too
    if finite:
        state[:] = tmp
    return finite


@jit_inline
def _as_tuples(p, w):
    """The parameter and wind vectors as tuples, read once per integration: the compiler may
    then keep them in registers across the stores to the state (it must assume an array store
    can change another array), 1.2 x faster than indexing the arrays in every RK4 stage."""
    return _params(p), _wind(w)


@jit_inline
def _params(p):
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11],
            p[12], p[13], p[14], p[15], p[16], p[17], p[18], p[19], p[20], p[21], p[22],
            p[23], p[24], p[25], p[26], p[27], p[28], p[29], p[30], p[31], p[32], p[33],
            p[34], p[35], p[36], p[37], p[38])


@jit_inline
def _wind(w):
    return (w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10], w[11], w[12])


assert L.N_PARAMS == 39 and L.N_WIND == 13, "_params and _wind list every entry"


@jit
def integrate(model, state, p, aero, w, table, thrust, t0, dt, n_steps, compression):
    """Classical RK4: advance ``state`` in place by n_steps * dt [s], thrust [N] held constant.

    ``model`` is MULTIBODY (18 states) or RIGID (6).  ``compression`` (2,) accumulates the largest
    riser shortening below nominal length [m] seen at the step starts.  Returns OK or NON_FINITE
    when a substep leaves the bounds (NaN, inf, POSITION_BOUND, RATE_BOUND); the state is then
    left at the last step within them.
    """
    n = state.shape[0]
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    pt, wt = _as_tuples(p, w)
    for step in range(n_steps):
        if not _rk4_step(model, state, pt, aero, wt, table, thrust, 0.0, t0 + step * dt, dt,
                         compression, k1, k2, k3, k4, tmp):
            return NON_FINITE
    return OK


@jit
def integrate_profile(model, state, p, aero, w, table, lateral, axial, t0, dt, compression):
    """:func:`integrate` over ``lateral.shape[0]`` steps with thrust held per step: lateral[k]
    and axial[k] [N] over step k (a pulsed thruster's history at the physics step)."""
    n = state.shape[0]
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    pt, wt = _as_tuples(p, w)
    for step in range(lateral.shape[0]):
        if not _rk4_step(model, state, pt, aero, wt, table, lateral[step], axial[step],
                         t0 + step * dt, dt, compression, k1, k2, k3, k4, tmp):
            return NON_FINITE
    return OK


@jit_parallel
def integrate_batch(model, states, p, aero, w, tables, thrust, t0, dt, n_steps, compression,
                    status):
    """N vehicles in one call: row i of every array is vehicle i (``aero`` is shared).  The
    vehicles are independent, so they are spread over numba's threads."""
    for i in numba.prange(states.shape[0]):
        status[i] = integrate(model, states[i], p[i], aero, w[i], tables[i], thrust[i], t0[i],
                              dt, n_steps, compression[i])
