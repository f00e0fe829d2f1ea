"""Verification of the physics core (issue 2, "Verification").

The compiled kernel is checked against hand-computed formulas (Eqs. 1, 2, 9, 11), against an
independent plain-Python implementation of Eqs. 4-8 (``tests/reference_model.py``) integrated with
scipy's DOP853 at rtol 1e-10, against conservation laws, against a Lagrange double pendulum (the
paper's own multibody verification, Sec. III) and against the analytic terminal velocity.  The
paper's Table 3 is in ``test_paper_table3.py``.

Every test is NUMBA_DISABLE_JIT-compatible (the few that need 10^5+ steps skip themselves);
``test_suite_passes_without_jit`` reruns this file and Table 3 in a subprocess with the JIT off.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np
import pytest
from reference_model import (
    ReferenceMultibody,
    ReferenceRigid,
    double_pendulum_rhs,
    gust_wind,
    mars_density,
    mars_gravity,
)
from scipy.integrate import solve_ivp

from chute_env import aerodynamics
from chute_env.params import Vehicle, pack
from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.simulator import (
    STABILITY_MARGIN,
    Simulator,
    initial_state,
    rigid_initial_state,
    stable_step_limit_s,
)
from chute_env.wind import Gust, WindField

ROOT = Path(__file__).resolve().parents[1]
JIT_DISABLED = bool(numba.config.DISABLE_JIT)

# --- named tolerances --------------------------------------------------------------------------
FORMULA_RTOL = 1e-12  # kernel vs hand-written formula literals (same arithmetic, roundoff only)
RHS_RTOL = 1e-10  # kernel derivative vs the reference's, relative to (1 + |reference|)
FIT_ATOL = 1e-9  # least-squares fit of the table vs the Sec. IV coefficients
POSITION_TOL_M = 1e-3  # compiled RK4 vs DOP853 over a whole descent: 1 mm ...
ATTITUDE_TOL_DEG = 0.01  # ... and 0.01 deg
DOP853_RTOL = 1e-10
DOP853_ATOL = 1e-9
ENERGY_DRIFT_TOL = 1e-6  # relative, 60 s, conservative chain
MOMENTUM_ATOL = 1e-8  # kg m/s (|p| ~ 500 kg m/s)
ANGULAR_MOMENTUM_RTOL = 1e-9
STATIC_STRETCH_ATOL_M = 1e-9  # equilibrium kept for 10 s (static stretch ~ 5-6 mm)
MEAN_STRETCH_RTOL = 0.01  # time-mean of an undamped riser oscillation vs the static stretch
PENDULUM_TOL_DEG = 0.1  # multibody vs Lagrange double pendulum over 10 s
TERMINAL_CONST_RHO_RTOL = 5e-4  # steady descent in a constant-density atmosphere
TERMINAL_QUASI_STEADY_RTOL = 5e-3  # real atmosphere at 1500 m vs quasi-steady analytic speed

GUST = WindField(gust=Gust())  # +20 m/s between 3900 and 4000 m, 10 m ramps (Sec. II-D)


# --- helpers -----------------------------------------------------------------------------------

def make_sim(vehicle: Vehicle, wind: WindField | None = None, **kwargs) -> Simulator:
    sim = Simulator(vehicle, **kwargs)
    sim.set_wind(wind or WindField(), None, 0.0, 10000.0)
    return sim


def kernel_descent(sim: Simulator, state0: np.ndarray, chunk_steps: int, thrust_of_chunk,
                   stop, max_chunks: int = 100000):
    """Run the compiled RK4 in chunks, thrust constant per chunk; returns (times, states, thrusts).
    ``stop(state)`` ends the run at a chunk boundary."""
    sim.reset(state0)
    times, states, thrusts = [0.0], [sim.state.copy()], []
    for k in range(max_chunks):
        thrust = thrust_of_chunk(k)
        assert sim.advance(thrust, chunk_steps) == kernel.OK
        times.append(sim.t_s)
        states.append(sim.state.copy())
        thrusts.append(thrust)
        if stop(sim.state):
            break
    return np.array(times), np.array(states), thrusts


def reference_descent(ref, times, state0, thrusts, rtol=DOP853_RTOL, atol=DOP853_ATOL):
    """DOP853 on the reference equations, restarted at every chunk boundary (piecewise thrust)."""
    out = [np.array(state0, dtype=float)]
    x = out[0]
    for k, thrust in enumerate(thrusts):
        sol = solve_ivp(lambda t, s, f=thrust: ref.rhs(t, s, f), (times[k], times[k + 1]), x,
                        method="DOP853", rtol=rtol, atol=atol)
        assert sol.success, sol.message
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def trajectory_errors(kern: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(max position error [m], max attitude error [deg]) over all bodies and samples."""
    positions = [0, 1, 6, 7, 12, 13]
    angles = [2, 8, 14]
    pos_err = float(np.max(np.abs(kern[:, positions] - ref[:, positions])))
    ang_err = float(np.degrees(np.max(np.abs(kern[:, angles] - ref[:, angles]))))
    return pos_err, ang_err


def payload_below(altitude_m: float):
    return lambda s: s[2 * L.BODY + L.Z] < altitude_m


