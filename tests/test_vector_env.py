"""MarsParachute-v0 vectorised: the native vector env (gym.make_vec, SAME_STEP autoreset) against
the single env, and the Stable-Baselines3 adapters (DummyVecEnv fallback, NativeVecEnv)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import gymnasium as gym
import numba
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import chute_env  # noqa: F401 - registers MarsParachute-v0
from chute_env.conditions import PRESETS
from chute_env.envs.mars_parachute import STATE_KEYS, MarsParachuteEnv
from chute_env.envs.sb3 import MONITOR_KEYWORDS, NativeVecEnv
from chute_env.envs.vector import MarsParachuteVectorEnv

ENV_ID = "MarsParachute-v0"
NOISE = {"position_m": 5.0, "velocity_m_s": 0.5, "attitude_rad": 0.01, "rate_rad_s": 0.01}
FINAL_KEYS = ("miss_distance_m", "lateral_speed_m_s", "impulse_n_s", "fuel_kg",
              "max_attitude_excursion_deg", "payload_excursion_deg", "saturated_time_s",
              "is_success", "numerical_failure", "riser_compression_m", "conditions")
# Short descents (5000 m -> 4000 m payload hand-over ... about 10 s) keep the SB3 tests quick.
SHORT = {"canopy_altitude_m": 5000.0, "handover_altitude_m": 4000.0}


STRESS = PRESETS["stress"]


def same(a, b) -> bool:
    """Bit-for-bit equality of floats, arrays and (nested) condition dicts."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (np.ndarray, np.generic, float, int, bool)):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.tobytes() == b.astype(a.dtype).tobytes()
    return a == b


def make_vec(num_envs=4, **kwargs):
    return gym.make_vec(ENV_ID, num_envs=num_envs, **kwargs)


def random_actions(seed, steps, num_envs):
    return np.random.default_rng(seed).uniform(-1.3, 1.3, (steps, num_envs, 1)).astype(np.float32)


# --- construction and spaces ------------------------------------------------------------------
def test_make_vec_builds_the_native_vector_env_with_same_step_autoreset():
    venv = make_vec(4)
    assert isinstance(venv.unwrapped, MarsParachuteVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert venv.num_envs == 4
    assert venv.single_observation_space == gym.spaces.Box(-10.0, 10.0, (10,), np.float32)
    assert venv.single_action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert venv.observation_space.shape == (4, 10) and venv.action_space.shape == (4, 1)
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (4, 10) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    assert infos["conditions"].shape == (4,) and infos["_conditions"].all()
    obs, rewards, terminated, truncated, infos = venv.step(venv.action_space.sample())
    assert obs.shape == (4, 10) and rewards.shape == (4,) and rewards.dtype == np.float64
    assert terminated.dtype == bool and truncated.dtype == bool
    for key in ("t_s", "thrust_n", "wind_m_s"):
        assert infos[key].shape == (4,)
    assert set(infos["state"]) == set(STATE_KEYS)
    assert all(infos["state"][k].shape == (4, 3) for k in STATE_KEYS)
    np.testing.assert_allclose(infos["t_s"], 0.1)
    venv.close()


def test_observe_wind_batches_eleven_entries():
    venv = make_vec(3, observe_wind=True, randomization=STRESS)
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (3, 11) and venv.observation_space.shape == (3, 11)
    obs, *_, infos = venv.step(np.zeros((3, 1), np.float32))
    np.testing.assert_array_equal(obs[:, 10], (infos["wind_m_s"] / 20.0).astype(np.float32))


@pytest.mark.parametrize("kwargs,field", [
    ({"num_envs": 0}, "num_envs"),
    ({"num_envs": 2, "threads": 0}, "threads"),
    ({"num_envs": 2, "render_mode": "rgb_array"}, "render"),
    ({"num_envs": 2, "control_rate_hz": 0}, "control_rate_hz"),
    ({"num_envs": 2, "navigation_noise": {"position_m": -1.0}}, "navigation_noise"),
])
def test_bad_constructor_arguments(kwargs, field):
    with pytest.raises(ValueError, match=field):
        MarsParachuteVectorEnv(**kwargs)


def test_bad_seed_list_raises():
    venv = MarsParachuteVectorEnv(num_envs=3)
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2])


