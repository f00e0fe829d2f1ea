"""Estimator-based guidance (agents.guidance): the SB3 protocol and its per-env state, the wind
estimator's convergence, the MPC's LP and bounds, and a paired comparison with the PID."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401
from agents import guidance as G
from agents.catalogue import make_baseline
from eval import policies, runner
from eval.suites import load_suite

LAWS = ["est", "zem", "zem_gated", "mpc", "mpc_wind", "flight_law"]


def _observations(n: int, wind: bool, seed: int = 0) -> np.ndarray:
    env = gym.make("MarsParachute-v0", randomization="train", observe_wind=wind)
    rows = [env.reset(seed=seed + i)[0] for i in range(n)]
    env.close()
    return np.stack(rows)


@pytest.mark.parametrize("name", LAWS)
def test_predict_shapes_and_state(name):
    agent = make_baseline(name)
    wind = bool(agent.env_kwargs.get("observe_wind"))
    batch = _observations(3, wind)
    actions, state = agent.predict(batch, None, np.ones(3, bool))
    assert actions.shape == (3, 1) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    assert state.shape == (3, agent.state_width)
    action, single = agent.predict(batch[0])
    assert action.shape == (1,) and single.shape == (1, agent.state_width)
    # rows are independent, and episode_start re-initialises a row's estimate
    for _ in range(5):
        actions, state = agent.predict(batch, state, np.zeros(3, bool))
    fresh = agent.predict(batch, state, np.array([False, True, False]))[1]
    np.testing.assert_array_equal(fresh[1], agent.predict(batch[1:2], None)[1][0])
    np.testing.assert_array_equal(fresh[0], agent.predict(batch[0:1], state[0:1],
                                                          np.zeros(1, bool))[1][0])
    with pytest.raises(ValueError, match="state must have shape"):
        agent.predict(batch, np.zeros((2, agent.state_width)))


def test_privileged_mpc_declares_and_needs_the_wind():
    spec = policies.resolve_policy("mpc_wind")
    assert spec.env_kwargs == {"observe_wind": True} and "privileged" in spec.description
    assert "privileged" not in policies.resolve_policy("mpc").description
    with pytest.raises(ValueError, match="observe_wind"):
        G.PrivilegedMPC().predict(_observations(1, wind=False))


def test_estimator_converges_to_a_constant_wind():
    """Nominal descent in a constant 8 m/s wind, est flying: the estimate is within 1 m/s of the
    wind at the canopy after 6 s and within 0.5 m/s after 10 s (measured: 4.0 s and 7.5 s), and
    its RMS error from 10 s on is below 0.2 m/s (0.13 m/s measured)."""
    env = gym.make("MarsParachute-v0", randomization="nominal")
    obs, _ = env.reset(options={"nominal": True, "wind_m_s": 8.0})
    agent, state, start, errors, done = G.EstimatorPD(), None, np.array([True]), [], False
    while not done:
        action, state = agent.predict(obs, state, start)
        start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(agent.wind_estimate_m_s(state)[0] - info["wind_m_s"])
        done = terminated or truncated
    env.close()
    errors = np.abs(errors)  # one per control step (0.1 s)
    assert np.all(errors[60:] < 1.0)
    assert np.all(errors[100:] < 0.5)
    assert np.sqrt(np.mean(errors[100:] ** 2)) < 0.2


def test_mpc_plan_is_least_l1_within_bounds():
    agent = G.MPCGuidance()
    t_max = agent.max_thrust_n
    g = np.linspace(0.05, 0.01, 20)  # sensitivity [m/N] of the blocks, falling to the hand-over
    dt = np.ones(20)
    radius = agent.miss_target_m + agent.miss_funnel_m_per_s * dt.sum()
    # reachable: the cheapest history nulls the miss to the funnel's edge, earliest blocks first
    plan = agent.plan(100.0, g, dt)
    assert np.all(np.abs(plan) <= t_max + 1e-6)
    assert 100.0 + g @ plan == pytest.approx(radius, abs=1e-6)
    assert plan[0] == pytest.approx(-t_max) and np.all(plan <= 1e-9)
    # out of reach: the slack absorbs it, every block at full thrust toward the target
    far = agent.plan(1e4, g, dt)
    np.testing.assert_allclose(far, -t_max, atol=1e-6)
    # within the funnel: no thrust
    assert np.all(agent.plan(0.5 * radius, g, dt) == 0.0)
    # in closed loop, actions stay in [-1, 1]
    actions, _ = agent.predict(_observations(4, wind=False))
    assert np.all(np.abs(actions) <= 1.0)


def test_each_lands_what_the_pid_lands():
    """A paired look on a handful of train-heldout episodes (validation-tuned laws, frozen
    suite only checked here)."""
    suite = load_suite("train-heldout", 12)
    specs = policies.resolve_policies(["pid", "est", "zem", "mpc"])
    results = runner.run_policies(specs, suite.episodes, workers=1)
    pid = [r["success"] for r in results[0]]
    for spec, rows in zip(specs[1:], results[1:]):
        landed = [r["success"] for r in rows]
        assert all(b for a, b in zip(pid, landed) if a), spec.name
        assert np.median([r["miss_distance_m"] for r in rows]) < 10.0, spec.name


def test_the_steady_state_gain_is_the_riccati_equation_s_and_kept_apart_from_its_callers():
    from scipy.linalg import solve_discrete_are

    from agents.guidance import steady_state_gain

    ad = np.array([[1.0, 0.1], [0.0, 1.0]])
    h, q, r = np.eye(2)[:1], np.diag([1e-4, 1e-2]), np.array([[4.0]])
    p = solve_discrete_are(ad.T, h.T, q, r)
    gain = steady_state_gain(ad, h, q, r)
    assert np.array_equal(gain, p @ h.T @ np.linalg.inv(h @ p @ h.T + r))
    # a filter's position gain: between trusting the prediction (0) and the measurement (1)
    assert 0.0 < gain[0, 0] < 1.0
    gain[:] = 0.0  # a caller's copy: the next law built gets the equation's gain again
    assert np.array_equal(steady_state_gain(ad, h, q, r), p @ h.T @ np.linalg.inv(
        h @ p @ h.T + r))
    assert not np.array_equal(steady_state_gain(ad, h, 2.0 * q, r), gain)
