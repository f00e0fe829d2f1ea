"""MarsParachute-v0, the single env: API checkers, determinism, pickling, spaces, options and
bad inputs, episode semantics and metrics, numerical-failure handling, and a long soak."""

from __future__ import annotations

import gc
import math
import pickle
import re
import tracemalloc
import warnings

import gymnasium as gym
import numpy as np
import pytest

import chute_env
from chute_env.conditions import PRESETS, Conditions
from chute_env.envs.mars_parachute import STATE_KEYS, MarsParachuteEnv
from chute_env.envs.spec import OBS_SCALE, RewardWeights
from chute_env.params import STANDARD_GRAVITY_M_S2
from chute_env.physics import kernel

ENV_ID = "MarsParachute-v0"
ZERO = np.zeros(1, dtype=np.float32)
NOISE = {"position_m": 5.0, "velocity_m_s": 0.5, "attitude_rad": 0.01, "rate_rad_s": 0.01}
TERM_NAMES = {"progress", "propellant", "attitude", "miss", "lateral_speed", "success"}
FINAL_KEYS = ("miss_distance_m", "lateral_speed_m_s", "impulse_n_s", "fuel_kg",
              "max_attitude_excursion_deg", "saturated_time_s", "is_success", "conditions")
ISP_S = 230.0
MAX_THRUST_N = 500.0
DT = 0.1  # default control period (10 Hz)
# Options that switch every wind input on: constant wind, shear, gust, Dryden turbulence.
WINDY = {"offset_m": -350.0, "wind_m_s": 12.0, "shear_m_s_per_km": 2.5,
         "gust": {"speed_m_s": -18.0, "top_m": 4200.0, "bottom_m": 3900.0, "ramp_m": 20.0},
         "turbulence": {"intensity_m_s": 3.0, "length_m": 80.0, "seed": 4242}}
SINE = {"offset_m": 600.0, "wind_m_s": -8.0,
        "gust": {"speed_m_s": 15.0, "top_m": 3000.0, "bottom_m": 2500.0, "ramp_m": 50.0},
        "turbulence": {"amplitude_m_s": 3.0, "omega_rad_s": 2.0, "phase_rad": 0.4}}


def physical(conditions: dict) -> dict:
    """The physical conditions (nominal: True keeps the drawn navigation-noise stream)."""
    return {k: v for k, v in conditions.items() if k != "noise_seed"}


STRESS = PRESETS["stress"]
NO_TURBULENCE = Conditions().to_dict()["turbulence"]  # every field present, zero, kind "none"


