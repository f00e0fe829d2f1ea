"""The RL Zoo hyperparameter files (train/zoo/, written by ``python -m train.zoo`` from
train/configs/): checked in as the generator writes them now, read by the RL Zoo as our configs
mean them, and trained with the command of their header (a budget of a few thousand steps) into
a model that SB3 loads, that acts in the action space, and whose evaluation the RL Zoo flew on
the config's env settings."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401  (registers MarsParachute-v0)
from agents.catalogue import classical_laws
from agents.residual import NO_RESIDUAL, ResidualVecEnv, residual_command, residual_law
from agents.run_config import ALGORITHMS, Config
from chute_env.envs.core import env_settings
from chute_env.envs.sb3 import MONITOR_KEYWORDS, NativeVecEnv
from train import zoo
from train.config import CONFIG_DIR, load_config
from train.shaping import SeparationShapingVecEnv

ROOT = Path(__file__).resolve().parents[1]
NAMES = zoo.config_names()
# trained with the RL Zoo below: each algorithm, the flight setting (four env settings the
# evaluation env must be given on the command line) and a residual on a law (the zoo imports
# agents.residual.ResidualVecEnv for training and evaluation)
TRAINED = ("ppo", "sac", "ppo_flight", "ppo_flight_residual")
# a few thousand steps each: PPO one rollout of 16 x 256 (n_steps overridden from 512), SAC
# 500 steps of learning after 500 of warm-up (learning_starts overridden from 5000); one
# evaluation of one episode at the end
BUDGET = {"ppo": ["-n", "4096", "--hyperparams", "n_steps:256"],
          "sac": ["-n", "1000", "--hyperparams", "learning_starts:500"]}


def config_of(name: str) -> Config:
    return load_config(CONFIG_DIR / f"{name}.yaml")


# --- the files are the generator's ----------------------------------------------------------------
def test_shipped_configs_all_have_a_zoo_file():
    assert NAMES and {"ppo", "sac", "ppo_flight"} <= set(NAMES)
    assert sorted(path.stem for path in zoo.ZOO_DIR.glob("*.yml")) == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_checked_in_zoo_file_is_what_the_generator_writes(name):
    path = zoo.zoo_path(name)
    assert path.is_file() and path.read_text() == zoo.render(name), (
        f"train/zoo/{name}.yml is missing or stale: run python -m train.zoo")


def test_check_mode_finds_a_stale_or_left_over_file_and_writing_repairs_it(tmp_path, monkeypatch,
                                                                            capsys):
    copy = tmp_path / "zoo"
    shutil.copytree(zoo.ZOO_DIR, copy)
    monkeypatch.setattr(zoo, "ZOO_DIR", copy)
    assert zoo.main(["--check"]) == 0
    path = copy / "ppo.yml"
    path.write_text(path.read_text().replace("n_steps: 512", "n_steps: 256"))
    (copy / "gone.yml").write_text("MarsParachute-v0: {}\n")
    assert zoo.main(["--check"]) == 1
    out = capsys.readouterr().out
    assert "zoo/ppo.yml: differs" in out and "zoo/gone.yml: no config" in out
    assert zoo.main([]) == 0
    assert zoo.main(["--check"]) == 0 and not (copy / "gone.yml").exists()
    assert "n_steps: 512" in path.read_text()


# --- the RL Zoo reads them as our configs mean them ---------------------------------------------
def zoo_reading(name: str, tmp_path: Path):
    """The RL Zoo's ExperimentManager after reading and preprocessing ``name``'s file, with the
    evaluation env kwargs of the file's command line, and the preprocessed hyperparameters."""
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import StoreDict

    config = config_of(name)
    parser = argparse.ArgumentParser()
    parser.add_argument("--eval-env-kwargs", nargs="+", action=StoreDict)
    parsed, _ = parser.parse_known_args(zoo.command(name, config)[3:])
    manager = ExperimentManager(argparse.Namespace(), zoo.zoo_algo(config)[0], zoo.ENV_ID,
                                str(tmp_path / "logs"), eval_env_kwargs=parsed.eval_env_kwargs,
                                config=str(zoo.zoo_path(name)), verbose=0)
    raw, _ = manager.read_hyperparameters()
    hyperparams, _, _, vec_env_wrapper = manager._preprocess_hyperparams(raw)
    return config, manager, hyperparams, vec_env_wrapper