@pytest.mark.parametrize("seed", [1.5, True, False, "a", b"1", math.nan, [1], (1, 2, 3)],
                         ids=repr)
def test_a_seed_of_the_wrong_kind_gets_the_seed_message(seed):
    venv = MarsParachuteVectorEnv(num_envs=2)
    with pytest.raises(ValueError, match=r"^seed must be None, an int or a list of 2 seeds, "
                                         r"got "):
        venv.reset(seed=seed)
    obs, _ = venv.reset(seed=[3, 4])  # a list of the right length still seeds each slot
    assert obs.shape == (2, venv.single_observation_space.shape[0])


@pytest.mark.parametrize("seeds, message", [
    ([True, False], "seed[0] must be None or an int >= 0, got True"),
    ([1, -1], "seed[1] must be None or an int >= 0, got -1"),
    ([1.0, 2], "seed[0] must be None or an int >= 0, got 1.0"),
    ([3, "4"], "seed[1] must be None or an int >= 0, got '4'"),
    (-1, "seed must be None or an int >= 0, got -1")], ids=repr)
def test_each_seed_of_a_list_is_checked(seeds, message):
    venv = MarsParachuteVectorEnv(num_envs=2)
    with pytest.raises(ValueError) as error:
        venv.reset(seed=seeds)
    assert str(error.value) == message


@pytest.mark.parametrize("seed", [-1, 1.5, "1", [1, 2], True, np.float64(2.0)], ids=repr)
def test_reset_at_checks_its_seed_as_reset_does(seed):
    venv = MarsParachuteVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError) as error:
        venv.reset_at(1, seed=seed)
    assert str(error.value) == f"seed must be None or an int >= 0, got {seed!r}"
    assert venv.reset_at(1, seed=np.int64(4)).tobytes() == venv.reset_at(1, seed=4).tobytes()


@pytest.mark.parametrize("kwargs, message", [
    ({"max_episode_steps": 10**6}, "max_episode_steps must be an integer in [1, 36000], got "
                                   "1000000"),
    ({"max_episode_steps": 1000, "control_rate_hz": 0.1},
     "max_episode_steps must be an integer in [1, 360], got 1000"),
    ({"max_episode_steps": 0}, "max_episode_steps must be an integer in [1, 36000], got 0"),
    ({"max_episode_steps": 10, "time_limit_s": 5.0},
     "give max_episode_steps or time_limit_s, not both (each is the time limit)")], ids=repr)
def test_max_episode_steps_is_refused_by_its_own_name(kwargs, message):
    with pytest.raises(ValueError) as error:
        MarsParachuteVectorEnv(num_envs=1, **kwargs)
    assert str(error.value) == message
    assert MarsParachuteVectorEnv(num_envs=1, max_episode_steps=36000).max_episode_steps == 36000


def test_numpy_seeds_seed_like_python_ints():
    venv = MarsParachuteVectorEnv(num_envs=2)
    from_numpy, _ = venv.reset(seed=np.array([5, 9]))
    from_list, _ = venv.reset(seed=[5, 9])
    from_scalar, _ = venv.reset(seed=np.int64(5))
    np.testing.assert_array_equal(from_numpy, from_list)
    assert from_scalar[0].tobytes() == from_list[0].tobytes()


@pytest.mark.parametrize("index", [2, 3, -1, 1.5, 1.0, "0", None, True, False, [0],
                                   np.float64(0.0), 2**70], ids=repr)
def test_reset_at_refuses_an_index_outside_the_slots(index):
    venv = MarsParachuteVectorEnv(num_envs=2)
    venv.reset(seed=0)
    before = venv.core.obs.copy()
    with pytest.raises(ValueError, match=r"^index must be an integer in \[0, 1\], got "):
        venv.reset_at(index)
    assert same(venv.core.obs, before)  # no slot was touched