def anchor_canopy(params: np.ndarray, added_volume_m3: float = 1e12) -> None:
    """Turn the canopy into a fixed anchor: zero reference area (no aerodynamic force or moment),
    enormous added air mass.  Added mass is inertia only (NOTES, Eq. 4): gravity acts on m1 alone,
    so the canopy's acceleration (m1 g - riser force) / (m1 + m_a) is ~1e-7 m/s^2 and its added
    inertia 0.4 m_a R^2 ~ 1e11 kg m^2 stops it rotating.  The chain below then hangs in gravity
    from a fixed hinge."""
    assert params[L.AERO_ON] == 1.0
    params[L.SREF] = 0.0
    params[L.ADDED_VOLUME] = added_volume_m3


def riser_lengths(ref: ReferenceMultibody, s) -> tuple[float, float]:
    rho_a, _, _, rho_b, _, _ = ref.risers(s)
    return rho_a, rho_b


# --- 1. environment, added mass, aerodynamic table ----------------------------------------------

@pytest.mark.parametrize("h, expected", [
    # Eq. 9 written out by hand: rho = 0.699 exp(-0.00009 h) / (0.1921 (T + 273.1))
    (0.0, 0.699 / (0.1921 * (-31.0 + 273.1))),
    (1000.0, 0.699 * math.exp(-0.09) / (0.1921 * (-31.0 - 0.998 + 273.1))),
    (6000.0, 0.699 * math.exp(-0.54) / (0.1921 * (-31.0 - 5.988 + 273.1))),
    (6999.0, 0.699 * math.exp(-0.62991) / (0.1921 * (-31.0 - 6.985002 + 273.1))),
    (7001.0, 0.699 * math.exp(-0.63009) / (0.1921 * (-23.4 - 15.54222 + 273.1))),
    (8600.0, 0.699 * math.exp(-0.774) / (0.1921 * (-23.4 - 19.092 + 273.1))),
])
def test_density_eq9(h, expected):
    params = pack(Vehicle())
    assert kernel.density(params, h) == pytest.approx(expected, rel=FORMULA_RTOL)
    assert mars_density(Vehicle().atmosphere, h) == pytest.approx(expected, rel=FORMULA_RTOL)


def test_density_values_and_dispersion():
    params = pack(Vehicle())
    # orders of magnitude of the Mars surface density (about 0.015 kg/m^3)
    assert kernel.density(params, 0.0) == pytest.approx(0.015030, rel=1e-4)
    assert kernel.density(params, 1000.0) == pytest.approx(0.013793, rel=1e-4)
    scaled = pack(Vehicle(), density_scale=1.1)
    assert kernel.density(scaled, 1000.0) == pytest.approx(1.1 * kernel.density(params, 1000.0),
                                                           rel=FORMULA_RTOL)


@pytest.mark.parametrize("h", [0.0, 1000.0, 6000.0, 8600.0])
def test_gravity_eq11(h):
    expected = -4.282837e13 / (3389.5e3 + h) ** 2
    assert kernel.gravity(pack(Vehicle()), h) == pytest.approx(expected, rel=FORMULA_RTOL)
    assert kernel.gravity(pack(Vehicle(gravity=False)), h) == 0.0
    if h == 0.0:
        assert expected == pytest.approx(-3.7278, abs=1e-4)


def test_added_mass_eq1_at_1000m():
    """Eqs. 1-2 at 1000 m: m_a = (2/3) pi (D0/2)^3 rho k_a with p = 0.2 -> about 5.64 kg; the
    kernel's canopy translational inertia is m1 + m_a (read off the canopy's acceleration under
    gravity alone, at rest with unstretched risers)."""
    rho = 0.699 * math.exp(-0.09) / (0.1921 * (-31.0 - 0.998 + 273.1))
    k_a = 1.068 * (1.0 - 1.465 * 0.2 - 0.25975 * 0.2**2 + 1.2626 * 0.2**3)
    m_a = 2.0 / 3.0 * math.pi * (12.74 / 2.0) ** 3 * rho * k_a
    assert m_a == pytest.approx(5.64, abs=0.005)
    assert Vehicle().parachute.added_mass_kg(rho) == pytest.approx(m_a, rel=FORMULA_RTOL)

    vehicle = replace(Vehicle(), force_point_m=0.0)  # density taken exactly at the canopy COM
    sim = Simulator(vehicle)
    state = initial_state(vehicle, canopy_altitude_m=1000.0, descent_speed_m_s=0.0)
    accel = sim.derivative(state)[L.VZ]
    m1 = vehicle.parachute.mass_kg
    g = -4.282837e13 / (3389.5e3 + 1000.0) ** 2
    assert accel == pytest.approx(m1 * g / (m1 + m_a), rel=1e-12)
    # (the added inertia I_a = 0.4 m_a R^2 is checked by test_kernel_rhs_matches_reference)


def test_aero_table_linear_fit_is_sec4():
    fit = aerodynamics.linear_fit()
    assert fit["cd0"] == pytest.approx(0.3449, abs=FIT_ATOL)
    assert fit["kcl_1_rad"] == pytest.approx(0.4414, abs=FIT_ATOL)
    assert fit["kcm_1_rad"] == pytest.approx(-0.7212, abs=FIT_ATOL)


