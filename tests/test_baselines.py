"""Baseline agents: the SB3 predict protocol, the control laws, the PID's per-env integrator and
anti-windup, the wind feed-forward, and vectorised evaluation with Stable-Baselines3."""

from __future__ import annotations

import re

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
    windy = agent.observation_size > OBS_DIM  # ff_pid observes the wind (observe_wind=True)
    single = observation(120.0, -3.0, wind_m_s=4.0 if windy else None)
    action, state = agent.predict(single)
    assert action.shape == (1,) and action.dtype == np.float32
    batch = np.stack([observation(y, v, wind_m_s=w if windy else None) for y, v, w in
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


# --- bad input: every law's arguments, its observation, its name and its env settings ---------
NOT_NUMBERS = [float("nan"), float("inf"), -float("inf"), "1", [1.0], None, True, 2 + 0j]
GAINS = [(B.PD, "kp_n_m"), (B.PD, "kd_n_s_m"), (B.PID, "kp_n_m"), (B.PID, "kd_n_s_m"),
         (B.PID, "ki_n_m_s"), (B.FeedForwardPID, "kp_n_m"), (B.FeedForwardPID, "ki_n_m_s")]


def _pd_or_pid_kwargs(law, field, value):
    """The three explicit gains (so the default design is not computed), one replaced."""
    gains = {"kp_n_m": 5.0, "kd_n_s_m": 50.0}
    if law is not B.PD:
        gains["ki_n_m_s"] = 0.1
    return {**gains, field: value}


@pytest.mark.parametrize("value", [v for v in NOT_NUMBERS if v is not None] + [-1.0, -1e-9],
                         ids=repr)
@pytest.mark.parametrize("law, field", GAINS, ids=lambda x: getattr(x, "__name__", x))
def test_a_bad_gain_is_refused_by_name(law, field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be a finite number >= 0, got "):
        law(**_pd_or_pid_kwargs(law, field, value))


@pytest.mark.parametrize("law, field", GAINS, ids=lambda x: getattr(x, "__name__", x))
def test_a_zero_or_given_gain_is_taken_as_given(law, field):
    agent = law(**_pd_or_pid_kwargs(law, field, 0))
    assert getattr(agent, field) == 0.0 and isinstance(getattr(agent, field), float)


@pytest.mark.parametrize("value", NOT_NUMBERS + [0.0, -0.1, np.array([1.0, 2.0])], ids=repr)
@pytest.mark.parametrize("law, field", [
    (B.PID, "control_period_s"), (B.PID, "integral_pole_rad_s"), (B.PID, "integral_gate_m_s"),
    (B.PID, "integral_band_m"), (B.PD, "max_thrust_n"), (B.Zero, "max_thrust_n"),
    (B.FeedForwardPID, "control_period_s")], ids=lambda x: getattr(x, "__name__", x))
def test_a_bad_positive_number_is_refused_by_name(law, field, value):
    if field == "integral_band_m" and isinstance(value, float) and value == float("inf"):
        pytest.skip("math.inf: no band (the default)")
    with pytest.raises(ValueError, match=rf"^{field}.* must be a finite number > 0"):
        law(**{field: value})


@pytest.mark.parametrize("value", [v for v in NOT_NUMBERS if v is not None], ids=repr)
@pytest.mark.parametrize("field", ["feedforward_n_per_m_s", "handover_altitude_m"])
def test_the_feedforward_numbers_are_checked_by_name(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be a finite number"):
        B.FeedForwardPID(**{field: value})


def test_the_default_designs_are_unchanged_by_the_checks():
    pid = B.PID()
    assert (pid.kp_n_m, pid.kd_n_s_m, pid.ki_n_m_s) == pytest.approx((5.31, 53.0, 0.133),
                                                                     rel=5e-3)
    assert B.PID(integral_band_m=float("inf")).integral_band_m == float("inf")
    assert B.FeedForwardPID(feedforward_n_per_m_s=-5.0).feedforward_n_per_m_s == -5.0


@pytest.mark.parametrize("vehicle", ["x", {}, 5, [1], object()],
                         ids=["str", "dict", "int", "list", "object"])
@pytest.mark.parametrize("law", [B.PD, B.PID, B.FeedForwardPID], ids=lambda c: c.__name__)
def test_a_vehicle_of_the_wrong_kind_is_refused(law, vehicle):
    with pytest.raises(ValueError, match=rf"^vehicle must be a chute_env.params.Vehicle or None, "
                                         rf"got {type(vehicle).__name__}$"):
        law(vehicle=vehicle)


@pytest.mark.parametrize("name, configuration", [
    ("flight_agent", "ppo_flight_mission_full"), ("FLIGHT_AGENT", "ppo_flight_mission_full"),
    ("ppo_flight", "ppo_flight"), ("recurrent_ppo", "recurrent_ppo")])
def test_a_learned_agents_name_is_pointed_to_pretrained(name, configuration):
    from agents.catalogue import baseline_for

    message = (f"{name!r} is a learned agent ({configuration}), not a classical law: load it "
               f"with agents.pretrained('{configuration}')")
    for build in (lambda: make_baseline(name), lambda: baseline_for(name, {})):
        with pytest.raises(ValueError) as error:
            build()
        assert str(error.value) == message


def test_the_laws_share_one_vehicle_check():
    from agents import flight, guidance

    for law in (B.PD, B.PID, guidance.ZEMGuidance, flight.FlightLaw):
        with pytest.raises(ValueError, match="^vehicle must be a chute_env.params.Vehicle or "
                                             "None, got str$"):
            law(vehicle="mpf")


@pytest.mark.parametrize("name", [5, None, 1.5, ["pd"], b"pd"], ids=repr)
def test_make_baseline_refuses_a_name_that_is_not_a_string(name):
    from agents.catalogue import baseline_for

    message = rf"^a classical law's name must be a string, got {type(name).__name__}$"
    with pytest.raises(ValueError, match=message):
        make_baseline(name)
    with pytest.raises(ValueError, match=message):
        baseline_for(name, {})


def _law_observation(agent, n=None):
    obs = observation(120.0, -3.0, 500.0, wind_m_s=2.0)[:agent.observation_size]
    return obs if n is None else np.stack([obs] * n)


LAWS = ["zero", "pd", "pid", "ff_pid", "est", "zem", "zem_gated", "mpc", "mpc_wind",
        "flight_law", "flight_law_mission"]


def test_the_laws_listed_here_are_the_catalogues():
    from agents.catalogue import classical_laws

    assert LAWS == list(classical_laws())


@pytest.mark.parametrize("name", ["zem"])
@pytest.mark.parametrize("value", ["False", "no", 0.5, [0], 1, None], ids=repr)
def test_canopy_optional_is_a_bool(name, value):
    with pytest.raises(ValueError) as error:
        make_baseline(name, canopy_optional=value)
    assert str(error.value) == f"canopy_optional must be True or False, got {value!r}"


def test_pretrained_takes_an_alias_and_refuses_what_it_does_not_know():
    from agents.learned import pretrained

    for alias in ("flight_agent", "FLIGHT_AGENT"):
        assert pretrained(alias).config == pretrained("ppo_flight_mission_full").config
    for name in ("nope", None, 5, ["ppo"], "../ppo", "pd"):
        with pytest.raises(ValueError, match=rf"^no pretrained agent {re.escape(repr(name))}; "
                                             r"available: \[.*\(aliases \['flight_agent'\]\)"):
            pretrained(name)


@pytest.mark.parametrize("name", LAWS)
def test_an_unknown_constructor_argument_is_refused_naming_it_and_the_accepted(name):
    import inspect

    from agents.catalogue import classical_laws

    accepted = sorted(inspect.signature(classical_laws()[name].law_class()).parameters)
    with pytest.raises(ValueError) as error:
        make_baseline(name, bogus=1, gain_x=2)
    assert str(error.value) == (f"{name}: unknown argument(s) ['bogus', 'gain_x']; it takes "
                                f"{accepted}")


@pytest.mark.parametrize("name", LAWS)
def test_every_law_refuses_an_observation_of_the_wrong_size(name):
    agent = make_baseline(name)
    size = agent.observation_size
    assert size == OBS_DIM + (name in ("ff_pid", "mpc_wind"))  # the wind at obs[10]
    good = _law_observation(agent)
    for bad in (good[:3], np.concatenate([good, good]), good[:-1], np.append(good, 0.0),
                np.stack([good[:3]] * 2), np.float32(0.5), np.zeros((2, 3, size))):
        hint = (": it reads the wind at obs[10], make the env with observe_wind=True"
                if size > OBS_DIM else "")
        expected = rf"^observation must have shape \({size},\) or \(n, {size}\), got " + (
            re.escape(str(np.shape(bad)) + hint) + "$")
        with pytest.raises(ValueError, match=expected):
            agent.predict(bad)
    assert agent.predict(good)[0].shape == (1,)
    assert agent.predict(_law_observation(agent, 2))[0].shape == (2, 1)
    empty, _ = agent.predict(np.zeros((0, size)))  # an empty batch: no action, no error
    assert empty.shape == (0, 1) and empty.dtype == np.float32


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("name", LAWS)
def test_every_law_refuses_an_observation_that_is_not_finite(name, bad):
    agent = make_baseline(name)
    obs = _law_observation(agent, 3)
    obs[1, 2] = bad
    with pytest.raises(ValueError, match=rf"^observation must be finite, got {bad!r} at index "
                                         r"\(1, 2\)$"):
        agent.predict(obs)


@pytest.mark.parametrize("name", ["pd", "zem"])
@pytest.mark.parametrize("bad", [["a"] * OBS_DIM, [True] * OBS_DIM, [1j] * OBS_DIM], ids=repr)
def test_every_law_refuses_an_observation_that_is_not_real_numbers(name, bad):
    with pytest.raises(ValueError, match="^observation must be real numbers, got dtype "):
        make_baseline(name).predict(np.array(bad))


def test_baseline_for_gives_a_law_the_size_of_the_env_it_flies():
    from agents.catalogue import baseline_for

    env = gym.make("MarsParachute-v0", observe_wind=True)
    obs, _ = env.reset(seed=0)
    pd = baseline_for("pd", {"observe_wind": True})
    assert pd.observation_size == env.observation_space.shape[0] == OBS_DIM + 1
    assert pd.predict(obs)[0] == B.PD().predict(obs[:OBS_DIM])[0]
    assert baseline_for("ff_pid", {}).observation_size == OBS_DIM + 1  # its own env_kwargs
    with pytest.raises(ValueError, match=r"shape \(11,\) or \(n, 11\), got \(10,\)"):
        pd.predict(obs[:OBS_DIM])


@pytest.mark.parametrize("name, env_kwargs, message", [
    ("flight_law", {"navigation": "bogus"},
     "navigation must be one of ['truth', 'flight', 'flight-v2'], got 'bogus'"),
    ("flight_law", {"navigation": "flight-v2", "navigation_sensors": "x"},
     "navigation_sensors must be a NavigationSensors, a dict or None, got 'x'"),
    ("pd", {"vehicle": "x"}, "vehicle must be a chute_env.params.Vehicle, a dict of overrides"),
    ("pd", {"vehicle": {"thrusters": {"max_thrust_n": 1e-300}}}, "max_thrust_n"),
    ("pid", {"control_rate_hz": float("nan")}, "control_rate_hz must be a number in [0.1, 1000]"),
    ("zero", {"observe_wind": 1}, "observe_wind must be True or False, got 1"),
    ("pid", {"randomization": "hurricane"}, "randomization must be a Randomization or one of"),
    ("est", {"observe_propellant": True}, "observe_propellant needs thrusters='pulsed'"),
    ("pd", {"reward_weights": {"miss": 1e308}},
     "reward_weights.miss must be a number in [0, 1000000], got 1e+308")])
def test_baseline_for_refuses_what_the_env_refuses_with_its_message(name, env_kwargs, message):
    from agents.catalogue import baseline_for
    from chute_env.envs.core import env_settings

    with pytest.raises((ValueError, TypeError), match=re.escape(message)) as env_refusal:
        env_settings(**env_kwargs)
    with pytest.raises(ValueError, match=re.escape(message)) as refusal:
        baseline_for(name, env_kwargs)
    assert str(refusal.value) == str(env_refusal.value)


@pytest.mark.parametrize("env_kwargs", [{"bogus": 1}, {"max_episode_steps": 5, "navigation":
                                                       "truth"}, {1: 2}], ids=repr)
def test_baseline_for_refuses_a_setting_the_env_does_not_have(env_kwargs):
    from agents.catalogue import baseline_for

    unknown = sorted(str(k) for k in env_kwargs if k != "navigation")
    with pytest.raises(ValueError, match=re.escape(
            f"env_kwargs: unknown MarsParachute-v0 setting(s) {unknown}")):
        baseline_for("zem", env_kwargs)


def test_a_law_s_identity_follows_its_parameters_as_built(monkeypatch):
    from agents import flight
    from agents.catalogue import law_identity, law_parameters

    flight_v2 = {"navigation": "flight-v2", "thrusters": "pulsed", "control_rate_hz": 10.0}
    identity = law_identity("flight_law_mission", flight_v2)
    assert identity.startswith("flight_law_mission@") and len(identity.split("@")[1]) == 16
    assert law_identity("flight_law_mission", dict(flight_v2)) == identity  # deterministic
    assert law_identity("flight-law-mission", flight_v2) == identity  # an alias: the same law
    # what the law flies with, its class included; not its running state
    parameters = law_parameters(B.PID())
    assert parameters["law"] == "agents.baselines:PID" and parameters["kp_n_m"] > 0
    assert not any(k.startswith("_") for k in parameters)
    # another control rate, another class default: another law
    assert law_identity("flight_law_mission", {**flight_v2, "control_rate_hz": 5.0}) != identity
    monkeypatch.setattr(flight.MissionFlightLaw, "default_coast_miss_m", 700.0)
    assert law_identity("flight_law_mission", flight_v2) != identity
    with pytest.raises(ValueError, match="unknown baseline 'nope'"):
        law_identity("nope", {})
    with pytest.raises(ValueError, match=re.escape("unknown MarsParachute-v0 setting(s) ['x']")):
        law_identity("pd", {"x": 1})


class _FakeModel:
    """The little of an SB3 model that ModelPolicy uses: its observation space and predict."""

    def __init__(self, size: int) -> None:
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (size,), np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.asarray(obs).reshape(-1, self.observation_space.shape[0]).shape[0],
                         1), np.float32), state


@pytest.mark.parametrize("frame_stack", [1, 3])
def test_a_learned_agent_checks_its_observation_as_the_laws_do(frame_stack):
    from agents.learned import ModelPolicy

    agent = ModelPolicy(_FakeModel(OBS_DIM * frame_stack), frame_stack)
    assert agent.observation_size == OBS_DIM
    good = observation(120.0, -3.0)
    assert agent.predict(np.stack([good] * 2), None, np.ones(2, bool))[0].shape == (2, 1)
    with pytest.raises(ValueError, match=r"^observation must have shape \(10,\) or \(n, 10\), "
                                         r"got \(3,\)$"):
        agent.predict(good[:3])
    bad = good.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match=r"^observation must be finite, got nan at index "
                                         r"\(4,\)$"):
        agent.predict(bad)