# --- helpers --------------------------------------------------------------------------------
def assert_identical(a, b, path="") -> None:
    """Recursive bit-for-bit equality of observations, infos, metrics and conditions."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            assert_identical(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            assert_identical(x, y, f"{path}[{k}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), path
        assert a.dtype == b.dtype and a.shape == b.shape, path
        assert a.tobytes() == b.tobytes(), path
    elif isinstance(a, (float, np.floating)):
        assert isinstance(b, (float, np.floating)), path
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), (path, a, b)
    else:
        assert type(a) is type(b) and a == b, (path, a, b)


def random_policy(seed: int):
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1.2, 1.2, size=1).astype(np.float32)


def constant(value: float):
    action = np.array([value], dtype=np.float32)
    return lambda obs: action


def run_episode(env, policy, seed=None, options=None, max_steps=10_000):
    """One episode: (reset obs, reset info, [(obs, reward, terminated, truncated, info), ...])."""
    first, info = env.reset(seed=seed, options=options)
    obs, steps = first, []
    for _ in range(max_steps):
        out = env.step(policy(obs))
        steps.append(out)
        obs = out[0]
        if out[2] or out[3]:
            break
    return first, info, steps


def run_episodes(env, policy, seed, options=None, episodes=1):
    """Consecutive episodes: the first reset is seeded, the later ones continue the stream."""
    return [run_episode(env, policy, seed if k == 0 else None, options) for k in range(episodes)]


def final(steps):
    return steps[-1][4]


def payload(info, key):
    return info["state"][key][2]


# --- API checkers -----------------------------------------------------------------------------
# Documented warning: "human" mode on a non-interactive matplotlib backend (chute_env.rendering,
# Renderer.show) warns once instead of opening a window; gymnasium's checker renders every
# declared render mode, and tests run headless.
DOCUMENTED_WARNINGS = (r"render_mode='human': matplotlib backend .* cannot open a window",)


def test_gymnasium_check_env_passes_without_warnings():
    import matplotlib

    matplotlib.use("Agg")  # never open a window, whatever display the machine has
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # includes the render check (rgb_array and human)
    env.close()
    unexpected = [str(w.message) for w in caught
                  if not any(re.search(p, str(w.message)) for p in DOCUMENTED_WARNINGS)]
    assert unexpected == []


def test_sb3_check_env_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ENV_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    assert [str(w.message) for w in caught] == []


def test_registration():
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps is None  # the env's own time limit, in seconds
    assert chute_env.TIME_LIMIT_S == 200.0
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, MarsParachuteEnv)
    assert env.observation_space == gym.spaces.Box(-10.0, 10.0, (10,), np.float32)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)


def test_docstring_has_gymnasium_sections_in_order():
    doc = MarsParachuteEnv.__doc__
    sections = ["Description", "Action Space", "Observation Space", "Rewards", "Starting State",
                "Episode End", "Arguments", "Version History"]
    positions = []
    for name in sections:
        match = re.search(rf"^\s*## {name}\s*$", doc, re.MULTILINE)
        assert match, f"missing section ## {name}"
        positions.append(match.start())
    assert positions == sorted(positions)


# --- determinism ------------------------------------------------------------------------------
@pytest.mark.parametrize("options", [None, WINDY, SINE], ids=["stress-draws", "dryden", "sine"])
def test_same_seed_gives_bit_identical_episodes(options):
    """Stress randomization and navigation noise on; every wind input on in the explicit cases."""
    runs = []
    for _ in range(2):
        env = gym.make(ENV_ID, randomization=STRESS, navigation_noise=NOISE)
        runs.append(run_episodes(env, random_policy(5), seed=123, options=options,
                                 episodes=3 if options is None else 1))
    (first, second) = runs
    for (obs_a, info_a, steps_a), (obs_b, info_b, steps_b) in zip(first, second):
        assert_identical(obs_a, obs_b)
        assert_identical(info_a, info_b)
        assert len(steps_a) == len(steps_b) > 100
        for a, b in zip(steps_a, steps_b):
            assert_identical(a[0], b[0])
            assert_identical(a[1], b[1])
            assert a[2:4] == b[2:4]
            assert_identical(a[4], b[4])  # state arrays, reward terms, final metrics
        assert "miss_distance_m" in final(steps_a)
    if options is not None:  # the explicit conditions are what the episode flew
        c = first[0][1]["conditions"]
        expected = Conditions.from_dict(options).to_dict()
        for key in options:
            assert c[key] == expected[key]


def test_stress_draws_switch_every_wind_input_on():
    """The stress draws used by the determinism and soak tests do exercise gusts, shear and
    both turbulence models (the draw does not depend on the policy, so this is cheap)."""
    env = MarsParachuteEnv(randomization=STRESS)
    seen = {"gust": 0, "shear": 0, "dryden": 0, "sine": 0}
    env.reset(seed=123)
    for _ in range(40):
        c = env.reset()[1]["conditions"]
        seen["gust"] += c["gust"]["kind"] == "band"
        seen["shear"] += c["shear_m_s_per_km"] != 0.0
        t = c["turbulence"]
        seen["dryden"] += t["kind"] == "dryden"
        seen["sine"] += t["kind"] == "sine"
        assert 5.0 <= abs(c["wind_m_s"]) <= 25.0
    assert all(n > 0 for n in seen.values()), seen


@pytest.mark.parametrize("seed", [-1, True, False, 1.5, "3", [1], np.float64(2.0)], ids=repr)
def test_a_reset_seed_that_is_no_int_from_zero_is_refused_in_our_words(seed):
    env = MarsParachuteEnv()
    with pytest.raises(ValueError) as error:
        env.reset(seed=seed)
    assert str(error.value) == f"seed must be None or an int >= 0, got {seed!r}"
    assert env.reset(seed=np.int64(7))[0].tobytes() == env.reset(seed=7)[0].tobytes()


def test_different_seeds_differ():
    env = MarsParachuteEnv(randomization=STRESS, navigation_noise=NOISE)
    obs_a, info_a, steps_a = run_episode(env, constant(0.3), seed=1)
    obs_b, info_b, steps_b = run_episode(env, constant(0.3), seed=2)
    assert info_a["conditions"] != info_b["conditions"]
    assert final(steps_a)["miss_distance_m"] != final(steps_b)["miss_distance_m"]
    assert not np.array_equal(steps_a[0][0], steps_b[0][0])
    # Only the navigation-noise stream differs: same physics, different observations.
    env = MarsParachuteEnv(randomization="nominal", navigation_noise=NOISE)
    _, _, steps_a = run_episode(env, constant(0.3), seed=0, options={"noise_seed": 1})
    _, _, steps_b = run_episode(env, constant(0.3), seed=0, options={"noise_seed": 2})
    assert [s[1] for s in steps_a] == [s[1] for s in steps_b]
    assert not np.array_equal(steps_a[10][0], steps_b[10][0])


def test_conditions_do_not_depend_on_the_policy():
    """Two very different policies on the same seed meet the same conditions, episode after
    episode, although their episodes end at different steps."""
    env_a = MarsParachuteEnv(randomization=STRESS, navigation_noise=NOISE)
    env_b = MarsParachuteEnv(randomization=STRESS, navigation_noise=NOISE)
    runs_a = run_episodes(env_a, constant(0.0), seed=77, episodes=4)
    runs_b = run_episodes(env_b, constant(-1.0), seed=77, episodes=4)
    lengths = []
    for (_, info_a, steps_a), (_, info_b, steps_b) in zip(runs_a, runs_b):
        assert_identical(info_a["conditions"], info_b["conditions"])
        assert_identical(final(steps_a)["conditions"], final(steps_b)["conditions"])
        lengths.append((len(steps_a), len(steps_b)))
    assert any(la != lb for la, lb in lengths)
    assert len({repr(r[1]["conditions"]) for r in runs_a}) == 4  # fresh draws every episode


# --- pickling ---------------------------------------------------------------------------------
def test_pickle_round_trip_continues_identically():
    env = gym.make(ENV_ID, randomization=STRESS, navigation_noise=NOISE)
    env.reset(seed=9, options=WINDY)
    policy = random_policy(3)
    for _ in range(7):
        env.step(policy(None))
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.core is not env.unwrapped.core
    actions = [policy(None) for _ in range(1500)]
    done_once = False
    for action in actions:
        a = env.step(action)
        b = clone.step(action)
        assert_identical(a[0], b[0])
        assert_identical(a[1], b[1])
        assert a[2:4] == b[2:4]
        assert_identical(a[4], b[4])
        assert_identical(env.unwrapped.state, clone.unwrapped.state)
        if a[2] or a[3]:
            if done_once:
                break
            done_once = True
            # the random stream survives the pickle: the next unseeded reset draws alike
            assert_identical(env.reset(), clone.reset())
    assert done_once


# --- spaces -----------------------------------------------------------------------------------
EXTREMES = {
    "stress-random": ({"randomization": STRESS, "navigation_noise": NOISE}, None, "random"),
    "stress-full-plus": ({"randomization": STRESS}, None, 1.0),
    "stress-full-minus": ({"randomization": STRESS, "observe_wind": True}, None, -1.0),
    "offset+5000-away": ({"randomization": "nominal"}, {"offset_m": 5000.0}, -1.0),
    "offset-5000-wind": ({"randomization": "nominal", "observe_wind": True},
                         {"offset_m": -5000.0, "wind_m_s": -40.0,
                          "gust": {"speed_m_s": -30.0, "top_m": 5000.0, "bottom_m": 2000.0,
                                   "ramp_m": 0.0}}, -1.0),
    "high-fast": ({"randomization": STRESS, "canopy_altitude_m": 20000.0,
                   "descent_speed_m_s": 500.0, "observe_wind": True}, None, 1.0),
}


@pytest.mark.parametrize("name", list(EXTREMES))
def test_observations_stay_in_the_space(name):
    kwargs, options, action = EXTREMES[name]
    env = MarsParachuteEnv(**kwargs)
    policy = random_policy(1) if action == "random" else constant(action)
    for seed in (0, 1):
        obs, info, steps = run_episode(env, policy, seed=seed, options=options)
        for o, r in [(obs, 0.0)] + [(s[0], s[1]) for s in steps]:
            assert o.dtype == np.float32 and o.shape == env.observation_space.shape
            assert np.all(np.isfinite(o))
            assert env.observation_space.contains(o)
            assert isinstance(r, float) and math.isfinite(r)
        assert steps[-1][2] and not steps[-1][3]  # reached the hand-over altitude


# --- reset options ----------------------------------------------------------------------------
def _nominal(**extra):
    return {"nominal": True, **extra}


def _force_point_altitude(env, info):
    """Altitude of the canopy force point, where the wind is sampled."""
    z, theta = info["state"]["z_m"][0], info["state"]["theta_rad"][0]
    return z - env.vehicle.cop_distance_m * math.sin(theta)


def test_option_nominal():
    env = MarsParachuteEnv(randomization="stress")
    _, info = env.reset(seed=4, options={"nominal": True})
    # every physical condition nominal; the navigation-noise stream stays the drawn one
    assert physical(info["conditions"]) == physical(Conditions().to_dict())
    _, drawn = env.reset(seed=4)
    assert drawn["conditions"] != Conditions().to_dict()
    # nominal=True with an explicit key: that key set, everything else nominal
    _, info = env.reset(seed=4, options=_nominal(wind_m_s=3.0))
    assert physical(info["conditions"]) == physical({**Conditions().to_dict(), "wind_m_s": 3.0})
    # without nominal, the other conditions stay as drawn
    _, info = env.reset(seed=4, options={"wind_m_s": 3.0})
    assert info["conditions"] == {**drawn["conditions"], "wind_m_s": 3.0}


def test_option_offset():
    env = MarsParachuteEnv()
    obs, info = env.reset(seed=0, options=_nominal(offset_m=-750))
    assert info["conditions"]["offset_m"] == -750.0
    assert isinstance(info["conditions"]["offset_m"], float)
    np.testing.assert_array_equal(info["state"]["y_m"], [-750.0] * 3)
    assert obs[0] == np.float32(-0.75)


def test_option_constant_wind():
    env = MarsParachuteEnv()
    _, info, steps = run_episode(env, constant(0.0), seed=0, options=_nominal(wind_m_s=-7.5))
    assert info["conditions"]["wind_m_s"] == -7.5
    assert info["wind_m_s"] == -7.5
    assert all(s[4]["wind_m_s"] == -7.5 for s in steps)


def test_option_shear():
    """Wind grows linearly with altitude above the hand-over altitude (within the range the env
    can currently build: see the shear bug in _stress_randomization)."""
    env = MarsParachuteEnv()
    opts = _nominal(shear_m_s_per_km=2.5)
    _, info, steps = run_episode(env, constant(0.0), seed=0, options=opts)
    assert info["conditions"]["shear_m_s_per_km"] == 2.5
    for i in [info] + [s[4] for s in steps]:
        expected = 2.5 * (_force_point_altitude(env, i) - 1000.0) / 1000.0
        assert i["wind_m_s"] == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert info["wind_m_s"] == pytest.approx(12.5 + 2.5 * env.vehicle.cop_distance_m / 1000)


def test_option_gust():
    gust = {"speed_m_s": -15.0, "top_m": 3400.0, "bottom_m": 3000.0, "ramp_m": 50}
    env = MarsParachuteEnv()
    _, info, steps = run_episode(env, constant(0.0), seed=0, options=_nominal(gust=gust))
    assert info["conditions"]["gust"] == {"kind": "band", **gust, "ramp_m": 50.0}
    winds, inside = [], 0
    for i in [info] + [s[4] for s in steps]:
        z = _force_point_altitude(env, i)
        expected = 0.0
        if 3000.0 <= z <= 3400.0:
            expected = -15.0 * min(min(3400.0 - z, z - 3000.0) / 50.0, 1.0)
            inside += 1
        assert i["wind_m_s"] == pytest.approx(expected, abs=1e-9)
        winds.append(i["wind_m_s"])
    assert inside > 3 and min(winds) == -15.0 and max(winds) == 0.0
    # a gust band around the start altitude is felt at once
    _, info = env.reset(options=_nominal(gust={"speed_m_s": 12.0, "top_m": 7000.0,
                                               "bottom_m": 5500.0, "ramp_m": 10.0}))
    assert info["wind_m_s"] == 12.0


def test_option_sinusoidal_turbulence():
    sine = {"amplitude_m_s": 3.0, "omega_rad_s": 2.0, "phase_rad": 0.4}
    env = MarsParachuteEnv()
    _, info, steps = run_episode(env, constant(0.0), seed=0, options=_nominal(turbulence=sine))
    assert info["conditions"]["turbulence"] == {**NO_TURBULENCE, "kind": "sine", **sine}
    for i in [info] + [s[4] for s in steps]:
        assert i["wind_m_s"] == pytest.approx(3.0 * math.sin(2.0 * i["t_s"] + 0.4), abs=1e-9)
    # phase defaults to 0
    _, info = env.reset(options=_nominal(turbulence={"amplitude_m_s": 1, "omega_rad_s": 1}))
    assert info["conditions"]["turbulence"] == {**NO_TURBULENCE, "kind": "sine",
                                                "amplitude_m_s": 1.0, "omega_rad_s": 1.0}
    assert info["wind_m_s"] == 0.0


def _winds(env, seed, options, n=400):
    _, info = env.reset(seed=seed, options=options)
    winds = [info["wind_m_s"]]
    for _ in range(n):
        winds.append(env.step(ZERO)[4]["wind_m_s"])
    return np.array(winds)


def test_option_dryden_turbulence_is_replayable_by_its_seed():
    dryden = {"intensity_m_s": 2.0, "length_m": 100.0, "seed": 17}
    env = MarsParachuteEnv()
    _, info = env.reset(seed=0, options=_nominal(turbulence=dryden))
    assert info["conditions"]["turbulence"] == {**NO_TURBULENCE, "kind": "dryden", **dryden}
    a = _winds(env, 0, _nominal(turbulence=dryden))
    b = _winds(env, 99, _nominal(turbulence=dryden))  # another episode seed: same field
    c = _winds(env, 0, _nominal(turbulence={**dryden, "seed": 18}))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    for w in (a, c):
        assert 0.5 * 2.0 < np.std(w) < 1.5 * 2.0
    calm = _winds(env, 0, _nominal(turbulence={**dryden, "intensity_m_s": 0.0}), n=20)
    np.testing.assert_array_equal(calm, 0.0)


def test_option_dispersion():
    env = MarsParachuteEnv()
    base = run_episode(env, constant(0.5), seed=0, options=_nominal())[2]
    _, info, _ = run_episode(env, constant(0.5), seed=0, options=_nominal(dispersion={"mass": 1.2}))
    assert info["conditions"]["dispersion"] == {"density": 1.0, "drag": 1.0, "mass": 1.2,
                                                "thrust": 1.0, "isp": 1.0}
    lengths = {}
    for name in ("density", "drag", "mass"):
        steps = run_episode(env, constant(0.5), seed=0,
                            options=_nominal(dispersion={name: 1.2}))[2]
        lengths[name] = len(steps)
    assert lengths["density"] > len(base) and lengths["drag"] > len(base)  # slower descent
    assert lengths["mass"] < len(base)  # heavier: faster descent
    steps = run_episode(env, constant(0.5), seed=0,
                        options=_nominal(dispersion={"thrust": 0.8, "isp": 1.1}))[2]
    assert steps[0][4]["thrust_n"] == pytest.approx(0.5 * 0.8 * MAX_THRUST_N)
    f = final(steps)
    assert f["impulse_n_s"] == pytest.approx(len(steps) * DT * 0.5 * 0.8 * MAX_THRUST_N)
    assert f["fuel_kg"] == pytest.approx(
        f["impulse_n_s"] / (ISP_S * 1.1 * STANDARD_GRAVITY_M_S2), rel=1e-12)


def test_option_noise_seed():
    env = MarsParachuteEnv(randomization="nominal", navigation_noise=NOISE)
    clean = MarsParachuteEnv(randomization="nominal")
    opts = {"noise_seed": 11, "offset_m": 200.0}
    _, info, steps_a = run_episode(env, constant(0.2), seed=0, options=opts)
    assert info["conditions"]["noise_seed"] == 11
    _, _, steps_b = run_episode(env, constant(0.2), seed=5, options=opts)  # other episode seed
    for a, b in zip(steps_a, steps_b):
        assert_identical(a[0], b[0])
    # the noise is added before scaling with the documented 1-sigma per quantity
    _, _, steps_c = run_episode(clean, constant(0.2), seed=0, options=opts)
    diff = np.array([a[0] - c[0] for a, c in zip(steps_a, steps_c)], dtype=np.float64)
    diff *= OBS_SCALE
    sigma = np.array([5.0, 0.5, 5.0, 0.5] + [0.01] * 3 + [0.01] * 3)
    np.testing.assert_allclose(diff.std(axis=0), sigma, rtol=0.15)
    assert np.all(np.abs(diff.mean(axis=0)) < 0.2 * sigma)
    # the noise never changes the physics
    assert [a[1] for a in steps_a] == [c[1] for c in steps_c]
    assert [a[4]["state"]["y_m"][2] for a in steps_a] == [c[4]["state"]["y_m"][2]
                                                          for c in steps_c]


BAD_OPTIONS = [
    ({"ofset_m": 1.0}, "ofset_m"),
    ({"offset_m": 5000.1}, "offset_m"),
    ({"offset_m": float("nan")}, "offset_m"),
    ({"offset_m": "10"}, "offset_m"),
    ({"offset_m": True}, "offset_m"),
    ({"wind_m_s": -40.5}, "wind_m_s"),
    ({"wind_m_s": float("inf")}, "wind_m_s"),
    ({"shear_m_s_per_km": 31.0}, "shear_m_s_per_km"),
    ({"gust": {"speed_m_s": 10.0}}, "gust"),
    ({"gust": {"speed_m_s": 10.0, "top_m": 3000.0, "bottom_m": 2000.0, "ramp_m": 5.0,
               "width_m": 1.0}}, "gust"),
    ({"gust": {"speed_m_s": 100.0, "top_m": 3000.0, "bottom_m": 2000.0, "ramp_m": 5.0}}, "gust"),
    ({"gust": {"speed_m_s": 10.0, "top_m": 1000.0, "bottom_m": 2000.0, "ramp_m": 5.0}}, "gust"),
    ({"gust": {"speed_m_s": 10.0, "top_m": 2100.0, "bottom_m": 2000.0, "ramp_m": 80.0}}, "gust"),
    ({"gust": 5.0}, "gust"),
    ({"turbulence": {"amplitude_m_s": 40.0, "omega_rad_s": 1.0}}, "turbulence"),
    ({"turbulence": {"amplitude_m_s": 1.0, "omega_rad_s": -1.0}}, "turbulence"),
    ({"turbulence": {"amplitude_m_s": 1.0}}, "turbulence"),
    ({"turbulence": {"amplitude_m_s": 1.0, "omega_rad_s": 1.0, "seed": 3}}, "turbulence"),
    ({"turbulence": {"intensity_m_s": 1.0, "length_m": 100.0}}, "turbulence"),
    ({"turbulence": {"intensity_m_s": 1.0, "length_m": 100.0, "seed": -1}}, "turbulence"),
    ({"turbulence": {"intensity_m_s": 1.0, "length_m": 100.0, "seed": 1.5}}, "turbulence"),
    ({"turbulence": {"intensity_m_s": 1.0, "length_m": 1.0, "seed": 1}}, "turbulence"),
    ({"turbulence": {"intensity_m_s": 25.0, "length_m": 100.0, "seed": 1}}, "turbulence"),
    ({"turbulence": "dryden"}, "turbulence"),
    ({"dispersion": {"density": 2.0}}, "dispersion"),
    ({"dispersion": {"mass": 0.1}}, "dispersion"),
    ({"dispersion": {"gravity": 1.0}}, "dispersion"),
    ({"dispersion": 1.0}, "dispersion"),
    ({"noise_seed": -1}, "noise_seed"),
    ({"noise_seed": 2**31}, "noise_seed"),
    ({"noise_seed": 1.5}, "noise_seed"),
    ({"nominal": "yes"}, "nominal"),
    # nested fields are checked exactly like top-level ones: no strings, no bools
    ({"gust": {"speed_m_s": "20", "top_m": 3000.0, "bottom_m": 2000.0, "ramp_m": 5.0}},
     "gust.speed_m_s"),
    ({"gust": {"speed_m_s": 10.0, "top_m": True, "bottom_m": 2000.0, "ramp_m": 5.0}},
     "gust.top_m"),
    ({"gust": {"kind": "storm"}}, "gust.kind"),
    ({"gust": {"kind": "none", "speed_m_s": 3.0}}, "gust.speed_m_s"),
    ({"turbulence": {"amplitude_m_s": "1", "omega_rad_s": 1.0}}, "turbulence.amplitude_m_s"),
    ({"turbulence": {"intensity_m_s": 1.0, "length_m": 100.0, "seed": True}}, "turbulence.seed"),
    ({"turbulence": {"kind": "sine", "amplitude_m_s": 1.0, "omega_rad_s": 1.0,
                     "intensity_m_s": 2.0}}, "turbulence.intensity_m_s"),
    ({"dispersion": {"mass": "1.1"}}, "dispersion.mass"),
    ({"dispersion": {"drag": False}}, "dispersion.drag"),
]


@pytest.mark.parametrize("options,key", BAD_OPTIONS, ids=[f"{k}-{i}" for i, (_, k)
                                                           in enumerate(BAD_OPTIONS)])
def test_bad_options_raise_value_error_naming_the_key(options, key):
    env = MarsParachuteEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape(key)):
        env.reset(options=options)
    # the env is still usable after a rejected reset
    _, info = env.reset(seed=0, options={"nominal": True})
    assert physical(info["conditions"]) == physical(Conditions().to_dict())
    assert not env.step(ZERO)[2]


def test_options_must_be_a_dict():
    env = MarsParachuteEnv()
    with pytest.raises(ValueError, match="options"):
        env.reset(options=[("offset_m", 1.0)])


# --- actions ----------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises(bad):
    for env in (MarsParachuteEnv(), gym.make(ENV_ID)):
        env.reset(seed=0)
        with pytest.raises(ValueError, match="action"):
            env.step(np.array([bad], dtype=np.float32))
        with pytest.raises(ValueError, match="action"):
            env.step([bad])


@pytest.mark.parametrize("big,limit", [(5.0, 1.0), (-7.0, -1.0)])
def test_out_of_range_actions_are_clipped(big, limit):
    runs = []
    for value in (big, limit):
        env = MarsParachuteEnv(randomization=STRESS)
        runs.append(run_episode(env, constant(value), seed=3)[2])
    assert len(runs[0]) == len(runs[1])
    for a, b in zip(*runs):
        assert_identical(a[0], b[0])
        assert_identical(a[1], b[1])
        assert_identical(a[4], b[4])
    f = final(runs[0])
    assert f["saturated_time_s"] == pytest.approx(len(runs[0]) * DT)
    assert abs(runs[0][0][4]["thrust_n"]) == pytest.approx(
        MAX_THRUST_N * f["conditions"]["dispersion"]["thrust"])


# --- constructor ------------------------------------------------------------------------------
BAD_KWARGS = [
    ({"control_rate_hz": 0}, "control_rate_hz"),
    ({"control_rate_hz": -10.0}, "control_rate_hz"),
    ({"control_rate_hz": float("nan")}, "control_rate_hz"),
    ({"randomization": "hurricane"}, "randomization"),
    ({"reward_weights": {"progres": 1.0}}, "reward_weights"),
    ({"reward_weights": {"miss": -1.0}}, "reward_weights.miss"),
    ({"reward_weights": {"miss": 1e308}},
     "reward_weights.miss must be a number in [0, 1000000], got 1e+308"),
    ({"reward_weights": {"propellant": 1.0000001e6}},
     "reward_weights.propellant must be a number in [0, 1000000], got 1000000.1"),
    ({"reward_weights": {"attitude": float("inf")}},
     "reward_weights.attitude must be a number in [0, 1000000], got inf"),
    ({"reward_weights": {"success": float("nan")}},
     "reward_weights.success must be a number in [0, 1000000], got nan"),
    ({"reward_weights": {"progress": "1"}},
     "reward_weights.progress must be a number in [0, 1000000], got '1'"),
    ({"reward_weights": {"lateral_speed": [1.0]}},
     "reward_weights.lateral_speed must be a number in [0, 1000000], got [1.0]"),
    ({"reward_weights": {"miss": True}},
     "reward_weights.miss must be a number in [0, 1000000], got True"),
    ({"reward_weights": 3}, "reward_weights"),
    ({"navigation_noise": {"position_m": -1.0}}, "navigation_noise.position_m"),
    ({"navigation_noise": {"rate_rad_s": float("nan")}}, "navigation_noise.rate_rad_s"),
    ({"navigation_noise": {"altitude_m": 1.0}}, "navigation_noise"),
    ({"physics_dt_s": 0.03}, "physics_dt_s"),  # 0.1 s / 0.03 s is not an integer
    ({"physics_dt_s": 0.0}, "physics_dt_s"),
    ({"physics_dt_s": -0.01}, "physics_dt_s"),
    ({"physics_dt_s": float("nan")}, "physics_dt_s"),
    # divides 0.1 s but is beyond 0.28 x the RK4 stability limit (0.00646 s)
    ({"physics_dt_s": 0.02}, "physics_dt_s"),
    ({"physics_dt_s": 0.1 / 6}, "physics_dt_s"),
    ({"physics_dt_s": 0.1 / 15}, "physics_dt_s"),
    ({"render_mode": "ansi"}, "render_mode"),
    ({"observe_wind": 1}, "observe_wind"),
    ({"canopy_altitude_m": 500.0}, "canopy_altitude_m"),
    ({"descent_speed_m_s": -1.0}, "descent_speed_m_s"),
    ({"descent_speed_m_s": 80.0}, "descent_speed_m_s"),  # below the terminal speed, 82.7 m/s
    ({"handover_altitude_m": 5950.0}, "handover_altitude_m"),
    ({"success_radius_m": -1.0}, "success_radius_m"),
]


# gym.make warns about an undeclared render_mode before the env itself rejects it
@pytest.mark.filterwarnings("ignore:.*render_mode.*:UserWarning")
@pytest.mark.parametrize("kwargs,field", BAD_KWARGS,
                         ids=[f"{f}-{i}" for i, (_, f) in enumerate(BAD_KWARGS)])
def test_bad_constructor_arguments_raise_value_error_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        MarsParachuteEnv(**kwargs)
    with pytest.raises(ValueError, match=re.escape(field)):
        gym.make(ENV_ID, **kwargs)


def test_physics_dt_at_the_stability_margin_is_accepted():
    env = MarsParachuteEnv(physics_dt_s=0.1 / 16)  # 0.27 x the limit
    assert env.physics_substeps == 16
    steps = run_episode(env, constant(0.0), seed=0, options={"nominal": True})[2]
    assert steps[-1][2] and final(steps)["miss_distance_m"] < 1e-6


# --- episode semantics ------------------------------------------------------------------------
def test_nominal_zero_action_episode():
    env = gym.make(ENV_ID)
    obs, info, steps = run_episode(env, constant(0.0), seed=0, options={"nominal": True})
    assert physical(info["conditions"]) == physical(Conditions().to_dict())
    terminated, truncated = steps[-1][2], steps[-1][3]
    assert terminated and not truncated
    assert not any(s[2] or s[3] for s in steps[:-1])
    f = final(steps)
    assert 60.0 <= f["t_s"] <= 70.0
    assert f["t_s"] == pytest.approx(len(steps) * DT)
    assert payload(f, "z_m") <= 1000.0 < payload(steps[-2][4], "z_m")
    for key in FINAL_KEYS:
        assert key in f, key
    assert f["miss_distance_m"] == pytest.approx(0.0, abs=1e-6)
    assert f["lateral_speed_m_s"] == pytest.approx(0.0, abs=1e-6)
    assert f["is_success"] is True
    assert f["numerical_failure"] is False
    assert f["impulse_n_s"] == 0.0 and f["fuel_kg"] == 0.0 and f["saturated_time_s"] == 0.0
    assert f["max_attitude_excursion_deg"].shape == (3,)
    np.testing.assert_allclose(f["max_attitude_excursion_deg"], 0.0, atol=1e-6)
    assert physical(f["conditions"]) == physical(Conditions().to_dict())
    for s in steps[:-1]:  # the final metrics only at the end
        assert "miss_distance_m" not in s[4]
    assert f["reward_terms"]["success"] == 1.0
    assert sum(s[1] for s in steps) == pytest.approx(1.0, abs=1e-6)


def test_offset_without_thrust_misses_by_the_offset():
    env = MarsParachuteEnv()
    _, _, steps = run_episode(env, constant(0.0), seed=0, options=_nominal(offset_m=500.0))
    f = final(steps)
    assert steps[-1][2]
    assert f["miss_distance_m"] == pytest.approx(500.0, abs=1e-6)
    assert f["is_success"] is False
    assert f["reward_terms"]["success"] == 0.0
    assert all(s[4]["state"]["y_m"] == pytest.approx([500.0] * 3, abs=1e-6) for s in steps)


def test_positive_action_pushes_toward_plus_y():
    env = MarsParachuteEnv()
    runs = {v: run_episode(env, constant(v), seed=0, options=_nominal())[2] for v in (-0.5, 0, 0.5)}
    n = min(len(r) for r in runs.values())
    for k in range(n):
        ys = [runs[v][k][4]["state"]["y_m"] for v in (-0.5, 0, 0.5)]
        assert ys[0][1] < ys[1][1] < ys[2][1]  # backshell, where the thrust acts
        assert ys[0][2] < ys[1][2] < ys[2][2]  # payload
    assert payload(final(runs[0.5]), "y_m") > 100.0
    # a thrust toward the target reduces the miss
    toward = run_episode(env, constant(-0.5), seed=0, options=_nominal(offset_m=500.0))[2]
    assert final(toward)["miss_distance_m"] < 400.0


def test_fuel_impulse_and_saturation_bookkeeping():
    pattern = [1.0, 0.25, -1.0, -0.5, 0.0, 3.0]  # 3.0 is clipped to 1.0 (saturated)
    env = MarsParachuteEnv(randomization=STRESS)
    _, info = env.reset(seed=21)
    steps = []
    k = 0
    while True:
        steps.append(env.step(np.array([pattern[k % len(pattern)]], dtype=np.float32)))
        k += 1
        if steps[-1][2] or steps[-1][3]:
            break
    c = info["conditions"]["dispersion"]
    max_thrust = MAX_THRUST_N * c["thrust"]
    for j, s in enumerate(steps):
        a = min(pattern[j % len(pattern)], 1.0)
        assert s[4]["thrust_n"] == pytest.approx(a * max_thrust, rel=1e-6)
    f = final(steps)
    impulse = sum(abs(s[4]["thrust_n"]) * DT for s in steps)
    assert f["impulse_n_s"] == pytest.approx(impulse, rel=1e-12)
    assert f["fuel_kg"] == pytest.approx(
        f["impulse_n_s"] / (ISP_S * c["isp"] * STANDARD_GRAVITY_M_S2), rel=1e-12)
    saturated = sum(abs(min(pattern[j % len(pattern)], 1.0)) >= 1.0 for j in range(len(steps)))
    assert f["saturated_time_s"] == pytest.approx(saturated * DT)
    # the propellant term charges every step's fuel
    w = RewardWeights().propellant
    total = sum(s[4]["reward_terms"]["propellant"] for s in steps)
    assert total == pytest.approx(-w * f["fuel_kg"], rel=1e-9)
    exc = f["max_attitude_excursion_deg"]
    assert exc.shape == (3,) and np.all(exc > 0.0) and f["payload_excursion_deg"] == exc[2]


def test_info_at_every_step():
    env = MarsParachuteEnv(randomization=STRESS)
    _, info, steps = run_episode(env, random_policy(2), seed=8)
    infos = [info] + [s[4] for s in steps]
    assert "conditions" in info
    for k, i in enumerate(infos):
        for key in ("state", "t_s", "thrust_n", "wind_m_s"):
            assert key in i, (k, key)
        assert set(i["state"]) == set(STATE_KEYS)
        for key in STATE_KEYS:
            assert i["state"][key].shape == (3,) and np.all(np.isfinite(i["state"][key]))
        assert i["t_s"] == pytest.approx(k * DT)
        assert math.isfinite(i["thrust_n"]) and math.isfinite(i["wind_m_s"])
        if k:
            assert set(i["reward_terms"]) == TERM_NAMES
    assert info["thrust_n"] == 0.0
    # info["state"] is a snapshot, not a view that later steps overwrite
    first = infos[1]["state"]["z_m"].copy()
    np.testing.assert_array_equal(infos[1]["state"]["z_m"], first)
    assert not np.array_equal(infos[1]["state"]["z_m"], infos[2]["state"]["z_m"])


def test_reward_is_the_sum_of_the_documented_terms():
    weights = RewardWeights()
    env = MarsParachuteEnv(randomization=STRESS)
    for seed in (0, 1):
        _, info, steps = run_episode(env, random_policy(seed), seed=seed)
        isp = ISP_S * info["conditions"]["dispersion"]["isp"]
        for s in steps:
            terms = s[4]["reward_terms"]
            assert set(terms) == TERM_NAMES
            assert s[1] == sum(terms.values())
            assert terms["propellant"] == pytest.approx(
                -weights.propellant * abs(s[4]["thrust_n"]) * DT / (isp * STANDARD_GRAVITY_M_S2))
            assert terms["attitude"] <= 0.0
        for s in steps[:-1]:
            t = s[4]["reward_terms"]
            assert t["miss"] == 0.0 and t["lateral_speed"] == 0.0 and t["success"] == 0.0
        f = final(steps)
        t = f["reward_terms"]
        assert t["miss"] == pytest.approx(-weights.miss * f["miss_distance_m"] / 100.0)
        assert t["lateral_speed"] == pytest.approx(
            -weights.lateral_speed * abs(f["lateral_speed_m_s"]))
        assert t["success"] == weights.success * f["is_success"]
        assert f["is_success"] == (f["miss_distance_m"] <= 100.0)


def test_reward_weights_scale_their_terms():
    custom = {"progress": 2.0, "miss": 3.0, "lateral_speed": 0.5, "success": 4.0,
              "propellant": 1.0, "attitude": 0.2}
    default = RewardWeights().to_dict()
    successes = set()
    # a stress episode (a miss) and a calm one flown into the success radius
    for options, scale in ((None, 1.0), ({"nominal": True, "offset_m": 60.0}, 0.05)):
        runs = []
        for weights in (None, custom, RewardWeights(**custom)):
            env = MarsParachuteEnv(randomization=STRESS, reward_weights=weights)
            policy = random_policy(4)
            runs.append(run_episode(env, lambda o, s=scale, p=policy: s * p(o), seed=30,
                                    options=options)[2])
        base, scaled, scaled_dataclass = runs
        successes.add(final(base)["is_success"])
        for a, b, c in zip(base, scaled, scaled_dataclass):
            assert_identical(b[4]["reward_terms"], c[4]["reward_terms"])
            for name in TERM_NAMES:
                ratio = custom[name] / default[name]
                assert b[4]["reward_terms"][name] == pytest.approx(
                    ratio * a[4]["reward_terms"][name], rel=1e-12, abs=1e-15)
    assert successes == {False, True}  # every terminal term exercised


def test_the_largest_reward_weights_keep_every_reward_finite():
    from chute_env.envs.spec import MAX_REWARD_WEIGHT

    weights = dict.fromkeys(RewardWeights().to_dict(), MAX_REWARD_WEIGHT)
    env = MarsParachuteEnv(randomization=STRESS, reward_weights=weights)
    _, _, steps = run_episode(env, random_policy(5), seed=5)
    rewards = [step[1] for step in steps]
    assert all(math.isfinite(r) for r in rewards) and min(rewards) < -1e6


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_progress_terms_telescope(seed):
    weight = 2.5
    env = MarsParachuteEnv(randomization=STRESS, reward_weights={"progress": weight})
    _, info, steps = run_episode(env, random_policy(seed), seed=seed)
    f = final(steps)
    total = sum(s[4]["reward_terms"]["progress"] for s in steps)
    expected = (abs(info["conditions"]["offset_m"]) - f["miss_distance_m"]) / 100.0 * weight
    assert total == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_time_limit_truncates():
    env = gym.make(ENV_ID, max_episode_steps=5)
    env.reset(seed=0)
    for k in range(1, 6):
        _, reward, terminated, truncated, info = env.step(ZERO)
        assert not terminated
        assert truncated == (k == 5)
        assert math.isfinite(reward)
    env.reset()
    assert not env.step(ZERO)[3]


@pytest.mark.parametrize("rate_hz", [10.0, 40.0, 100.0])
def test_time_limit_is_a_time_at_every_rate(rate_hz):
    """The default limit (200 s) covers a descent at any control rate; a shorter time_limit_s
    truncates at that time, with the final metrics in the last info."""
    env = gym.make(ENV_ID, randomization="nominal", control_rate_hz=rate_hz)
    _, _, steps = run_episode(env, constant(0.0), seed=0, options={"nominal": True})
    assert steps[-1][2] and not steps[-1][3]  # reached the hand-over altitude
    assert final(steps)["descent_time_s"] == pytest.approx(len(steps) / rate_hz)
    short = gym.make(ENV_ID, randomization="nominal", control_rate_hz=rate_hz, time_limit_s=2.0)
    _, _, steps = run_episode(short, constant(0.0), seed=0, options={"nominal": True})
    assert len(steps) == round(2.0 * rate_hz) and steps[-1][3] and not steps[-1][2]
    assert "miss_distance_m" in steps[-1][4] and math.isfinite(steps[-1][4]["fuel_kg"])


@pytest.mark.parametrize("kwargs, name", [
    ({"time_limit_s": 0.0}, "time_limit_s"), ({"time_limit_s": float("nan")}, "time_limit_s"),
    ({"time_limit_s": True}, "time_limit_s"), ({"time_limit_s": 1e5}, "time_limit_s"),
    ({"time_limit_s": "200"}, "time_limit_s")])
def test_bad_time_limits_are_refused(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MarsParachuteEnv(**kwargs)


@pytest.mark.parametrize("steps", [0, -3, 2.5, True, "7"])
def test_vector_env_refuses_step_limits_that_cannot_work(steps):
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=steps)


def test_state_machine_step_needs_an_episode_under_way():
    """step() before the first reset and after an episode ended is an error, never a descent
    below the hand-over altitude that keeps earning the success bonus."""
    env = MarsParachuteEnv(randomization="nominal")
    with pytest.raises(gym.error.ResetNeeded):
        env.step(ZERO)
    _, _, steps = run_episode(env, constant(0.0), seed=0, options={"nominal": True})
    assert steps[-1][2]
    for _ in range(2):
        with pytest.raises(gym.error.ResetNeeded):
            env.step(ZERO)
    env.reset(seed=1)
    assert not env.step(ZERO)[2]  # a reset starts the next one
    vector = gym.make_vec(ENV_ID, num_envs=2)
    with pytest.raises(gym.error.ResetNeeded):
        vector.step(np.zeros((2, 1), np.float32))
    with pytest.raises(gym.error.ResetNeeded):
        vector.unwrapped.reset_at(0)


def test_info_conditions_are_the_callers_copy():
    """Changing what reset() returned changes nothing of the episode's record."""
    env = MarsParachuteEnv(randomization="stress")
    _, info = env.reset(seed=3)
    before = env.conditions
    info["conditions"]["offset_m"] = 1e9
    info["conditions"]["gust"]["speed_m_s"] = 99.0
    info["conditions"]["dispersion"]["mass"] = 0.0
    assert env.conditions == before and env.conditions.to_dict() != info["conditions"]
    assert env.episode_metrics()["conditions"] == before.to_dict()
    with pytest.raises(AttributeError):
        env.conditions.offset_m = 0.0  # the record is frozen