def test_aero_table_exactly_linear_within_20deg():
    grid = np.linspace(-math.pi, math.pi, aerodynamics.TABLE_POINTS)
    table = aerodynamics.coefficient_table()
    inside = np.abs(grid) <= math.radians(20.0) + 1e-12
    a = grid[inside]
    np.testing.assert_allclose(table[L.CD_ROW, inside], 0.3449, atol=1e-12)
    np.testing.assert_allclose(table[L.CL_ROW, inside], 0.4414 * a, atol=1e-12)
    np.testing.assert_allclose(table[L.CM_ROW, inside], -0.7212 * a, atol=1e-12)


def test_aero_table_continuous_and_bounded_beyond_20deg():
    alpha = np.linspace(-math.pi, math.pi, 20001)
    cd, cl, cm = aerodynamics.coefficients(alpha)
    step = alpha[1] - alpha[0]
    # continuous: neighbouring values differ by at most (bounded slope) x step
    for row in (cd, cl, cm):
        assert np.max(np.abs(np.diff(row))) < 2.0 * step
        assert np.all(np.isfinite(row))
    assert np.all((cd > 0.3) & (cd <= 0.65))
    assert np.max(np.abs(cl)) <= 0.25 and np.max(np.abs(cm)) <= 0.5
    # symmetry: C_D even, C_L and C_m odd; the moment is restoring (opposite in sign to alpha)
    np.testing.assert_allclose(cd, cd[::-1], atol=1e-12)
    np.testing.assert_allclose(cl, -cl[::-1], atol=1e-12)
    assert np.all(cm[(alpha > 1e-9) & (alpha < math.pi - 1e-9)] < 0.0)
    # continuity across the 20 deg data limit and across +-180 deg (wrap)
    for a20 in (math.radians(20.0), -math.radians(20.0)):
        lo, hi = aerodynamics.coefficients(np.array([a20 - 1e-7, a20 + 1e-7])).T
        np.testing.assert_allclose(lo, hi, atol=1e-6)
    np.testing.assert_allclose(aerodynamics.coefficients(math.pi - 1e-9),
                               aerodynamics.coefficients(-math.pi + 1e-9), atol=1e-6)


# --- 2. kernel vs the independent reference -----------------------------------------------------

@pytest.mark.parametrize("vehicle", [Vehicle(), Vehicle().with_risers(0.0, 5.0)],
                         ids=["table6", "table5"])
def test_kernel_rhs_matches_reference(vehicle):
    """Pointwise: the compiled multibody derivative equals Eqs. 6-8 of the reference at perturbed
    states inside and around the gust band, with thrust (|alpha| < 20 deg)."""
    sim = make_sim(vehicle, GUST)
    ref = ReferenceMultibody(vehicle, wind=lambda z, t: gust_wind(z))
    rng = np.random.default_rng(2)
    base = initial_state(vehicle, canopy_altitude_m=3950.0 - vehicle.cop_distance_m)
    scale = np.array([0.5, 0.02, 0.05, 2.0, 2.0, 0.05] * 3)
    for _ in range(20):
        s = base + rng.normal(size=18) * scale
        s[[1, 7, 13]] += rng.uniform(-70.0, 70.0)  # across the gust edges
        thrust = rng.uniform(-500.0, 500.0)
        t = rng.uniform(0.0, 60.0)
        got, want = sim.derivative(s, thrust, t), ref.rhs(t, s, thrust)
        np.testing.assert_array_less(np.abs(got - want), RHS_RTOL * (1.0 + np.abs(want)))


def test_kernel_rigid_rhs_matches_reference():
    sim = Simulator(model="rigid")
    sim.set_wind(GUST, None, 0.0, 10000.0)
    ref = ReferenceRigid(Vehicle(), wind=lambda z, t: gust_wind(z))
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = rigid_initial_state(rng.uniform(3800.0, 4100.0), rng.uniform(60.0, 200.0),
                                rng.uniform(-96.0, -84.0), rng.uniform(-96.0, -84.0))
        s[L.OMEGA] = rng.uniform(-0.02, 0.02)
        thrust = rng.uniform(-500.0, 500.0)
        got, want = sim.derivative(s, thrust, 0.0), ref.rhs(0.0, s, thrust)
        np.testing.assert_array_less(np.abs(got - want), RHS_RTOL * (1.0 + np.abs(want)))


def _descent_vs_dop853(vehicle, wind_field, ref_wind, thrust_of_chunk, chunk_s=0.5,
                       stop_altitude_m=1000.0, max_chunks=100000, beyond_data="raise",
                       dt_s=None):
    sim = make_sim(vehicle, wind_field, dt_s=dt_s)
    chunk = max(1, round(chunk_s / sim.dt_s))
    state0 = initial_state(vehicle)
    times, kern, thrusts = kernel_descent(sim, state0, chunk, thrust_of_chunk,
                                          payload_below(stop_altitude_m), max_chunks)
    ref = ReferenceMultibody(vehicle, wind=ref_wind, beyond_data=beyond_data)
    reference = reference_descent(ref, times, state0, thrusts)
    pos_err, ang_err = trajectory_errors(kern, reference)
    print(f"dt={sim.dt_s * 1e3:.3f} ms ({sim.dt_s / sim.step_limit_s:.2f} x limit), "
          f"t_end={times[-1]:.1f} s, max |alpha|={math.degrees(ref.max_alpha):.2f} deg, "
          f"position error {pos_err * 1e3:.4f} mm, attitude error {ang_err:.2e} deg")
    return times, kern, reference, pos_err, ang_err