def test_reset_at_takes_numpy_integers():
    venv = MarsParachuteVectorEnv(num_envs=2)
    venv.reset(seed=0)
    assert venv.reset_at(np.int64(1), seed=9).shape == venv.single_observation_space.shape


@pytest.mark.parametrize("bad", [
    np.array([[0.0], [np.nan], [0.0], [0.0]], np.float32),
    np.array([[np.inf], [0.0], [0.0], [0.0]], np.float32),
    np.array([[0.0], [0.0], [0.0], [-np.inf]], np.float64),
    np.zeros((3, 1), np.float32),  # wrong batch size
])
def test_bad_actions_raise_value_error(bad):
    venv = make_vec(4)
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        venv.step(bad)
    venv.step(np.zeros((4, 1), np.float32))  # still usable


def test_out_of_range_actions_are_clipped():
    runs = []
    for scale in (5.0, 1.0):
        venv = make_vec(2, randomization=STRESS)
        venv.reset(seed=4)
        actions = np.array([[scale], [-scale]], np.float32)
        runs.append([venv.step(actions) for _ in range(30)])
    for a, b in zip(*runs):
        assert same(a[0], b[0]) and same(a[1], b[1])
        assert same(a[4]["thrust_n"], b[4]["thrust_n"])


def test_reset_options_apply_to_every_sub_env():
    venv = make_vec(3)
    obs, infos = venv.reset(seed=0, options={"nominal": True, "offset_m": 250.0})
    assert all(c["offset_m"] == 250.0 and c["wind_m_s"] == 0.0 for c in infos["conditions"])
    np.testing.assert_array_equal(obs[:, 0], np.float32(0.25))
    with pytest.raises(ValueError, match="offset_m"):
        venv.reset(options={"offset_m": 1e6})


# --- equivalence with the single env ----------------------------------------------------------
def _fly_against_singles(venv, singles, seed, actions):
    """Step the vector env and the single envs with the same actions; compare everything.
    Returns the number of finished episodes."""
    obs, infos = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seed + i)
        assert same(obs[i], o)
        assert same(infos["conditions"][i], info["conditions"])
    ends = 0
    for t, action in enumerate(actions):
        obs, rewards, terminated, truncated, infos = venv.step(action)
        assert venv.observation_space.contains(obs)
        done = terminated | truncated
        if done.any():
            assert same(infos["_final_obs"], done) and same(infos["_final_info"], done)
            assert venv.observation_space.contains(infos["final_obs"])
        else:
            assert "final_obs" not in infos and "final_info" not in infos
        for i, env in enumerate(singles):
            o, r, te, tr, info = env.step(action[i])
            # ROUGH EDGE (reported): the attitude term sums the squared deviations with
            # np.einsum in the vector env and term by term in the single env, so it (and the
            # reward) can differ in the last bit; everything else is bit-identical.
            assert rewards[i] == pytest.approx(r, rel=1e-12, abs=1e-15), (t, i)
            assert (terminated[i], truncated[i]) == (te, tr), (t, i)
            assert same(infos["t_s"][i], info["t_s"]) and same(infos["wind_m_s"][i],
                                                               info["wind_m_s"])
            assert same(infos["thrust_n"][i], info["thrust_n"])
            for key in STATE_KEYS:
                assert same(infos["state"][key][i], info["state"][key]), (t, i, key)
            for name, value in info["reward_terms"].items():
                if name == "attitude":
                    assert infos["reward_terms"][name][i] == pytest.approx(value, rel=1e-12)
                else:
                    assert same(infos["reward_terms"][name][i], value), (t, i, name)
            if te or tr:
                ends += 1
                assert same(infos["final_obs"][i], o)
                final = infos["final_info"]
                for key in FINAL_KEYS:
                    assert final["_" + key][i], key
                    assert same(final[key][i], info[key]), (t, i, key, final[key][i], info[key])
                o, info = env.reset()  # the fresh episode the vector env autoreset to
                assert same(venv.unwrapped.conditions[i].to_dict(), info["conditions"])
            assert same(obs[i], o), (t, i)
    return ends