def test_stability_analysis_runs_once_per_vehicle():
    from chute_env.simulator import stable_step_limit_s

    stable_step_limit_s.cache_clear()
    gym.make_vec(ENV_ID, num_envs=8)
    MarsParachuteEnv()
    info = stable_step_limit_s.cache_info()
    assert info.misses == 1 and info.hits >= 1


def test_constant_wind_drifts_toward_plus_y():
    env = MarsParachuteEnv()
    _, _, steps = run_episode(env, constant(0.0), seed=0, options=_nominal(wind_m_s=10.0))
    f = final(steps)
    assert steps[-1][2]
    assert payload(f, "y_m") > 200.0
    assert f["miss_distance_m"] == pytest.approx(payload(f, "y_m"), rel=0.01)
    assert f["lateral_speed_m_s"] > 0.0
    _, _, steps = run_episode(env, constant(0.0), seed=0, options=_nominal(wind_m_s=-10.0))
    assert payload(final(steps), "y_m") < -200.0


def test_observe_wind_adds_the_scaled_wind():
    env = gym.make(ENV_ID, observe_wind=True, randomization=STRESS)
    assert env.observation_space.shape == (11,)
    obs, info = env.reset(seed=0, options=_nominal(wind_m_s=10.0))
    assert obs.shape == (11,) and obs[10] == np.float32(0.5)
    obs, info, steps = run_episode(env, random_policy(0), seed=5)
    assert obs.shape == (11,) and obs[10] == np.float32(info["wind_m_s"] / 20.0)
    for s in steps:
        assert s[0][10] == np.float32(s[4]["wind_m_s"] / 20.0)
    plain = MarsParachuteEnv(randomization=STRESS)
    o_plain, _ = plain.reset(seed=5)
    np.testing.assert_array_equal(o_plain, obs[:10])