def test_gust_descent_matches_dop853():
    """Table 6 vehicle, 20 m/s gust, 6000 m until the payload reaches 1000 m, at the Simulator's
    default step (0.25 x the stability limit, 5.77 ms; the env's default, 5.56 ms, is smaller)."""
    vehicle = Vehicle()
    times, kern, reference, pos_err, ang_err = _descent_vs_dop853(
        vehicle, GUST, lambda z, t: gust_wind(z), lambda k: 0.0)
    assert times[-1] > 55.0
    # the gust did something: the bodies swing by tens of degrees and drift laterally
    assert np.degrees(np.max(np.abs(reference[:, 8] + math.pi / 2))) > 10.0
    assert np.max(np.abs(reference[:, 0])) > 5.0
    assert pos_err < POSITION_TOL_M
    assert ang_err < ATTITUDE_TOL_DEG


def test_default_steps_are_within_the_verified_accuracy():
    """The descents below use the Simulator's default step; the env's default must not be larger
    (0.35 x the limit, 8.07 ms, gave 1.29 mm: the accuracy fraction is what these tests pin)."""
    from chute_env.envs.mars_parachute import MarsParachuteEnv

    vehicle = Vehicle()
    assert Simulator(vehicle).dt_s == pytest.approx(0.25 * stable_step_limit_s(vehicle))
    assert MarsParachuteEnv().physics_dt_s <= Simulator(vehicle).dt_s


def test_constant_thrust_descent_matches_dop853():
    """Table 6 vehicle, constant 400 N lateral thrust on the backshell, default step."""
    vehicle = Vehicle()
    times, kern, reference, pos_err, ang_err = _descent_vs_dop853(
        vehicle, WindField(), None, lambda k: 400.0)
    assert np.max(reference[:, 6]) > 500.0  # drifted ~1 km toward +y (thrust sign, NOTES)
    assert pos_err < POSITION_TOL_M
    assert ang_err < ATTITUDE_TOL_DEG