def test_sub_env_i_flies_like_a_single_env_seeded_s_plus_i():
    """Stress conditions, random actions, two episodes per sub-env (autoreset included)."""
    n, seed = 4, 100
    venv = make_vec(n, randomization=STRESS)
    singles = [gym.make(ENV_ID, randomization=STRESS) for _ in range(n)]
    ends = _fly_against_singles(venv, singles, seed, random_actions(0, 1400, n))
    assert ends >= 2 * n


def test_navigation_noise_is_drawn_like_the_single_envs():
    """With navigation noise, the noisy observations, physics, rewards and metrics all match
    the single envs: each slot draws its noise from its own episode's stream (the conditions'
    noise seed), once per step, autoresets included."""
    n, seed = 2, 7
    venv = make_vec(n, randomization=STRESS, navigation_noise=NOISE)
    singles = [gym.make(ENV_ID, randomization=STRESS, navigation_noise=NOISE) for _ in range(n)]
    ends = _fly_against_singles(venv, singles, seed, random_actions(1, 800, n))
    assert ends >= n
    noisy, _ = venv.reset(seed=seed)
    exact, _ = make_vec(n, randomization=STRESS).reset(seed=seed)
    assert np.all(noisy != exact)  # the noise is on: every observed component is perturbed


TWO_THREADS = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                 reason="numba has one thread here")


@TWO_THREADS
def test_two_threads_fly_bit_for_bit_like_one():
    """threads=2 runs numba's parallel loop, threads=1 the serial one: the same episodes."""
    actions = random_actions(2, 700, 4)
    runs = []
    for threads in (1, 2):
        venv = make_vec(4, randomization=STRESS, threads=threads)
        obs, _ = venv.reset(seed=3)
        record = [obs]
        for a in actions:
            obs, reward, *_ = venv.step(a)
            record += [obs, reward]
        runs.append(np.concatenate([np.ravel(r) for r in record]))
    assert same(runs[0], runs[1])


# Whether a process started numba's thread pool: numba.threading_layer() raises until then.
POOL_CHECK = """
import numpy as np, numba, gymnasium as gym, chute_env
venv = gym.make_vec("MarsParachute-v0", num_envs=2, threads={threads})
venv.reset(seed=0)
for _ in range(5):
    venv.step(np.zeros((2, 1), np.float32))
try:
    print(numba.threading_layer())
except ValueError:
    print("no pool")
"""


@pytest.mark.parametrize("threads, started", [(1, False), pytest.param(2, True, marks=TWO_THREADS)])
def test_one_thread_starts_no_thread_pool(threads, started):
    """A pool's idle thread, spinning, took the second core from a second training on 2 cores
    (5 x slower each); one thread steps on the calling thread."""
    out = subprocess.run([sys.executable, "-c", POOL_CHECK.format(threads=threads)],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    assert (out.strip() != "no pool") == started, out


# The process's CPU time per second asleep between steps on 2 threads, the wait policy left in
# its environment and numba's threading layer.
IDLE_CPU = """
import os, time, numba, numpy as np, gymnasium as gym, chute_env
venv = gym.make_vec("MarsParachute-v0", num_envs=8, threads=2)
venv.reset(seed=0)
asleep = 0.0
for _ in range(20):
    venv.step(np.zeros((8, 1), np.float32))
    start = time.process_time()
    time.sleep(0.02)
    asleep += time.process_time() - start
print(asleep / 0.4, os.environ.get("OMP_WAIT_POLICY"), numba.threading_layer())
"""


@TWO_THREADS
@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="no parallel loop without the JIT")
@pytest.mark.parametrize("policy", [None, "ACTIVE"])
def test_idle_threads_do_not_spin(policy):
    """numba's pool starts with OpenMP's passive wait policy: its threads sleep between steps
    (GNU OpenMP's spinning threads took 0.28 s of CPU per second asleep, and 2 threads beside
    two busy processes on 2 cores ran at 0.2 x one thread).  A policy the user set is kept."""
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if policy is not None:
        env["OMP_WAIT_POLICY"] = policy
    out = subprocess.run([sys.executable, "-c", IDLE_CPU], env=env, capture_output=True,
                         text=True, timeout=300, check=True).stdout.split()
    cpu_per_s_asleep, left, layer = float(out[0]), out[1], out[2]
    if layer != "omp":
        pytest.skip(f"numba's threading layer here is {layer}, not OpenMP")
    assert left == str(policy)
    assert (cpu_per_s_asleep < 0.05) == (policy is None), cpu_per_s_asleep


