"""Baseline agents: the SB3 predict protocol, the control laws, the PID's per-env integrator and
anti-windup, the wind feed-forward, and vectorised evaluation with Stable-Baselines3."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401
from agents import baselines as B
from agents.catalogue import make_baseline
from agents.gains import pd_gains, pid_gains, wind_feedforward_n_per_m_s
from chute_env.envs.spec import OBS_SCALE, WIND_SCALE

OBS_DIM = len(OBS_SCALE)


def observation(y_m: float = 0.0, vy_m_s: float = 0.0, z_above_m: float = 0.0,
                vz_m_s: float = -70.0, wind_m_s: float | None = None) -> np.ndarray:
    """An observation in the env's scaled units (attitudes and rates zero)."""
    si = np.zeros(OBS_DIM)
    si[:4] = (y_m, vy_m_s, z_above_m, vz_m_s)
    obs = si / OBS_SCALE
    if wind_m_s is not None:
        obs = np.append(obs, wind_m_s / WIND_SCALE)
    return obs.astype(np.float32)


@pytest.mark.parametrize("name", ["zero", "pd", "pid", "ff_pid"])
def test_predict_shapes_single_and_batch(name):
    agent = make_baseline(name)
    single = observation(120.0, -3.0, wind_m_s=4.0)
    action, state = agent.predict(single)
    assert action.shape == (1,) and action.dtype == np.float32
    batch = np.stack([observation(y, v, wind_m_s=w) for y, v, w in
                      ((100.0, 0.0, 0.0), (-900.0, 5.0, 3.0), (5000.0, 0.0, -10.0))])
    actions, states = agent.predict(batch, None, np.ones(3, bool), deterministic=True)
    assert actions.shape == (3, 1) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    if agent.stateful:
        assert state.shape == (1,) and states.shape == (3,)
    else:
        assert state is None and states is None
    with pytest.raises(ValueError):
        agent.predict(np.zeros((2, 3, OBS_DIM)))


def test_zero_is_unguided():
    actions, _ = B.Zero().predict(np.stack([observation(500.0, 3.0)] * 4))
    assert np.all(actions == 0.0)


def test_pd_is_eq20_with_derived_gains():
    agent = B.PD()
    gains = pd_gains()
    assert (agent.kp_n_m, agent.kd_n_s_m) == (gains.kp_n_m, gains.kd_n_s_m)
    action, _ = agent.predict(observation(100.0, -2.0))
    expected = (-gains.kp_n_m * 100.0 - gains.kd_n_s_m * -2.0) / 500.0
    assert float(action[0]) == pytest.approx(expected, rel=1e-6)
    # saturated at +-T_max (action +-1), signs: positive offset -> thrust toward -y
    big, _ = agent.predict(np.stack([observation(900.0), observation(-900.0)]))
    np.testing.assert_array_equal(big[:, 0], [-1.0, 1.0])
    # explicit gains override
    assert B.PD(kp_n_m=1.0, kd_n_s_m=0.0).predict(observation(50.0))[0][0] == pytest.approx(-0.1)


def test_pid_integrator_state_and_episode_start():
    period = 0.1
    agent = B.PID(control_period_s=period)
    gains = pid_gains()
    assert agent.ki_n_m_s == pytest.approx(gains.ki_n_m_s)
    obs = np.stack([observation(20.0), observation(-20.0)])
    state = None
    for _ in range(5):
        _, state = agent.predict(obs, state, np.zeros(2, bool))
    np.testing.assert_allclose(state, [5 * 20.0 * period, -5 * 20.0 * period])
    # episode_start resets that env's integrator before the update
    _, state = agent.predict(obs, state, np.array([True, False]))
    np.testing.assert_allclose(state, [20.0 * period, -6 * 20.0 * period])
    # the integral term adds to the PD part
    action, _ = agent.predict(observation(20.0), np.array([10.0]))
    expected = -agent.kp_n_m * 20.0 - agent.ki_n_m_s * (10.0 + 20.0 * period)
    assert float(action[0]) * 500.0 == pytest.approx(expected, rel=1e-5)
    with pytest.raises(ValueError):
        agent.predict(obs, np.zeros(3))


