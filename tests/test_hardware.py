"""Flight hardware: the pulsed thrusters (impulse per command, minimum on-time, delays and
tail-off, failures, the tank, momentum) and the flight navigation solution (error statistics
against the configured sensors, fixes, latency), and the defaults that stay the ideal env."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401  (registers MarsParachute-v0)
from chute_env.conditions import FLIGHT_SETTINGS, PRESETS, Conditions, draw_conditions
from chute_env.envs.mars_parachute import MarsParachuteEnv
from chute_env.hardware import NavigationSensors, ThrusterConditions
from chute_env.physics import episode as E
from chute_env.physics import thrusters as T

ENV_ID = "MarsParachute-v0"
TMAX_N = 500.0
DT = 0.1
MIB_N_S = TMAX_N * ThrusterConditions().min_on_time_s  # one minimum impulse bit


def pulsed(**kwargs) -> MarsParachuteEnv:
    return MarsParachuteEnv(randomization="nominal", thrusters="pulsed", **kwargs)


def impulses(env, commands, options=None) -> np.ndarray:
    """The impulse delivered in each control period for a sequence of commands."""
    env.reset(seed=0, options={"nominal": True, **(options or {})})
    out, before = [], 0.0
    for a in commands:
        env.step(np.array([a], dtype=np.float32))
        total = env.episode_metrics()["impulse_n_s"]
        out.append(total - before)
        before = total
    return np.array(out)


@pytest.mark.parametrize("command", [0.0, 0.05, 0.1, 0.15, 0.3, 0.5, 0.77, 0.95, 1.0, -0.4,
                                     -1.0])
def test_impulse_per_period_is_the_commanded_one_within_a_minimum_impulse_bit(command):
    """In a steady train of pulses every period delivers |a| x T_max x period to within one
    minimum impulse bit (the build-up and tail-off move impulse between periods, not create
    it; the minimum on-time and the quantum round it)."""
    delivered = impulses(pulsed(), [command] * 30)[5:]
    assert np.all(np.abs(delivered - abs(command) * TMAX_N * DT) <= MIB_N_S), delivered
    assert np.ptp(delivered) < 1e-6  # steady


def test_on_time_rounding_and_quantisation():
    c = ThrusterConditions()
    period = DT
    assert T.on_time_s(0.0, period, c.min_on_time_s, c.on_time_quantum_s) == 0.0
    assert T.on_time_s(0.08, period, c.min_on_time_s, c.on_time_quantum_s) == 0.0  # 8 ms
    assert T.on_time_s(0.11, period, c.min_on_time_s, c.on_time_quantum_s) == pytest.approx(0.02)
    assert T.on_time_s(0.301, period, c.min_on_time_s, c.on_time_quantum_s) == pytest.approx(0.03)
    assert T.on_time_s(0.311, period, c.min_on_time_s, c.on_time_quantum_s) == pytest.approx(
        0.032)  # rounded to the 2 ms quantum
    assert T.on_time_s(1.0, period, c.min_on_time_s, c.on_time_quantum_s) == period


def test_one_pulse_follows_its_delays_build_up_and_tail_off():
    """A single 50 ms pulse: no thrust before the opening delay; toward T_max with the rise
    constant while open; decay with the tail constant after the closing delay; in all, the
    closed form of the first-order response."""
    c = ThrusterConditions()
    env = pulsed()
    delivered = impulses(env, [0.5] + [0.0] * 9)  # the tail is below 1e-12 after 1 s
    open_s = 0.05 - c.open_delay_s + c.close_delay_s
    level = 1.0 - math.exp(-open_s / c.rise_time_constant_s)
    expected = TMAX_N * (open_s - c.rise_time_constant_s * level
                         + level * c.tail_time_constant_s)
    assert delivered.sum() == pytest.approx(expected, rel=1e-9)
    tail_after_period = TMAX_N * level * c.tail_time_constant_s * math.exp(
        -(DT - 0.05 - c.close_delay_s) / c.tail_time_constant_s)
    assert delivered[1:].sum() == pytest.approx(tail_after_period, rel=1e-9)
    # a pulse shorter than the opening delay's worth delivers less than its command
    env_late = pulsed()
    late = impulses(env_late, [0.5], {"thrusters": {"open_delay_s": 0.2}})
    assert late[0] == 0.0


def test_failed_thruster_delivers_nothing_and_degraded_a_fraction():
    off = {"thrusters": {"failed_thruster": "plus", "failure_altitude_m": 20000.0}}
    assert np.all(impulses(pulsed(), [0.8] * 5, off) == 0.0)
    assert impulses(pulsed(), [-0.8] * 5, off)[-1] > 30.0  # the other side still works
    half = {"thrusters": {"failed_thruster": "minus", "failure_altitude_m": 20000.0,
                          "failure_fraction": 0.5}}
    full = impulses(pulsed(), [-1.0] * 5)
    np.testing.assert_allclose(impulses(pulsed(), [-1.0] * 5, half), 0.5 * full, rtol=1e-12)
    # the failure starts only below its altitude
    late = {"thrusters": {"failed_thruster": "plus", "failure_altitude_m": 1500.0}}
    assert impulses(pulsed(), [1.0] * 5, late)[-1] == pytest.approx(50.0)


def test_empty_tank_stops_thrust():
    env = pulsed(observe_propellant=True)
    options = {"nominal": True, "thrusters": {"propellant_kg": 0.5}}
    env.reset(seed=0, options=options)
    exhaust = env.core.book[0, E.EXHAUST_SPEED_M_S]
    seen = []
    for _ in range(40):
        obs, *_ = env.step(np.array([1.0], dtype=np.float32))
        seen.append(obs[-1])
    m = env.episode_metrics()
    assert m["impulse_n_s"] == pytest.approx(0.5 * exhaust, rel=1e-12)  # exactly the tank
    assert m["fuel_kg"] == pytest.approx(0.5, rel=1e-12)
    assert seen[0] > 0.0 and seen[-1] == 0.0 and np.all(np.diff(seen) <= 0.0)
    assert env.step(np.array([1.0], dtype=np.float32))[4]["thrust_n"] == 0.0


def test_pulsed_thrust_moves_the_vehicle_like_the_ideal_one_on_average():
    """Momentum: a steady 40 % command pushes the descent's payload as far as the ideal
    thruster's 40 % within the impulse mismatch the pulses allow."""
    ideal = MarsParachuteEnv(randomization="nominal")
    pulse = pulsed()
    drift = []
    for env in (ideal, pulse):
        env.reset(seed=0, options={"nominal": True})
        for _ in range(300):
            env.step(np.array([0.4], dtype=np.float32))
        m = env.episode_metrics()
        drift.append((env.state[12], m["impulse_n_s"]))
    (y_ideal, j_ideal), (y_pulse, j_pulse) = drift
    assert y_ideal > 50.0
    assert y_pulse / y_ideal == pytest.approx(j_pulse / j_ideal, rel=0.05)