def test_seed_list_matches_single_envs():
    venv = make_vec(3, randomization=STRESS)
    obs, infos = venv.reset(seed=[11, 5, 42])
    for i, s in enumerate((11, 5, 42)):
        o, info = MarsParachuteEnv(randomization=STRESS).reset(seed=s)
        assert same(obs[i], o) and same(infos["conditions"][i], info["conditions"])


def test_autoreset_starts_a_fresh_episode():
    venv = make_vec(2, randomization=STRESS, **SHORT)
    obs, infos = venv.reset(seed=3)
    start_altitude = obs[:, 2].copy()
    first_conditions = list(infos["conditions"])
    done_seen = np.zeros(2, bool)
    for _ in range(400):
        obs, rewards, terminated, truncated, infos = venv.step(np.full((2, 1), 0.3, np.float32))
        done = terminated | truncated
        for i in np.flatnonzero(done & ~done_seen):
            assert terminated[i] and not truncated[i]
            assert infos["final_obs"][i][2] <= 0.0  # at the hand-over altitude
            assert obs[i][2] == start_altitude[i] and obs[i][3] == np.float32(-1.0)
            assert same(infos["final_info"]["conditions"][i], first_conditions[i])
            assert not same(venv.unwrapped.conditions[i].to_dict(), first_conditions[i])
            assert math.isfinite(infos["final_info"]["miss_distance_m"][i])
        if done.any():
            nxt = venv.step(np.zeros((2, 1), np.float32))
            for i in np.flatnonzero(done):
                assert nxt[4]["t_s"][i] == pytest.approx(0.1)  # the new episode's first step
            done_seen |= done
        if done_seen.all():
            break
    assert done_seen.all()


def test_time_limit_truncates_and_reports_final_metrics():
    venv = make_vec(3, max_episode_steps=5)
    venv.reset(seed=0)
    for k in range(1, 11):
        obs, rewards, terminated, truncated, infos = venv.step(np.zeros((3, 1), np.float32))
        assert not terminated.any()
        assert truncated.all() == (k % 5 == 0) and truncated.any() == (k % 5 == 0)
        if k % 5 == 0:
            final = infos["final_info"]
            assert final["_miss_distance_m"].all()
            assert not final["numerical_failure"].any()
            assert np.all(np.isfinite(final["miss_distance_m"]))


def test_numerical_failure_is_reported_not_nan():
    """A slot driven beyond the kernel's bounds (as a diverging integration would) ends at
    that step: truncated, a failure in its final info with no miss distance, finite outputs,
    and the other slot flies on."""
    venv = make_vec(2)
    venv.reset(seed=0, options={"nominal": True})
    venv.step(np.zeros((2, 1), np.float32))
    venv.unwrapped.core.states[0, 15] = 2.0e4  # payload vy beyond kernel.RATE_BOUND
    obs, rewards, terminated, truncated, infos = venv.step(np.zeros((2, 1), np.float32))
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
    assert list(truncated) == [True, False] and not terminated.any()
    assert infos["final_info"]["numerical_failure"][0] and rewards[0] == 0.0
    assert np.isnan(infos["final_info"]["miss_distance_m"][0])
    assert np.all(np.isfinite(infos["final_obs"]))
    assert venv.observation_space.contains(infos["final_obs"])