@pytest.mark.parametrize("name", NAMES)
def test_the_zoo_reads_every_setting_as_our_config(name, tmp_path, capsys):
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.utils import ALGOS

    config, manager, hyperparams, vec_env_wrapper = zoo_reading(name, tmp_path)
    algorithm = ALGORITHMS[config.algo]
    assert ALGOS[zoo.zoo_algo(config)[0]] is algorithm
    assert hyperparams.pop("policy") in algorithm.policy_aliases
    assert manager.n_envs == config.env.num_envs
    assert manager.n_timesteps == config.training.total_timesteps
    assert manager.env_kwargs == config.env_kwargs()
    # the evaluation env: the training env's settings (the command's --eval-env-kwargs)
    assert env_settings(**manager.eval_env_kwargs) == env_settings(**config.env_kwargs())
    training = config.training
    assert manager.normalize == (training.normalize_observations or training.normalize_reward)
    if manager.normalize:
        kwargs = manager.normalize_kwargs
        assert kwargs.get("norm_obs", True) is training.normalize_observations
        assert kwargs.get("norm_reward", True) is training.normalize_reward
        assert kwargs.get("gamma", 0.99) == config.algorithm.get("gamma", 0.99)
    assert manager.monitor_kwargs == {"info_keywords": MONITOR_KEYWORDS}
    # below VecNormalize: the separation shaping (innermost), the residual law, the action range
    # and the history of observations of python -m train
    frames = getattr(training, "frame_stack", 1)
    if (training.action_bound == 1.0 and frames == 1 and training.residual == NO_RESIDUAL
            and training.separation_shaping == 0.0):
        assert vec_env_wrapper is None
    else:
        base = NativeVecEnv(1, seed=0, **config.env_kwargs())
        wrapped = vec_env_wrapper(base)
        bound = np.float32(training.policy_action_bound)
        assert np.all(wrapped.action_space.high == bound)
        assert np.all(wrapped.action_space.low == -bound)
        assert wrapped.observation_space.shape == (
            frames * base.observation_space.shape[0], *base.observation_space.shape[1:])
        chain = [wrapped]
        while hasattr(chain[-1], "venv"):
            chain.append(chain[-1].venv)
        laws = [type(w.law) for w in chain if isinstance(w, ResidualVecEnv)]
        assert laws == ([] if training.residual == NO_RESIDUAL
                        else [classical_laws()[training.residual].law_class()])
        shaping = [w for w in chain if isinstance(w, SeparationShapingVecEnv)]
        assert [w.weight for w in shaping] == ([training.separation_shaping]
                                               if training.separation_shaping > 0.0 else [])
        inner = chain[:-1 - len(shaping)]  # the shaping innermost, then the residual law
        assert chain[-1] is base and (not shaping or chain[-2] is shaping[0])
        assert not laws or isinstance(inner[-1], ResidualVecEnv)
        wrapped.close()
    for key in ("learning_rate", "clip_range"):  # the zoo turns numbers into schedules
        if key in hyperparams:
            hyperparams[key] = hyperparams[key](1.0)
    assert hyperparams == config.algorithm


# --- trained with the header's command ------------------------------------------------------------
def zoo_train(name: str, tmp_path: Path) -> tuple[Path, float]:
    """``name``'s command (its header's) with a budget of a few thousand steps, one evaluation
    of one episode at the end and no checkpoints: the run folder and the wall time."""
    config = config_of(name)
    argv = [sys.executable, *zoo.command(name, config)[1:], *BUDGET[config.algo],
            "--eval-freq", BUDGET[config.algo][1], "--eval-episodes", "1", "--save-freq", "-1",
            "--log-folder", str(tmp_path), "--verbose", "0"]
    start = time.perf_counter()
    out = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - start
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    runs = sorted((tmp_path / config.algo).glob(f"{zoo.ENV_ID}_*"))
    assert len(runs) == 1, runs
    return runs[0], wall