def test_pid_batch_equals_independent_envs():
    agent = B.PID(control_period_s=0.1)
    rng = np.random.default_rng(0)
    batch_state, singles = None, [None, None, None]
    for step in range(20):
        obs = np.stack([observation(*v) for v in rng.uniform([-50, -0.4], [50, 0.4], (3, 2))])
        start = np.array([step == 0, step == 7, False])
        actions, batch_state = agent.predict(obs, batch_state, start)
        for i in range(3):
            a, singles[i] = agent.predict(obs[i], singles[i], start[i:i + 1])
            assert a[0] == actions[i, 0]
    np.testing.assert_array_equal(batch_state, np.concatenate(singles))


def test_pid_conditional_integration_and_anti_windup():
    agent = B.PID(control_period_s=0.1)
    # moving laterally faster than the gate: no integration (approach, not a standing bias)
    _, state = agent.predict(observation(50.0, -2.0), np.array([0.0]))
    assert state[0] == 0.0
    # saturated and the update would push further into saturation: the integral is held
    _, state = agent.predict(observation(400.0, 0.0), np.array([100.0]))
    assert state[0] == 100.0
    _, state = agent.predict(observation(-400.0, 0.0), np.array([100.0]))
    assert state[0] == 100.0
    # ... but an update that unwinds it is taken: integral term at +T_max, the command saturated
    # toward +y by it and the damping, while y > 0 integrates it back
    limit = 500.0 / agent.ki_n_m_s
    action, state = agent.predict(observation(1.0, -0.45), np.array([-limit]))
    assert action[0] == 1.0 and state[0] == pytest.approx(-limit + 0.1)
    # the integral term is clamped to +-T_max
    _, state = agent.predict(observation(1.0, 0.0), np.array([1e9]))
    assert state[0] * agent.ki_n_m_s <= 500.0 + 1e-9
    with pytest.raises(ValueError):
        B.PID(control_period_s=0.0)
    with pytest.raises(ValueError):
        B.PID(integral_gate_m_s=-1.0)


def test_default_control_period_follows_the_env():
    env = gym.make("MarsParachute-v0")
    assert B.PID().control_period_s == pytest.approx(env.unwrapped.control_period_s)
    env.close()


def test_feedforward_uses_the_observed_wind():
    agent = B.FeedForwardPID()
    with pytest.raises(ValueError, match="observe_wind"):
        agent.predict(observation(0.0))
    # at the linearisation point (1000 m, -70 m/s) the feed-forward is k_w V_w
    action, _ = agent.predict(observation(0.0, 0.0, 0.0, -70.0, wind_m_s=10.0))
    assert float(action[0]) * 500.0 == pytest.approx(10.0 * wind_feedforward_n_per_m_s(),
                                                     rel=1e-6)
    assert float(action[0]) < 0  # wind toward +y: push toward -y
    # scaled by rho |Vz|: thinner air or slower descent needs less thrust
    high, _ = agent.predict(observation(0.0, 0.0, 4000.0, -70.0, wind_m_s=10.0))
    assert abs(high[0]) < abs(action[0])


def test_make_baseline_names():
    assert isinstance(make_baseline("PD"), B.PD)
    assert isinstance(make_baseline("ff-pid"), B.FeedForwardPID)
    assert isinstance(make_baseline("unguided"), B.Zero)
    assert make_baseline("pid", control_period_s=0.02).control_period_s == 0.02
    with pytest.raises(ValueError, match="unknown baseline"):
        make_baseline("lqr")


@pytest.mark.parametrize("name", ["pd", "pid"])
def test_sb3_evaluate_policy_on_a_vector_env(name):
    """The same evaluation code as the learned agents: SB3's evaluate_policy on a DummyVecEnv,
    which passes the recurrent state and episode_start back to predict."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    venv = make_vec_env("MarsParachute-v0", n_envs=2, seed=7,
                        env_kwargs={"randomization": "paper"})
    agent = make_baseline(name)
    rewards, lengths = evaluate_policy(agent, venv, n_eval_episodes=2, deterministic=True,
                                       return_episode_rewards=True, warn=False)
    venv.close()
    assert len(rewards) == 2 and all(np.isfinite(rewards))
    assert all(400 < n < 1000 for n in lengths)  # a 60-80 s descent at 10 Hz


def test_pd_through_the_env_corrects_an_offset():
    env = gym.make("MarsParachute-v0", randomization="nominal")
    obs, _ = env.reset(options={"nominal": True, "offset_m": 300.0})
    agent, state, start, done = B.PD(), None, np.array([True]), False
    while not done:
        action, state = agent.predict(obs, state, start)
        start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    env.close()
    assert terminated and info["miss_distance_m"] < 10.0