# --- Stable-Baselines3 ------------------------------------------------------------------------
def _sb3_rollout(venv, steps, seed):
    rng = np.random.default_rng(seed)
    obs = venv.reset()
    out = [obs]
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (venv.num_envs, 1)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(actions)
        out.append((obs, rewards, dones, infos))
    return out


def test_dummy_vec_env_fallback_matches_native_vec_env():
    """DummyVecEnv over the single env (the fallback) and NativeVecEnv give the same rollouts:
    observations, rewards, dones, terminal observations and final metrics."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    dummy = DummyVecEnv([lambda: gym.make(ENV_ID, randomization=STRESS, **SHORT)] * 2)
    dummy.seed(21)
    native = NativeVecEnv(2, seed=21, randomization=STRESS, **SHORT)
    a = _sb3_rollout(dummy, 300, seed=0)
    b = _sb3_rollout(native, 300, seed=0)
    assert same(a[0], b[0])
    ends = 0
    for (oa, ra, da, ia), (ob, rb, db, ib) in zip(a[1:], b[1:]):
        assert oa.dtype == ob.dtype == np.float32
        assert same(oa, ob) and same(da, db)
        np.testing.assert_allclose(ra, rb, rtol=1e-6)  # see the attitude-term rough edge
        for i in np.flatnonzero(da):
            ends += 1
            assert same(ia[i]["terminal_observation"], ib[i]["terminal_observation"])
            assert ia[i]["TimeLimit.truncated"] is ib[i]["TimeLimit.truncated"] is False
            for key in MONITOR_KEYWORDS + ("impulse_n_s", "lateral_speed_m_s"):
                assert same(ia[i][key], ib[i][key]), key
    assert ends >= 4


def test_native_vec_env_terminal_observation_and_time_limit_flag():
    native = NativeVecEnv(3, seed=0, max_episode_steps=7)
    native.reset()
    assert len(native.reset_infos) == 3 and "conditions" in native.reset_infos[0]
    for k in range(1, 8):
        obs, rewards, dones, infos = native.step(np.zeros((3, 1), np.float32))
        assert rewards.dtype == np.float32 and dones.dtype == bool
        assert dones.all() == (k == 7)
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (10,)
        assert native.observation_space.contains(info["terminal_observation"])
        for key in MONITOR_KEYWORDS:
            assert key in info
    assert native.get_attr("observe_wind") == [False] * 3
    native.close()


def test_native_vec_env_ppo_learns_and_vec_monitor_records_metrics():
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(NativeVecEnv(4, seed=0, randomization="train", **SHORT),
                      info_keywords=MONITOR_KEYWORDS)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0,
                device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # nothing in the temp dir
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    episodes = list(model.ep_info_buffer)
    assert len(episodes) >= 4
    for ep in episodes:
        for key in MONITOR_KEYWORDS + ("r", "l"):
            assert key in ep, key
        assert math.isfinite(ep["r"]) and ep["l"] > 10
        assert ep["miss_distance_m"] >= 0.0 and ep["fuel_kg"] >= 0.0
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 1) and np.all(np.abs(action) <= 1.0)
    venv.close()


@pytest.mark.parametrize("bad", [np.array([["0.5"]] * 4), np.full((4, 1), 0.5 + 0j),
                                 np.zeros((4, 1), bool), [[0.1]] * 3 + [["x"]]])
def test_actions_that_are_not_real_numbers_raise(bad):
    venv = make_vec(4)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers"):
        venv.step(bad)
    venv.step(np.zeros((4, 1), np.float32))


def test_more_envs_than_fit_in_memory_are_refused_naming_the_maximum():
    from chute_env.validation import ENV_BYTES, memory_budget_bytes

    most = int(memory_budget_bytes() // ENV_BYTES)
    with pytest.raises(ValueError, match=rf"num_envs must be in \[1, {most}\], got 1000000000"):
        gym.make_vec("MarsParachute-v0", num_envs=10**9)
    with pytest.raises(ValueError, match=rf"\[1, {most}\], got {most + 1}"):
        MarsParachuteVectorEnv(num_envs=most + 1)