def test_misalignment_leaves_the_lateral_component():
    tilted = {"thrusters": {"misalignment_plus_rad": 0.1}}
    straight = impulses(pulsed(), [1.0] * 3)
    env = pulsed()
    impulses(env, [1.0] * 3, tilted)
    assert env.step(np.array([1.0], np.float32))[4]["thrust_n"] == pytest.approx(
        TMAX_N * math.cos(0.1), rel=1e-6)  # the level is 1 - 3e-7 after 0.3 s
    assert straight[-1] == pytest.approx(50.0, rel=1e-4)


def test_ideal_default_ignores_the_thruster_conditions():
    """The defaults stay MarsParachute-v0 as it was: thruster conditions change nothing."""
    a, b = MarsParachuteEnv(randomization="nominal"), MarsParachuteEnv(randomization="nominal")
    odd = {"thrusters": {"failed_thruster": "plus", "failure_altitude_m": 20000.0,
                         "propellant_kg": 0.0, "min_on_time_s": 0.3}}
    oa, _ = a.reset(seed=0, options={"nominal": True})
    ob, _ = b.reset(seed=0, options={"nominal": True, **odd})
    for _ in range(50):
        ra = a.step(np.array([0.7], np.float32))
        rb = b.step(np.array([0.7], np.float32))
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1] == rb[1]