def test_piecewise_thrust_descent_matches_dop853():
    """Table 6 vehicle, default step, thrust switching every ~1 s (two 0.5 s chunks) between
    seeded values in [-500, 500] N, plus the gust.  DOP853 is restarted at every switch."""
    vehicle = Vehicle()
    levels = np.random.default_rng(7).uniform(-500.0, 500.0, size=200)
    times, kern, reference, pos_err, ang_err = _descent_vs_dop853(
        vehicle, GUST, lambda z, t: gust_wind(z), lambda k: float(levels[k // 2]))
    assert len(set(levels[: len(times) // 2])) > 20
    assert pos_err < POSITION_TOL_M
    assert ang_err < ATTITUDE_TOL_DEG


def test_table5_gust_descent_matches_dop853():
    """Table 5 vehicle (0 m upper riser: stiff transverse mode near 80 Hz) at its DEFAULT step,
    through the gust, the whole descent (6000 m until the payload reaches 1000 m).  The canopy's
    angle of attack peaks above 20 deg here, beyond the linear data: the reference then
    interpolates the aerodynamics module's table (the data-free continuation) itself."""
    vehicle = Vehicle().with_risers(0.0, 5.0)
    times, kern, reference, pos_err, ang_err = _descent_vs_dop853(
        vehicle, GUST, lambda z, t: gust_wind(z), lambda k: 0.0, beyond_data="table")
    assert np.degrees(np.max(np.abs(reference[:, 8] + math.pi / 2))) > 10.0
    assert pos_err < POSITION_TOL_M
    assert ang_err < ATTITUDE_TOL_DEG


# --- 3. conservation laws and static equilibrium ------------------------------------------------

def _excited_chain(vehicle: Vehicle) -> np.ndarray:
    s = initial_state(vehicle, 6000.0, 0.0)
    s[L.BODY + L.Z] -= 0.01  # upper riser stretched by 1 cm
    s[2 * L.BODY + L.Z] -= 0.03  # lower by 2 cm
    s[3:6] = [1.0, -2.0, 0.05]
    s[9:12] = [-0.5, 1.0, -0.3]
    s[15:18] = [0.2, 0.5, 0.02]
    return s


@pytest.mark.skipif(JIT_DISABLED, reason="3e5-1.2e6 RK4 steps: JIT only")
@pytest.mark.parametrize("vehicle, dt", [
    (Vehicle(aerodynamics=False, gravity=False), 2e-4),
    (Vehicle(aerodynamics=False, gravity=False).with_risers(0.0, 5.0), 5e-5),
], ids=["table6", "table5"])
def test_conservative_chain_invariants(vehicle, dt):
    """Aerodynamics and gravity off, risers stretched, bodies spinning and translating: energy
    (kinetic + riser strain) drifts < 1e-6 over 60 s (dt = 0.2 ms; 0.05 ms with the stiff 0 m
    riser); linear and angular momentum (about the origin) are kept to roundoff."""
    sim = make_sim(vehicle, dt_s=dt)
    ref = ReferenceMultibody(vehicle)
    s0 = _excited_chain(vehicle)
    sim.reset(s0)
    e0, p0, h0 = ref.energy(s0), ref.momentum(s0), ref.angular_momentum(s0)
    drift = 0.0
    for _ in range(60):
        assert sim.advance(0.0, round(1.0 / dt)) == kernel.OK
        drift = max(drift, abs(ref.energy(sim.state) - e0) / e0)
        np.testing.assert_allclose(ref.momentum(sim.state), p0, rtol=0, atol=MOMENTUM_ATOL)
        assert ref.angular_momentum(sim.state) == pytest.approx(h0, rel=ANGULAR_MOMENTUM_RTOL)
    print(f"energy {e0:.3f} J, max relative drift {drift:.2e} over 60 s")
    assert sim.t_s == pytest.approx(60.0)
    assert drift < ENERGY_DRIFT_TOL


@pytest.mark.skipif(JIT_DISABLED, reason="JIT only")
def test_energy_drift_is_rk4_dissipation():
    """The energy lost by the integrator is RK4's dissipation of the undamped riser modes: it
    falls as dt^5 (halving dt divides it by ~32).  At the Simulator's default step
    (ACCURACY_FRACTION x the limit) the excited 19 Hz axial mode is numerically damped hard
    (~40-46 % of this chain's energy in 20 s): printed and reported, not asserted."""
    vehicle = Vehicle(aerodynamics=False, gravity=False)
    ref = ReferenceMultibody(vehicle)
    s0 = _excited_chain(vehicle)
    e0 = ref.energy(s0)
    drifts = {}
    default_dt = Simulator(vehicle).dt_s
    for dt in (8e-4, 4e-4, default_dt):
        sim = make_sim(vehicle, dt_s=dt)
        sim.reset(s0)
        assert sim.advance(0.0, round(20.0 / dt)) == kernel.OK
        drifts[dt] = (e0 - ref.energy(sim.state)) / e0
    print({f"{dt * 1e3:.3f} ms": f"{d:.2e}" for dt, d in drifts.items()})
    assert drifts[8e-4] > 0 and drifts[4e-4] > 0  # dissipative, not energy-creating
    assert 24.0 < drifts[8e-4] / drifts[4e-4] < 40.0


def _static_state(vehicle: Vehicle, z1: float = 6000.0) -> np.ndarray:
    """Hanging chain with each riser stretched by the weight below it (g at each body's COM)."""
    atm, r = vehicle.atmosphere, vehicle.risers
    pc, bs, pl = vehicle.parachute, vehicle.backshell, vehicle.payload
    l1a = pc.suspension_length_m * math.cos(math.radians(pc.suspension_half_cone_deg))
    s = np.zeros(18)
    s[[2, 8, 14]] = -math.pi / 2
    s[1] = z1
    # fixed point: each weight with g at the body's own (stretched) altitude
    z2 = z1 - l1a - r.upper_length_m - bs.upper_hinge_m
    z3 = z2 - bs.lower_hinge_m - r.lower_length_m - pl.hinge_m
    for _ in range(3):
        w3 = -pl.mass_kg * mars_gravity(atm, z3)
        w2 = -bs.mass_kg * mars_gravity(atm, z2)
        z2 = z1 - l1a - (r.upper_length_m + (w2 + w3) / r.stiffness_n_m) - bs.upper_hinge_m
        z3 = z2 - bs.lower_hinge_m - (r.lower_length_m + w3 / r.stiffness_n_m) - pl.hinge_m
    s[7], s[13] = z2, z3
    return s


@pytest.mark.parametrize("vehicle", [Vehicle(), Vehicle().with_risers(0.0, 5.0)],
                         ids=["table6", "table5"])
def test_static_riser_stretch_is_kept(vehicle):
    """Gravity on, the canopy made a fixed anchor (see anchor_canopy), the chain started at the
    static equilibrium (lower stretch m3 g / k, upper (m2 + m3) g / k): it stays there."""
    sim = make_sim(vehicle)
    anchor_canopy(sim.params)
    ref = ReferenceMultibody(vehicle)
    s0 = _static_state(vehicle)
    g = 4.282837e13 / (3389.5e3 + 5975.0) ** 2
    k = vehicle.risers.stiffness_n_m
    lower, upper = 287.8 * g / k, (59.8 + 287.8) * g / k
    assert lower == pytest.approx(5.35e-3, abs=1e-5) and upper == pytest.approx(6.46e-3, abs=1e-5)
    rho_a, rho_b = riser_lengths(ref, s0)
    assert rho_a - vehicle.risers.upper_length_m == pytest.approx(upper, rel=1e-4)
    assert rho_b - vehicle.risers.lower_length_m == pytest.approx(lower, rel=1e-4)
    sim.reset(s0)
    assert sim.advance(0.0, round(10.0 / sim.dt_s)) == kernel.OK
    rho_a1, rho_b1 = riser_lengths(ref, sim.state)
    assert abs(rho_a1 - rho_a) < STATIC_STRETCH_ATOL_M
    assert abs(rho_b1 - rho_b) < STATIC_STRETCH_ATOL_M
    assert np.max(np.abs(sim.state[[2, 8, 14]] + math.pi / 2)) < 1e-9


def test_mean_riser_stretch_is_static():
    """Same anchored chain, started with unstretched risers: it oscillates (no damping in the
    model) about the static stretch, so the time-mean stretch over 10 s equals m3 g / k and
    (m2 + m3) g / k."""
    vehicle = Vehicle()
    sim = make_sim(vehicle)
    anchor_canopy(sim.params)
    ref = ReferenceMultibody(vehicle)
    sim.reset(initial_state(vehicle, 6000.0, 0.0))
    stretches = []
    for _ in range(round(10.0 / sim.dt_s)):
        sim.advance(0.0, 1)
        rho_a, rho_b = riser_lengths(ref, sim.state)
        stretches.append((rho_a - vehicle.risers.upper_length_m,
                          rho_b - vehicle.risers.lower_length_m))
    mean_upper, mean_lower = np.mean(stretches, axis=0)
    amplitude = np.ptp(np.array(stretches)[:, 1])
    static = _static_state(vehicle)
    rho_a, rho_b = riser_lengths(ref, static)
    print(f"mean stretch upper {mean_upper * 1e3:.4f} mm (static "
          f"{(rho_a - 5) * 1e3:.4f}), lower {mean_lower * 1e3:.4f} mm (static "
          f"{(rho_b - 5) * 1e3:.4f}), lower peak-to-peak {amplitude * 1e3:.3f} mm")
    assert amplitude > 1e-3  # it does oscillate
    assert mean_upper == pytest.approx(rho_a - 5.0, rel=MEAN_STRETCH_RTOL)
    assert mean_lower == pytest.approx(rho_b - 5.0, rel=MEAN_STRETCH_RTOL)


# --- 4. double pendulum vs Lagrange (Sec. III) --------------------------------------------------

def _pendulum_errors(stiffness_n_m: float, duration_s: float = 10.0):
    """Multibody: canopy anchored (anchor_canopy), both risers of zero length (vector springs,
    pins in the stiff limit) of stiffness k.  Backshell and payload then form a physical double
    pendulum about the canopy hinge h1a.  Lagrange: reference_model.double_pendulum_rhs with the
    same masses, inertias and hinge distances, g at the pivot altitude, DOP853 rtol 1e-12."""
    base = Vehicle().with_risers(0.0, 0.0)
    vehicle = replace(base, risers=replace(base.risers, stiffness_n_m=stiffness_n_m))
    sim = make_sim(vehicle)
    anchor_canopy(sim.params)
    bs, pl = vehicle.backshell, vehicle.payload
    l1a = sim.params[L.L1A]
    z1 = 6000.0
    pivot = np.array([0.0, z1 - l1a])
    th2, th3 = math.radians(-90.0 + 25.0), math.radians(-90.0 - 15.0)

    def u(th):
        return np.array([math.cos(th), math.sin(th)])

    s0 = np.zeros(18)
    s0[1], s0[2] = z1, -math.pi / 2
    s0[6:8], s0[8] = pivot + bs.upper_hinge_m * u(th2), th2
    b2 = bs.upper_hinge_m + bs.lower_hinge_m
    s0[12:14], s0[14] = pivot + b2 * u(th2) + pl.hinge_m * u(th3), th3
    chunk = max(1, round(0.1 / sim.dt_s))
    times, kern, _ = kernel_descent(sim, s0, chunk, lambda k: 0.0,
                                    lambda s: sim.t_s >= duration_s)
    g = mars_gravity(vehicle.atmosphere, pivot[1])
    sol = solve_ivp(double_pendulum_rhs, (0.0, times[-1]), [th2, th3, 0.0, 0.0], method="DOP853",
                    rtol=1e-12, atol=1e-12, t_eval=times,
                    args=(bs.mass_kg, bs.inertia_kg_m2, bs.upper_hinge_m, b2, pl.mass_kg,
                          pl.inertia_kg_m2, pl.hinge_m, g))
    assert sol.success
    err2 = float(np.degrees(np.max(np.abs(kern[:, 8] - sol.y[0]))))
    err3 = float(np.degrees(np.max(np.abs(kern[:, 14] - sol.y[1]))))
    swing = float(np.degrees(np.ptp(sol.y[0]))), float(np.degrees(np.ptp(sol.y[1])))
    canopy_motion = float(np.max(np.abs(kern[:, 0:3] - kern[0, 0:3])))
    print(f"k={stiffness_n_m:.0e} N/m dt={sim.dt_s * 1e6:.1f} us: backshell {err2:.2e} deg, "
          f"payload {err3:.2e} deg (swings {swing[0]:.1f}, {swing[1]:.1f} deg), canopy moved "
          f"{canopy_motion:.1e}")
    return err2, err3, swing, canopy_motion


@pytest.mark.skipif(JIT_DISABLED, reason="~10^5-10^6 RK4 steps: JIT only")
def test_double_pendulum_matches_lagrange():
    err2, err3, swing, canopy_motion = _pendulum_errors(2e8)
    assert min(swing) > 20.0  # a large-amplitude, nonlinear, coupled swing
    assert canopy_motion < 1e-4  # the anchor holds (m, rad)
    assert err2 < PENDULUM_TOL_DEG and err3 < PENDULUM_TOL_DEG
    # the residual is the springs' compliance: 10x stiffer risers, ~10x closer to the pins
    err2_stiff, err3_stiff, _, _ = _pendulum_errors(2e9)
    assert err2_stiff < err2 / 5.0 and err3_stiff < err3 / 5.0


# --- 5. steady descent --------------------------------------------------------------------------

def _descend_until(sim: Simulator, vehicle: Vehicle, force_point_altitude_m: float):
    sim.reset(initial_state(vehicle))
    while sim.state[L.Z] + vehicle.cop_distance_m > force_point_altitude_m:
        assert sim.advance(0.0, 1) == kernel.OK
    s = sim.state
    masses = (vehicle.parachute.mass_kg, vehicle.backshell.mass_kg, vehicle.payload.mass_kg)
    m_g = sum(masses)
    # COM velocity: the risers' internal forces cancel in it (no riser ringing)
    v_com = sum(m * s[L.BODY * i + L.VZ] for i, m in enumerate(masses)) / m_g
    weight = sum(-m * mars_gravity(vehicle.atmosphere, s[L.BODY * i + L.Z])
                 for i, m in enumerate(masses))
    return s, v_com, weight, m_g


def test_terminal_velocity_constant_density():
    """Constant-density atmosphere (Eq. 9's lapse terms zeroed in the parameter vector): the
    descent converges to sqrt(2 m_g |g| / (rho S C_D0)), m_g the three gravitational masses."""
    vehicle = Vehicle()
    sim = make_sim(vehicle)
    sim.params[L.P_DECAY] = sim.params[L.T_LO_SLOPE] = sim.params[L.T_UP_SLOPE] = 0.0
    rho = 0.699 / (0.1921 * (-31.0 + 273.1))
    s, v_com, weight, m_g = _descend_until(sim, vehicle, 1500.0)
    terminal = math.sqrt(2.0 * weight / (rho * 127.48 * 0.3449))
    print(f"t={sim.t_s:.1f} s Vz={v_com:.4f} m/s, analytic {-terminal:.4f} m/s")
    assert terminal == pytest.approx(64.03, abs=0.01)
    assert -v_com == pytest.approx(terminal, rel=TERMINAL_CONST_RHO_RTOL)


def test_terminal_velocity_at_1500m():
    """Real atmosphere: at 1500 m the naive terminal speed sqrt(2 m_g |g| / (rho S C_D0)) is ~3 %
    below the simulated one, because the density rises as the vehicle descends and the vehicle
    decelerates (dV/dt = V^2/2 dln(rho)/dz ~ -0.2 m/s^2).  The quasi-steady balance
    D = m_g |g| + m V^2/2 |dln(rho)/dz| (m = m_g + m_a) gives
    V = V_t / sqrt(1 - m V_t^2 |dln(rho)/dz| / (2 m_g |g|)), which the simulation matches."""
    vehicle = Vehicle()
    sim = make_sim(vehicle)
    s, v_com, weight, m_g = _descend_until(sim, vehicle, 1500.0)
    atm = vehicle.atmosphere
    rho = mars_density(atm, 1500.0)
    terminal = math.sqrt(2.0 * weight / (rho * 127.48 * 0.3449))
    h = 1.0
    dlnrho = (math.log(mars_density(atm, 1500.0 + h))
              - math.log(mars_density(atm, 1500.0 - h))) / (2 * h)
    m = m_g + vehicle.parachute.added_mass_kg(rho)
    quasi_steady = terminal / math.sqrt(1.0 - m * terminal**2 * abs(dlnrho) / (2.0 * weight))
    print(f"t={sim.t_s:.1f} s Vz={v_com:.3f} m/s, naive terminal {-terminal:.3f} "
          f"({(-v_com / terminal - 1) * 100:+.2f} %), quasi-steady {-quasi_steady:.3f} "
          f"({(-v_com / quasi_steady - 1) * 100:+.2f} %)")
    assert 0.015 < -v_com / terminal - 1.0 < 0.045
    assert -v_com == pytest.approx(quasi_steady, rel=TERMINAL_QUASI_STEADY_RTOL)


# --- step size ----------------------------------------------------------------------------------

def test_stable_step_limits():
    """NOTES: RK4 is stable for dt < 5.6 ms with L_r,pc-bs = 0 (Table 5), < 23 ms with 5 m."""
    table5 = stable_step_limit_s(Vehicle().with_risers(0.0, 5.0))
    table6 = stable_step_limit_s(Vehicle())
    print(f"stable step limit: Table 5 {table5 * 1e3:.3f} ms, Table 6 {table6 * 1e3:.3f} ms")
    assert 5.0e-3 <= table5 <= 5.8e-3
    assert 21e-3 <= table6 <= 25e-3


@pytest.mark.parametrize("vehicle, dt", [(Vehicle(), 0.02), (Vehicle().with_risers(0.0, 5.0), 0.01),
                                         (Vehicle(), 0.0), (Vehicle(), -1e-3),
                                         (Vehicle(), float("nan"))])
def test_simulator_rejects_unstable_step(vehicle, dt):
    with pytest.raises(ValueError, match="dt_s"):
        Simulator(vehicle, dt_s=dt)


@pytest.mark.parametrize("vehicle", [Vehicle(), Vehicle().with_risers(0.0, 5.0)],
                         ids=["table6", "table5"])
def test_largest_accepted_step_flies_the_gust(vehicle):
    """The largest step the Simulator accepts (STABILITY_MARGIN x the limit) flies through the
    gust."""
    sim = make_sim(vehicle, GUST)
    sim_ok = make_sim(vehicle, GUST, dt_s=STABILITY_MARGIN * sim.step_limit_s)
    _, states, _ = kernel_descent(sim_ok, initial_state(vehicle), 20, lambda k: 0.0,
                                  payload_below(3000.0))
    assert np.all(np.isfinite(states))
    assert np.max(np.abs(states[:, [2, 8, 14]] + math.pi / 2)) < math.radians(60.0)


@pytest.mark.skipif(JIT_DISABLED, reason="without the JIT the plain-Python kernel raises "
                    "OverflowError on divergence instead of returning NON_FINITE (reported)")
@pytest.mark.parametrize("vehicle", [Vehicle(), Vehicle().with_risers(0.0, 5.0)],
                         ids=["table6", "table5"])
def test_step_beyond_limit_diverges(vehicle):
    """1.1 x stable_step_limit_s diverges within seconds (the limit is the real boundary) and the
    kernel reports it through its return code."""
    sim = make_sim(vehicle, GUST)
    limit = sim.step_limit_s
    state = initial_state(vehicle)
    status = kernel.integrate(kernel.MULTIBODY, state, sim.params, sim.aero, sim.wind_params,
                              sim.wind_table, 0.0, 0.0, 1.1 * limit, round(40.0 / limit),
                              np.zeros(2))
    assert status == kernel.NON_FINITE
    assert np.all(np.isfinite(state))  # left at the last finite step


# --- 7. one compiled signature ------------------------------------------------------------------

SIGNATURE_SCRIPT = r"""
import numpy as np
from chute_env.params import Dispersion, Vehicle
from chute_env.physics import kernel
from chute_env.simulator import Simulator, initial_state, rigid_initial_state
from chute_env.wind import Dryden, Gust, Sinusoid, WindField
rng = np.random.default_rng(0)
winds = [WindField(), WindField(gust=Gust()), WindField(constant_m_s=5.0, turbulence=Sinusoid()),
         WindField(profile=((0.0, 0.0), (5000.0, 10.0)), turbulence=Dryden())]
vehicles = [Vehicle(), Vehicle().with_risers(0.0, 5.0), Vehicle(aerodynamics=False)]
for i, vehicle in enumerate(vehicles):
    for j, wind in enumerate(winds):
        sim = Simulator(vehicle, dispersion=Dispersion(density=1.1, drag=0.9, mass=1.02))
        if j == 1:
            sim = Simulator(vehicle, dt_s=0.5 * sim.dt_s)
        sim.set_wind(wind, rng, 0.0, 7000.0)
        sim.reset(initial_state(vehicle))
        sim.advance(100 * j, 50)
        sim.advance(np.float64(-200.0), 10)
        sim.derivative(sim.state, 3.0)
rigid = Simulator(model="rigid")
rigid.reset(rigid_initial_state(8600.0, 402.3, -25.83))
rigid.advance(0.0, 100)
import gymnasium as gym
import chute_env
from chute_env.physics import episode
for kwargs in ({}, {"observe_wind": True, "control_rate_hz": 5.0},
               {"navigation_noise": {"position_m": 1.0}, "randomization": "stress"}):
    for env in (gym.make("MarsParachute-v0", **kwargs),
                gym.make_vec("MarsParachute-v0", num_envs=3, **kwargs),
                gym.make_vec("MarsParachute-v0", num_envs=3, threads=2, **kwargs)):
        env.reset(seed=1)
        for _ in range(3):
            env.step(env.action_space.sample())
print(len(kernel.integrate.signatures), len(kernel.rhs.signatures),
      len(episode.step_batch.signatures), len(episode.step_batch_parallel.signatures))
"""


@pytest.mark.skipif(JIT_DISABLED, reason="signatures exist only when compiled")
@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="the parallel loop needs 2 threads")
def test_kernel_compiles_once():
    """Several vehicles, dispersions, winds, steps and both models: one signature each (run in a
    fresh interpreter so that nothing else in the test session counts)."""
    out = subprocess.run([sys.executable, "-c", SIGNATURE_SCRIPT], cwd=ROOT, capture_output=True,
                         text=True, timeout=600, env={**os.environ, "NUMBA_DISABLE_JIT": "0"})
    assert out.returncode == 0, out.stderr
    integrate_signatures, rhs_signatures, serial, parallel = map(int, out.stdout.split())
    assert integrate_signatures == 1
    assert rhs_signatures == 1
    assert serial == parallel == 1  # the episode step: serial, and the vector env's on 2 threads


# --- 8. the same physics without the JIT --------------------------------------------------------



@pytest.mark.slow
@pytest.mark.skipif(JIT_DISABLED, reason="already running without the JIT")
def test_suite_passes_without_jit():
    """NUMBA_DISABLE_JIT=1 turns the kernel into plain Python: the same tests must pass (those
    that need 10^5+ steps, or compiled signatures, skip themselves)."""
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/test_physics.py",
         "tests/test_paper_table3.py"],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
        env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-4000:]
    assert " passed" in out.stdout and "failed" not in out.stdout