def test_observation_is_the_scaled_payload_state():
    env = MarsParachuteEnv(randomization=STRESS)
    _, _, steps = run_episode(env, random_policy(6), seed=6)
    for obs, *_, info in steps[:-1]:
        s = info["state"]
        expected = [s["y_m"][2] / 1000, s["vy_m_s"][2] / 20, (s["z_m"][2] - 1000) / 5000,
                    s["vz_m_s"][2] / 100, *((s["theta_rad"] + math.pi / 2) / 0.5),
                    *(s["omega_rad_s"] / 2)]
        np.testing.assert_allclose(obs, np.clip(expected, -10, 10), rtol=1e-6, atol=1e-6)


# --- numerical failure ------------------------------------------------------------------------
def _check_failure_step(env, obs, reward, terminated, truncated, info):
    assert truncated and not terminated
    assert info["numerical_failure"] is True
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert isinstance(reward, float) and math.isfinite(reward)
    for key in FINAL_KEYS:
        assert key in info
    assert info["is_success"] is False
    for key in STATE_KEYS:
        assert np.all(np.isfinite(info["state"][key]))


def test_fast_starts_get_a_step_their_aerodynamics_can_take():
    """At 1000 m/s the canopy's aerodynamic modes are stiffer than the risers' (0.1.1 chose the
    riser step and diverged within 0.2 s): the default step follows the start's stiffest mode
    and the descent lands; a step beyond 0.7 x that limit (START_MARGIN) is refused at
    construction, and a
    dispersion that stiffens the start further is refused at reset, never failing in flight."""
    env = MarsParachuteEnv(descent_speed_m_s=1000.0, randomization="nominal")
    assert env.physics_substeps > MarsParachuteEnv().physics_substeps
    _, _, steps = run_episode(env, constant(0.0), seed=0, options={"nominal": True})
    assert steps[-1][2] and not final(steps)["numerical_failure"]
    with pytest.raises(ValueError, match="physics_dt_s"):
        MarsParachuteEnv(descent_speed_m_s=1000.0, physics_dt_s=0.1 / 18)
    near = MarsParachuteEnv(descent_speed_m_s=500.0, physics_dt_s=0.1 / 23,
                            randomization="nominal")
    near.reset(seed=0, options={"nominal": True})
    with pytest.raises(ValueError, match="dispersion"):
        near.reset(seed=0, options={"nominal": True,
                                    "dispersion": {"density": 1.3, "drag": 1.3}})