def test_flight_navigation_error_statistics_match_the_sensors():
    """Over many episodes the solution's first-step error has the configured 1-sigma figures
    (before any fix: the prior position and velocity, altimeter, attitude and rate noise)."""
    sensors = NavigationSensors()
    env = MarsParachuteEnv(randomization="nominal", navigation="flight")
    first = []
    for seed in range(400):
        env.reset(seed=seed)
        first.append(env.step(np.zeros(1, np.float32))[4]["navigation_error"])
    errors = np.array(first)
    sigma = np.array([sensors.prior_position_m, sensors.prior_velocity_m_s, sensors.altitude_m,
                      sensors.vertical_speed_m_s, sensors.canopy_attitude_rad,
                      sensors.attitude_rad, sensors.attitude_rad, sensors.canopy_rate_rad_s,
                      sensors.rate_rad_s, sensors.rate_rad_s])
    np.testing.assert_allclose(errors.std(axis=0), sigma, rtol=0.12, atol=1e-4)
    assert np.all(np.abs(errors.mean(axis=0)) < 0.2 * sigma)


def test_fused_multiply_add_rounds_once_compiled_and_in_python():
    """``jit.fma`` (the covariance propagation's sums) is a * b + c rounded once, compiled and
    as plain Python (NUMBA_DISABLE_JIT), where a * b + c in two roundings differs."""
    from fractions import Fraction

    import numba

    from chute_env.physics.jit import fma

    compiled = numba.njit(lambda a, b, c: fma(a, b, c))
    rng = np.random.default_rng(3)
    cases = [(0.1, 10.0, -1.0)] + [tuple(rng.standard_normal(3) * 10.0 ** rng.integers(-8, 8, 3))
                                   for _ in range(200)]
    for a, b, c in cases:
        exact = float(Fraction(a) * Fraction(b) + Fraction(c))
        assert fma(a, b, c) == compiled(a, b, c) == exact
    assert fma(0.1, 10.0, -1.0) == 2.0 ** -54 != 0.1 * 10.0 - 1.0


def test_covariance_propagation_is_f_p_f_transpose():
    """The filter's prediction P <- F P F^T + Q, summed in scalars, against numpy's matrices."""
    from dataclasses import fields

    from chute_env.physics import navigation as N

    sensors = np.array([float(getattr(NavigationSensors(), f.name))  # the env's sensor vector
                        for f in fields(NavigationSensors) if f.name != "latency_steps"])
    rng = np.random.default_rng(4)
    for dt in (0.05, 0.1, 0.2):
        nav = np.zeros(N.N_NAV)
        m = rng.standard_normal((3, 3))
        p = m @ m.T * 100.0
        nav[N.P0:N.P0 + 9] = p.ravel()
        nav[N.NEXT_FIX_S] = np.inf
        N.advance(nav, sensors, np.zeros(N.N_STEP_DRAWS), 1.0, dt, 1e9)  # no fix up there
        f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        q = np.diag([0.0, sensors[N.N_VRW] ** 2 * dt, 0.0])
        np.testing.assert_allclose(nav[N.P0:N.P0 + 9].reshape(3, 3), f @ p @ f.T + q,
                                   rtol=1e-14, atol=1e-12)


