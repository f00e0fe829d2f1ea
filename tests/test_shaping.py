"""training.separation_shaping (train.shaping): the hand-over's reward less the separation's
excess, nothing else changed; bad weights refused naming the field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.run_config import ConfigError, parse_config
from chute_env.envs.sb3 import NativeVecEnv
from train.run import training_env
from train.shaping import PAYLOAD_RATE, PAYLOAD_TILT, SeparationShapingVecEnv

# a short mission descent (the hand-over 1 km below the canopy) with limits of 5 deg and 5 deg/s,
# which the payload's swing exceeds in some episodes and not in others
SHORT = {"canopy_altitude_m": 2000.0, "handover_altitude_m": 1000.0}
ENV = {**SHORT, "reward": "mission",
       "powered_descent": {"separation_attitude_deg": 5.0, "separation_rate_deg_s": 5.0}}


def _observation(tilt_deg: float, rate_deg_s: float) -> np.ndarray:
    obs = np.zeros(10, dtype=np.float32)
    obs[PAYLOAD_TILT] = math.radians(tilt_deg) / 0.5  # the observation's scales
    obs[PAYLOAD_RATE] = math.radians(rate_deg_s) / 2.0
    return obs


@pytest.mark.parametrize("tilt_deg, rate_deg_s, expected", [
    (0.0, 0.0, 0.0), (4.9, -4.9, 0.0),  # within both limits: nothing
    (7.5, 0.0, 0.5 * 5.0), (-10.0, 0.0, 1.0 * 5.0),  # tilt 1.5x and 2x its limit
    (0.0, -15.0, 2.0 * 5.0), (7.5, 7.5, 1.0 * 5.0)])  # the rate 3x; both at 1.5x
def test_the_penalty_is_the_excess_beyond_each_limit_as_a_fraction_of_it(tilt_deg, rate_deg_s,
                                                                        expected):
    env = SeparationShapingVecEnv(NativeVecEnv(1, seed=0, **ENV), 5.0)
    assert env.penalty(_observation(tilt_deg, rate_deg_s)) == pytest.approx(expected, rel=1e-5)
    env.close()


def test_only_the_hand_over_step_changes_by_its_penalty():
    """Two copies of the same episodes, one shaped: every reward equal but at a hand-over,
    where it is less by the penalty of that episode's last observation; some episodes are
    shaped and some are not."""
    plain = NativeVecEnv(4, seed=11, **ENV)
    shaped = SeparationShapingVecEnv(NativeVecEnv(4, seed=11, **ENV), 5.0)
    plain.reset(), shaped.reset()
    penalties = []
    actions = np.full((4, 1), 0.3, np.float32)
    for _ in range(400):
        obs, reward, done, infos = plain.step(actions)
        obs_s, reward_s, done_s, infos_s = shaped.step(actions)
        np.testing.assert_array_equal(obs, obs_s)
        np.testing.assert_array_equal(done, done_s)
        expected = reward.copy()
        for i in np.flatnonzero(done):
            penalty = shaped.penalty(infos[i]["terminal_observation"])
            penalties.append(penalty)
            expected[i] -= penalty
        np.testing.assert_allclose(reward_s, expected, rtol=0, atol=1e-5)
    assert len(penalties) >= 8
    assert min(penalties) == 0.0 and max(penalties) > 0.0
    plain.close(), shaped.close()


def test_an_episode_cut_off_by_the_time_limit_is_not_shaped():
    kwargs = {**ENV, "time_limit_s": 1.0}  # cut off long before the hand-over
    plain = NativeVecEnv(2, seed=3, **kwargs)
    shaped = SeparationShapingVecEnv(NativeVecEnv(2, seed=3, **kwargs), 50.0)
    plain.reset(), shaped.reset()
    cut = 0
    for _ in range(30):
        _, reward, done, infos = plain.step(np.ones((2, 1), np.float32))
        _, reward_s, _, _ = shaped.step(np.ones((2, 1), np.float32))
        np.testing.assert_array_equal(reward, reward_s)
        cut += sum(infos[i]["TimeLimit.truncated"] for i in np.flatnonzero(done))
    assert cut >= 2
    plain.close(), shaped.close()


def test_the_training_env_is_shaped_innermost_only_when_asked():
    config = parse_config({"algo": "ppo", "env": {"num_envs": 1, "reward": "mission"},
                           "training": {"separation_shaping": 2.5, "residual": "pd"}})
    chain = [training_env(NativeVecEnv(1, seed=0, **config.env_kwargs()), config)]
    while hasattr(chain[-1], "venv"):
        chain.append(chain[-1].venv)
    assert isinstance(chain[-2], SeparationShapingVecEnv) and chain[-2].weight == 2.5
    config = parse_config({"algo": "ppo", "env": {"num_envs": 1, "reward": "mission"}})
    chain = [training_env(NativeVecEnv(1, seed=0, **config.env_kwargs()), config)]
    while hasattr(chain[-1], "venv"):
        chain.append(chain[-1].venv)
    assert not any(isinstance(w, SeparationShapingVecEnv) for w in chain)


@pytest.mark.parametrize("weight, message", [
    (-1.0, r"training.separation_shaping must be in \[0, 100\], got -1"),
    (100.5, r"training.separation_shaping must be in \[0, 100\], got 100.5"),
    (float("nan"), "training.separation_shaping"),
    (float("inf"), "training.separation_shaping"),
    ("five", "training.separation_shaping"),
    (True, "training.separation_shaping")])
def test_a_bad_weight_is_refused_naming_the_field(weight, message):
    with pytest.raises(ConfigError, match=message):
        parse_config({"algo": "ppo", "training": {"separation_shaping": weight}})


@pytest.mark.parametrize("weight", [-0.5, 101.0, float("nan")])
def test_the_wrapper_refuses_a_bad_weight_itself(weight):
    env = NativeVecEnv(1, seed=0, **ENV)
    with pytest.raises(ValueError, match="training.separation_shaping"):
        SeparationShapingVecEnv(env, weight)
    env.close()