def test_numerical_failure_is_caught_at_the_substep():
    """A state driven beyond the kernel's bounds (here: a payload given 2e4 m/s, as a diverging
    integration would) ends the episode at once: truncated, no reward, no miss distance (NaN,
    never a number that looks like a miss), and the state left where it was finite."""
    env = MarsParachuteEnv(randomization=STRESS)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.5], dtype=np.float32))
    env.core.states[0, 2 * 6 + 3] = 2.0e4  # payload vy beyond kernel.RATE_BOUND
    out = env.step(np.array([0.5], dtype=np.float32))
    _check_failure_step(env, *out)
    info = out[4]
    assert out[1] == 0.0 and set(info["reward_terms"].values()) == {0.0}
    assert math.isnan(info["miss_distance_m"]) and math.isnan(info["lateral_speed_m_s"])
    assert np.all(np.abs(env.state) < kernel.POSITION_BOUND)
    with pytest.raises(gym.error.ResetNeeded):  # the episode is over
        env.step(ZERO)


def test_normal_episodes_are_not_numerical_failures():
    env = MarsParachuteEnv(randomization=STRESS)
    for seed in range(3):
        f = final(run_episode(env, random_policy(seed), seed=seed)[2])
        assert f["numerical_failure"] is False


# --- soak -------------------------------------------------------------------------------------
@pytest.mark.slow
def test_random_action_soak_stress():
    """100k random-action steps (about 150 stress episodes): no NaN, no exception, no
    numerical failure, and no memory growth between 20k and 100k steps."""
    total, checkpoint = 100_000, 20_000
    env = MarsParachuteEnv(randomization=STRESS, navigation_noise=NOISE, observe_wind=True)
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, (total, 1)).astype(np.float32)
    env.reset(seed=2024)
    episodes = failures = 0
    worst = 0.0
    tracemalloc.start()
    try:
        for k in range(total):
            obs, reward, terminated, truncated, info = env.step(actions[k])
            if not (np.isfinite(obs).all() and math.isfinite(reward)):
                raise AssertionError(f"non-finite output at step {k}: {obs} {reward}")
            worst = max(worst, float(np.abs(obs).max()))
            if terminated or truncated:
                episodes += 1
                failures += info["numerical_failure"]
                env.reset()
            if k + 1 == checkpoint:
                gc.collect()
                early = tracemalloc.get_traced_memory()[0]
        gc.collect()
        late = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert episodes > 100
    assert failures == 0
    assert worst <= 10.0
    assert late - early < 64 * 1024, (early, late)


@pytest.mark.parametrize("bad", ["0.5", ["0.5"], np.array(["0.5"]), 0.5 + 0.1j,
                                 np.array([0.5 + 0j]), [True], np.array([False]),
                                 [object()], [0.1, 0.2], [], None])
def test_an_action_that_is_not_one_real_number_raises(bad):
    """Strings, complex numbers, bools, objects and wrong counts are refused, not converted."""
    for env in (MarsParachuteEnv(), gym.make(ENV_ID)):
        env.reset(seed=0)
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
        env.step(np.zeros(1, np.float32))  # still usable


@pytest.mark.parametrize("good", [0.5, [0.5], np.array([0.5]), np.array([[0.5]]), [1], 1,
                                  np.float16(0.5), np.array([0.5], np.float32)])
def test_real_actions_of_any_numeric_form_fly_alike(good):
    env = MarsParachuteEnv()
    env.reset(seed=0)
    obs, *_ = env.step(good)
    reference = MarsParachuteEnv()
    reference.reset(seed=0)
    expected, *_ = reference.step(np.array([float(np.asarray(good).reshape(-1)[0])], np.float32))
    assert np.array_equal(obs, expected)