def test_fixes_pull_the_position_error_down_to_the_fix_accuracy():
    sensors = NavigationSensors()
    env = MarsParachuteEnv(randomization="nominal", navigation="flight")
    above, below = [], []
    for seed in range(40):
        env.reset(seed=seed)
        while True:
            _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
            z = info["state"]["z_m"][2]
            if z > sensors.fix_below_altitude_m + 100:
                above.append(info["navigation_error"][0])
            elif z < sensors.fix_below_altitude_m - 1500:
                below.append(info["navigation_error"][0])
            if terminated or truncated:
                break
    assert np.std(above) > 300.0  # the prior, no fix yet
    assert np.std(below) < sensors.fix_position_m  # fused fixes: better than one fix


def test_latency_delays_the_observation_and_truth_stays_in_info():
    env = MarsParachuteEnv(randomization="nominal", navigation="flight",
                           navigation_sensors={"latency_steps": 3})
    obs0, _ = env.reset(seed=1)
    seen = [obs0] + [env.step(np.zeros(1, np.float32))[0] for _ in range(3)]
    for o in seen:
        np.testing.assert_array_equal(o, obs0)  # the first solution, three periods late
    info = env.step(np.zeros(1, np.float32))[4]
    assert info["state"]["z_m"][2] == env.state[13]  # info["state"] keeps the truth


def test_truth_navigation_is_todays_observation():
    a = MarsParachuteEnv(randomization="train")
    b = MarsParachuteEnv(randomization="train", navigation="truth", thrusters="ideal")
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    np.testing.assert_array_equal(oa, ob)
    assert "navigation_error" not in a.step(np.zeros(1, np.float32))[4]


def test_flight_preset_draws_hardware_and_leaves_other_presets_alone():
    flight = [draw_conditions(np.random.default_rng(s), PRESETS["flight"]) for s in range(300)]
    train = [draw_conditions(np.random.default_rng(s), PRESETS["train"]) for s in range(300)]
    for f, t in zip(flight, train):  # the same train draws, then the hardware ones
        assert f.offset_m == t.offset_m and f.dispersion == t.dispersion
        assert t.thrusters == ThrusterConditions()
    scales = np.array([f.thrusters.scale_plus for f in flight])
    assert 0.0 < scales.std() < 0.05 and np.all(np.abs(scales - 1.0) <= 0.05 + 1e-12)
    assert 1 <= sum(f.thrusters.failed_thruster != "none" for f in flight) <= 20
    assert all(12.0 <= f.thrusters.propellant_kg <= 18.0 for f in flight)
    env = gym.make(ENV_ID, **FLIGHT_SETTINGS)
    _, info = env.reset(seed=3)
    assert Conditions.from_dict(info["conditions"]).thrusters.propellant_kg >= 12.0


@pytest.mark.parametrize("kwargs, name", [
    ({"thrusters": "rcs"}, "thrusters"), ({"navigation": "gps"}, "navigation"),
    ({"observe_propellant": True}, "observe_propellant"),
    ({"navigation": "flight", "navigation_sensors": {"fix_period_s": 0.0}}, "fix_period_s"),
    ({"navigation": "flight", "navigation_sensors": {"latency_steps": 1.5}}, "latency_steps"),
    ({"navigation": "flight", "navigation_sensors": {"radar": 1.0}}, "radar")])
def test_bad_hardware_settings_are_refused(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MarsParachuteEnv(**kwargs)


@pytest.mark.parametrize("thrusters, key", [
    ({"failed_thruster": "left"}, "failed_thruster"), ({"min_on_time_s": -0.01}, "min_on_time"),
    ({"scale_plus": "1"}, "scale_plus"), ({"misalignment_minus_rad": 0.5}, "misalignment"),
    ({"propellant_kg": float("nan")}, "propellant_kg"), ({"nozzle": 1.0}, "nozzle")])
def test_bad_thruster_conditions_are_refused(thrusters, key):
    env = pulsed()
    with pytest.raises(ValueError, match=key):
        env.reset(seed=0, options={"thrusters": thrusters})
