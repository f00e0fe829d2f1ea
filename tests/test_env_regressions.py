"""Regression tests for the env bugs found by the env test suite's first pass."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401
from chute_env.envs.mars_parachute import MarsParachuteEnv
from chute_env.envs.sb3 import NativeVecEnv

NOISE = {"position_m": 5.0, "velocity_m_s": 0.5, "attitude_rad": 0.01, "rate_rad_s": 0.01}

def test_shear_in_documented_range_resets():
    env = gym.make("MarsParachute-v0")
    env.reset(seed=0, options={"shear_m_s_per_km": 10.0})  # the documented limit
    with pytest.raises(ValueError, match="shear_m_s_per_km"):
        env.reset(seed=0, options={"shear_m_s_per_km": 10.5})

def test_stress_preset_resets():
    env = gym.make("MarsParachute-v0", randomization="stress")
    drawn = [env.reset(seed=s)[1]["conditions"] for s in range(40)]
    shears = [abs(c["shear_m_s_per_km"]) for c in drawn]
    assert max(shears) > 3.2  # the strong shears that used to raise
    assert any(c["gust"]["kind"] != "none" for c in drawn)
    assert any(c["turbulence"]["kind"] != "none" for c in drawn)


def test_light_dispersion_cannot_push_the_step_past_the_stability_limit():
    """Lighter bodies stiffen the riser modes: a physics step near the margin must be refused
    for a mass dispersion that would make it unstable, not fail in flight."""
    env = MarsParachuteEnv(physics_dt_s=0.1 / 17, randomization="nominal")
    env.reset(seed=0, options={"dispersion": {"mass": 1.0}})
    with pytest.raises(ValueError, match="dispersion.mass"):
        env.reset(seed=0, options={"dispersion": {"mass": 0.8}})
    default = MarsParachuteEnv(randomization="nominal")
    _, info = default.reset(seed=0, options={"dispersion": {"mass": 0.8}, "offset_m": 500.0,
                                             "gust": {"speed_m_s": 20.0, "top_m": 4000.0,
                                                      "bottom_m": 3900.0, "ramp_m": 10.0}})
    done = False
    while not done:
        _, _, terminated, truncated, info = default.step(np.array([0.5]))
        done = terminated or truncated
    assert terminated and not info["numerical_failure"]


def test_unscale_observation_returns_si_units():
    from chute_env.envs.spec import unscale_observation

    env = MarsParachuteEnv(randomization="nominal", observe_wind=True)
    obs, _ = env.reset(seed=0, options={"nominal": True, "offset_m": 400.0, "wind_m_s": 6.0})
    si = unscale_observation(obs)
    assert si[0] == pytest.approx(400.0, rel=1e-6)  # payload offset [m]
    payload_altitude_m = env.state.reshape(3, 6)[2, 1]  # body 2, z
    assert si[2] == pytest.approx(payload_altitude_m - 1000.0, rel=1e-6)  # above the hand-over
    assert si[3] == pytest.approx(-100.0, rel=1e-6)  # descending at 100 m/s
    assert si[10] == pytest.approx(6.0, rel=1e-6)  # wind [m/s]

def test_pickle_clone_info_state_follows_the_simulation():
    env = gym.make("MarsParachute-v0")
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(np.zeros(1, np.float32))[4]["state"]["z_m"]
    b = clone.step(np.zeros(1, np.float32))[4]["state"]["z_m"]
    np.testing.assert_array_equal(a, b)

def test_vector_noisy_obs_match_single():
    venv = gym.make_vec("MarsParachute-v0", num_envs=2, navigation_noise=NOISE)
    obs, _ = venv.reset(seed=0)
    o1, _ = gym.make("MarsParachute-v0", navigation_noise=NOISE).reset(seed=1)
    np.testing.assert_array_equal(obs[1], o1)

def test_vector_reward_bit_identical():
    venv = gym.make_vec("MarsParachute-v0", num_envs=4, randomization="train")
    singles = [gym.make("MarsParachute-v0", randomization="train") for _ in range(4)]
    venv.reset(seed=100)
    for i, e in enumerate(singles):
        e.reset(seed=100 + i)
    acts = np.random.default_rng(0).uniform(-1, 1, (300, 4, 1)).astype(np.float32)
    bad = 0
    for a in acts:
        r = venv.step(a)[1]
        for i, e in enumerate(singles):
            bad += e.step(a[i])[1] != r[i]
    assert bad == 0

def test_time_limit_override_metrics_from_episode_metrics():
    env = gym.make("MarsParachute-v0", max_episode_steps=5)
    env.reset(seed=0)
    for _ in range(5):
        *_, truncated, info = env.step(np.zeros(1, np.float32))
    assert truncated and "miss_distance_m" not in info
    metrics = env.unwrapped.episode_metrics()
    assert metrics["miss_distance_m"] == pytest.approx(abs(info["state"]["y_m"][2]), rel=1e-9)
    assert metrics["is_success"] is False and metrics["numerical_failure"] is False

def test_dt_message_names_physics_dt_s():
    with pytest.raises(ValueError, match="physics_dt_s"):
        MarsParachuteEnv(physics_dt_s=0.02)

def test_string_physics_dt_is_value_error():
    with pytest.raises(ValueError):
        MarsParachuteEnv(physics_dt_s="0.01")

def test_vector_autoreset_reports_new_conditions():
    venv = gym.make_vec("MarsParachute-v0", num_envs=1, max_episode_steps=2)
    venv.reset(seed=0)
    venv.step(np.zeros((1, 1)))
    *_, infos = venv.step(np.zeros((1, 1)))
    assert infos["_conditions"][0] and "offset_m" in infos["conditions"][0]

def test_nominal_noise_depends_on_seed():
    env = MarsParachuteEnv(navigation_noise=NOISE)
    a, _ = env.reset(seed=1, options={"nominal": True})
    b, _ = env.reset(seed=2, options={"nominal": True})
    assert not np.array_equal(a, b)

def test_wrong_size_action_rejected():
    env = MarsParachuteEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.array([0.5, -3.0], np.float32))

def test_native_vec_env_honours_reset_options():
    venv = NativeVecEnv(2, seed=0)
    venv.set_options({"nominal": True, "offset_m": 300.0})
    obs = venv.reset()
    assert np.allclose(obs[:, 0], 0.3)


def test_a_refused_first_reset_leaves_gym_make_env_usable():
    """gymnasium's passive env checker (off for MarsParachute-v0) marked its first reset done
    before making it: after a refused first reset every step raised TypeError."""
    env = gym.make("MarsParachute-v0")
    with pytest.raises(ValueError, match="wind_speed_m_s"):
        env.reset(options={"wind_speed_m_s": 3.0})
    env.reset(seed=1)
    _, reward, *_ = env.step(np.zeros(1, np.float32))
    assert np.isfinite(reward)
    env.step(np.zeros(1, np.float32))


@pytest.mark.parametrize("seconds", ["-1", "0", "nan", "inf", "1e9"])
def test_bench_refuses_a_measuring_time_out_of_range(seconds, refused):
    from chute_env import bench

    err = refused(bench.main, ["--seconds", seconds, "--skip-env"])
    assert err.startswith("python -m chute_env.bench: error: --seconds must be in (0, 600]")
    assert len(err.strip().splitlines()) == 1


def test_a_measuring_time_shorter_than_one_call_still_measures_one(capsys):
    """--seconds 1e-9: each figure times at least one call (a rate of 0 divided the ratios)."""
    from chute_env import bench

    bench.main(["--seconds", "1e-9", "--skip-env"])
    rates = [float(line.split(":")[1].split()[0].replace(",", ""))
             for line in capsys.readouterr().out.splitlines() if "substeps/s" in line]
    assert len(rates) == 6 and all(rate > 0 for rate in rates)


@pytest.mark.parametrize("change, message", [
    ({"temp_lower_c": -273.0}, "MarsAtmosphere.temp_lower_c and temp_lower_slope_c_m make the "
                               "temperature -279.986 deg C at 7000 m, at or below absolute zero"),
    ({"temp_upper_slope_c_m": -0.02}, "MarsAtmosphere.temp_upper_c and temp_upper_slope_c_m "
                                      "make the temperature -433.4 deg C at 20500 m"),
    ({"temp_lower_c": -300.0}, "MarsAtmosphere.temp_lower_c and temp_lower_slope_c_m make the "
                               "temperature -300 deg C at 0 m"),
    ({"pressure_decay_1_m": 10.0}, "MarsAtmosphere.pressure_decay_1_m must be a number in "
                                   "[0, 0.001], got 10.0")], ids=repr)
def test_an_atmosphere_without_a_positive_density_is_refused_by_field(change, message):
    from dataclasses import replace

    from chute_env.params import MarsAtmosphere

    with pytest.raises(ValueError) as error:
        replace(MarsAtmosphere(), **change)
    assert str(error.value).startswith(message)


@pytest.mark.parametrize("key", ["gust", "turbulence", "dispersion", "thrusters", "navigation",
                                 "vertical_wind", "offset_m", "noise_seed", "nominal"])
@pytest.mark.parametrize("container", [list, dict])
def test_hostile_nesting_is_refused_by_name_not_by_the_stack(key, container):
    """A 5000-deep nesting in any reset option: a ValueError naming the key path, where the
    messages' reprs exhausted the interpreter's stack (RecursionError)."""
    deep: list | dict = container()
    inner = deep
    for _ in range(5000):
        nested = container()
        if isinstance(inner, dict):
            inner["x"] = nested
        else:
            inner.append(nested)
        inner = nested
    env = gym.make("MarsParachute-v0")
    with pytest.raises(ValueError, match=rf"options\.{key}.*nested more than"):
        env.reset(options={key: deep})
    env.close()


@pytest.mark.parametrize("component, change, message", [
    ("parachute", {"kcl_1_rad": "1"}, "Parachute.kcl_1_rad must be a finite number, got '1'"),
    ("parachute", {"kcm_1_rad": None}, "Parachute.kcm_1_rad must be a finite number, got None"),
    ("atmosphere", {"temp_upper_c": "1"},
     "MarsAtmosphere.temp_upper_c must be a finite number, got '1'")], ids=repr)
def test_every_number_of_a_vehicle_component_is_checked(component, change, message):
    from dataclasses import replace

    from chute_env.params import Vehicle

    with pytest.raises(ValueError) as error:
        replace(getattr(Vehicle(), component), **change)
    assert str(error.value) == message


def test_a_vehicle_too_stiff_for_the_smallest_step_is_refused_not_flown():
    from dataclasses import replace

    from chute_env.params import Vehicle

    stiff = replace(Vehicle(), risers=replace(Vehicle().risers, stiffness_n_m=1e30))
    with pytest.raises(ValueError, match=r"^vehicle: its stiffest mode .* needs a physics step "
                                         r"of [0-9.e+-]+ s, below the smallest physics_dt_s "
                                         r"1e-06 s$"):
        gym.make("MarsParachute-v0", vehicle=stiff)


def test_a_refused_batch_of_actions_is_said_in_one_short_line():
    from chute_env.envs.vector import MarsParachuteVectorEnv

    venv = MarsParachuteVectorEnv(num_envs=64)
    venv.reset(seed=0)
    with pytest.raises(ValueError) as error:
        venv.step(np.full((64, 1), np.nan, np.float32))
    text = str(error.value)
    assert text.startswith("actions must be finite (values in [-1, 1], clipped), got array(")
    assert "\n" not in text and text.endswith("...") and len(text) < 200


@pytest.mark.parametrize("change, message", [
    ({"random_signs": "yes"}, "Randomization.random_signs must be True or False, got 'yes'"),
    ({"random_signs": None}, "Randomization.random_signs must be True or False, got None"),
    ({"offset_m": (np.float32(1), np.float32(2))},
     "Randomization.offset_m must be a (low, high) pair of Python numbers (int or float) with "
     "0 <= low <= high <= 5000")], ids=repr)
def test_a_randomization_says_what_it_takes(change, message):
    from dataclasses import replace

    from chute_env.conditions import Randomization

    with pytest.raises(ValueError) as error:
        replace(Randomization(), **change)
    assert str(error.value).startswith(message)