def fly(model, vecnormalize, config: Config, seed: int) -> tuple[float, int]:
    """One deterministic episode of ``model`` on MarsParachute-v0 with ``config``'s settings (and
    its residual law's action combined with the agent's, as ResidualVecEnv does): its return and
    length."""
    env_kwargs = config.env_kwargs()
    law = residual_law(config.training.residual, env_kwargs)
    env = gym.make(zoo.ENV_ID, **env_kwargs)
    obs, _ = env.reset(seed=seed)
    total, steps, done, state = 0.0, 0, False, None
    while not done:
        action, _ = model.predict(vecnormalize.normalize_obs(obs), deterministic=True)
        if law is not None:
            law_action, state = law.predict(obs, state, np.array([steps == 0]))
            action = residual_command(law_action, action, mode=config.training.residual_mode)
        obs, reward, terminated, truncated, _ = env.step(action)
        total, steps, done = total + float(reward), steps + 1, terminated or truncated
    env.close()
    return total, steps


@pytest.mark.slow
@pytest.mark.parametrize("name", TRAINED)
def test_zoo_trains_the_config_into_a_model_that_loads_and_acts(name, tmp_path):
    pytest.importorskip("rl_zoo3")
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    config = config_of(name)
    run, wall = zoo_train(name, tmp_path)
    print(f"{name}: RL Zoo run of {BUDGET[config.algo][1]} steps in {wall:.1f} s")
    params = run / zoo.ENV_ID
    model_path, stats_path = run / f"{zoo.ENV_ID}.zip", params / "vecnormalize.pkl"
    assert model_path.is_file() and (run / "best_model.zip").is_file() and stats_path.is_file()
    with open(sorted(run.glob("*.monitor.csv"))[0]) as handle:
        handle.readline()  # the monitor's JSON header
        assert handle.readline().strip().split(",") == ["r", "l", "t", *MONITOR_KEYWORDS]

    env_kwargs = config.env_kwargs()
    stats = VecNormalize.load(str(stats_path), DummyVecEnv([lambda: gym.make(zoo.ENV_ID,
                                                                             **env_kwargs)]))
    assert stats.norm_obs is config.training.normalize_observations
    assert stats.norm_reward is config.training.normalize_reward
    algorithm = ALGORITHMS[config.algo]
    model = algorithm.load(model_path, device="cpu")
    assert type(model) is algorithm and model.n_envs == config.env.num_envs
    assert model.gamma == config.algorithm["gamma"]
    ours = config.algorithm["policy_kwargs"]  # SB3 adds its own defaults (SAC: use_sde)
    assert {key: model.policy_kwargs[key] for key in ours} == ours
    bound = np.float32(config.training.action_bound)
    assert np.all(model.action_space.high == bound) and np.all(model.action_space.low == -bound)

    env = gym.make(zoo.ENV_ID, **env_kwargs)
    assert model.observation_space == env.observation_space
    obs, _ = env.reset(seed=123)
    action, _ = model.predict(stats.normalize_obs(obs), deterministic=True)
    assert action.shape == env.action_space.shape and model.action_space.contains(action)
    obs, reward, *_ = env.step(action)
    assert env.observation_space.contains(obs) and np.isfinite(reward)
    env.close()

    # The zoo's evaluation (its first episode is seeded --seed 0) flew the config's env: the
    # best model, saved at that evaluation, flies the same episode here on the config's settings
    # (evaluated on the env's defaults, the episode would be another: twice the steps at 10 Hz).
    evaluation = np.load(run / "evaluations.npz")
    best = algorithm.load(run / "best_model.zip", device="cpu")
    total, steps = fly(best, stats, config, seed=0)
    assert evaluation["ep_lengths"][-1][0] == steps
    assert evaluation["results"][-1][0] == pytest.approx(total, abs=1e-5)
