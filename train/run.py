"""The training pipeline: one run of an algorithm of ``agents.run_config.ALGORITHMS`` (PPO, SAC,
RecurrentPPO, TQC) on MarsParachute-v0 into a self-describing folder.

Run folder layout::

    config.yaml          resolved configuration (after command-line overrides)
    run.json             command line, seed, git revision, package versions, timing figures
                         (kept current at every checkpoint; summed over resumed sessions)
    monitor*.csv         per-episode training log (reward, length, miss, fuel, excursion, success)
    evaluations.csv      periodic evaluation on held-out seeds
    best_model.zip / best_vecnormalize.pkl     best evaluation (success rate, then reward)
    final_model.zip / vecnormalize.pkl         end of training
    checkpoints/         periodic model + normalisation (+ replay buffer), each saved as one
                         unit, for --resume (``train.checkpoints``)
    tensorboard/         TensorBoard logs
    learning_curve.png   success rate and miss distance against timesteps

run.json, config.yaml and each model with its normalisation are written through temporary names
and renamed into place, so an interruption leaves the previous complete version.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import json
import os
import shlex
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

from agents.learned import ModelPolicy
from agents.residual import NO_RESIDUAL, ResidualVecEnv, residual_law
from agents.run_config import ALGORITHMS, OFF_POLICY, POLICY_NAMES, Config, ConfigError
from chute_env.envs.sb3 import MONITOR_KEYWORDS, NativeVecEnv, WideActionVecEnv
from chute_env.envs.vector import MarsParachuteVectorEnv
from eval import metrics
from eval.api import provenance
from eval.commandline import UsageError, write_atomic
from eval.runner import fly
from train.checkpoints import Checkpoint, CheckpointCallback
from train.run_record import run_record
from train.shaping import SeparationShapingVecEnv

# the versions run.json records besides chute-env's
TRAIN_PACKAGES = ("gymnasium", "stable-baselines3", "torch", "numpy", "scipy", "numba")
EVAL_FIELDS = ("timesteps", "mean_reward", "success_rate", "miss_p50_m", "miss_p95_m",
               "fuel_p50_kg", "payload_excursion_p50_deg")


class TimedVecEnv(NativeVecEnv):
    """NativeVecEnv that accumulates the wall time spent inside the environment."""

    env_seconds = 0.0

    def step_wait(self):
        start = time.perf_counter()
        result = super().step_wait()
        self.env_seconds += time.perf_counter() - start
        return result


class TrainingPolicy(ModelPolicy):
    """The model being trained as a :class:`agents.policy.Policy`: its history of frames, its
    VecNormalize's current observation scaling (when it has one), then SB3's ``predict`` (plus
    its residual law's action, a fresh law for each evaluation)."""

    def __init__(self, model, config: Config) -> None:
        super().__init__(model, config.training.frame_stack, residual_on=residual_law(
            config.training.residual, config.env_kwargs(), config.training.residual_parameters),
            residual_bound=config.training.residual_bound,
            residual_mode=config.training.residual_mode)

    @property
    def normalizer(self):
        return self.model.get_vec_normalize_env()


def run_episodes(policy, env_kwargs: dict, episodes: int, seed: int,
                 num_envs: int = 16) -> list[dict]:
    """The first ``episodes`` episodes to finish on a vector env seeded ``seed`` (slot i draws
    its episodes from seed + i), flown by ``eval.runner.fly``: its metrics and return each."""
    env = MarsParachuteVectorEnv(num_envs=min(num_envs, episodes), **env_kwargs)
    obs, _ = env.reset(seed=seed)
    results, _ = fly(policy, env, obs, episodes)
    env.close()
    return results


def run_mission_episodes(policy, env_kwargs: dict, episodes: int, seed: int,
                         num_envs: int = 16) -> list[dict]:
    """The preset's episodes ``seed``, ``seed + 1``, ... (``eval.suites``' ``preset:NAME``, the
    randomisation of ``env_kwargs``), flown by ``eval.runner.fly`` with ``env_kwargs``: each
    row with its touchdown's mission figures (``eval.mission``, the episode's own tank)."""
    from chute_env.mission import powered_descent
    from eval import mission
    from eval.suites import load_suite

    suite = load_suite(f"preset:{env_kwargs['randomization']}", episodes, seed)
    env = MarsParachuteVectorEnv(num_envs=min(num_envs, episodes), **env_kwargs)
    obs, _ = env.reset(seed=seed)
    rows, _ = fly(policy, env, obs, list(enumerate(suite.episodes)))
    env.close()
    flown = SimpleNamespace(env_kwargs=env_kwargs)  # what the tank depends on
    mission.add_mission_figures(rows, powered_descent(env_kwargs.get("powered_descent")),
                                mission.loaded_propellant_kg(flown, suite))
    return rows


def summarize(rows: list[dict]) -> dict:
    """The evaluation's figures (:data:`EVAL_FIELDS`): ``eval.metrics.summarize``'s (a numerical
    failure is a failure in the success rate and left out of the others) and the mean return;
    with the rows' mission figures, the mission success rate."""
    figures = metrics.summarize(rows)
    out = {"mean_reward": float(np.mean(metrics.column(rows, "return"))),
           **{key: figures[key] for key in EVAL_FIELDS[2:]}}
    if rows and "mission_success" in rows[0]:
        out["mission_success_rate"] = float(np.mean([bool(r["mission_success"])
                                                     for r in rows]))
    return out


def evaluation_fields(config: Config) -> tuple[str, ...]:
    """The columns of evaluations.csv: :data:`EVAL_FIELDS`, and the mission success rate for a
    run chosen on the mission."""
    return EVAL_FIELDS + (("mission_success_rate",) if config.training.select_on == "mission"
                          else ())


def selection_score(config: Config, figures: dict) -> tuple[float, ...]:
    """What the best model maximises (``training.select_on``): (success rate, mean reward), or
    (mission success rate, success rate, mean reward)."""
    score = (float(figures["success_rate"]), float(figures["mean_reward"]))
    if config.training.select_on == "mission":
        return (float(figures["mission_success_rate"]), *score)
    return score


class EvaluationCallback(BaseCallback):
    """Every ``eval_freq`` timesteps: deterministic episodes on held-out seeds, a row of
    evaluations.csv, TensorBoard scalars, and best-model saving (:func:`selection_score`)."""

    def __init__(self, out: Path, env_kwargs: dict, config: Config) -> None:
        super().__init__()
        self.out, self.env_kwargs, self.config = out, env_kwargs, config
        self.training = config.training
        self.csv_path = out / "evaluations.csv"
        self.fields = evaluation_fields(config)
        self.best: tuple[float, ...] = (-np.inf,) * (3 if "mission_success_rate" in self.fields
                                                     else 2)
        self.next_eval = 0
        self.evaluated: set[int] = set()
        if self.csv_path.exists():  # resumed run: keep the history and the best so far
            rows = list(csv.DictReader(open(self.csv_path)))
            for row in rows:
                self.best = max(self.best, selection_score(config, row))
                self.evaluated.add(int(float(row["timesteps"])))

    def _on_training_start(self) -> None:
        freq = self.training.eval_freq
        self.next_eval = (self.num_timesteps // freq + 1) * freq
        # resumed from a checkpoint on an evaluation step whose evaluation never ran (the run
        # stopped between the checkpoint and it): it runs now
        if self.num_timesteps and self.num_timesteps % freq == 0 and (
                self.num_timesteps not in self.evaluated):
            self.evaluate()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_eval:
            self.next_eval += self.training.eval_freq
            self.evaluate()
        return True

    def evaluate(self) -> dict:
        flown = (run_mission_episodes if self.training.select_on == "mission"
                 else run_episodes)
        summary = {"timesteps": self.num_timesteps,
                   **summarize(flown(TrainingPolicy(self.model, self.config), self.env_kwargs,
                                     self.training.eval_episodes, self.training.eval_seed))}
        new_file = not self.csv_path.exists()
        with open(self.csv_path, "a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=self.fields, extrasaction="ignore")
            if new_file:
                writer.writeheader()
            writer.writerow(summary)
        for key, value in summary.items():
            if key != "timesteps" and value is not None:
                self.logger.record(f"eval/{key}", value)
        score = selection_score(self.config, summary)
        if score > self.best:
            self.best = score
            save_model(self.model, self.out, "best_model.zip", "best_vecnormalize.pkl")
        return summary


def save_model(model, out: Path, model_name: str, stats_name: str) -> None:
    """The model and its VecNormalize statistics, each through a temporary name."""
    stats_path, model_path = out / stats_name, out / model_name
    partial_stats = stats_path.with_name(f".{stats_name}.partial")
    partial_model = model_path.with_name(f".{model_name}.partial.zip")
    model.get_vec_normalize_env().save(str(partial_stats))
    model.save(partial_model)
    os.replace(partial_stats, stats_path)
    os.replace(partial_model, model_path)


class RunRecord:
    """Keeps run.json current: written at the start, at every checkpoint and at the end, with
    wall and environment time summed over all sessions of the run (resumes included)."""

    def __init__(self, path: Path, description: dict, base: TimedVecEnv, previous: dict) -> None:
        self.path, self.description, self.base = path, description, base
        self.wall_before = previous.get("wall_s", 0.0)
        self.env_before = previous.get("env_s", 0.0)
        self.start = time.perf_counter()

    def write(self, timesteps: int) -> None:
        wall = self.wall_before + time.perf_counter() - self.start
        env = self.env_before + self.base.env_seconds
        self.description.update({
            "timesteps_done": int(timesteps), "wall_s": wall, "env_s": env,
            "env_steps_per_s": timesteps / wall if wall > 0 else None,
            "env_time_share": env / wall if wall > 0 else None})
        write_atomic(self.path, json.dumps(self.description, indent=2))


def check_buildable(config: Config) -> int:
    """Build the algorithm once on the run's env settings, so that whatever Stable-Baselines3
    itself refuses (an invalid ``policy_kwargs``, ...) fails before the run folder is touched.
    Returns the steps the budget trains (:func:`trained_steps`)."""
    env = training_env(NativeVecEnv(config.env.num_envs, seed=0, **config.env_kwargs()), config)
    try:
        model = new_model(config, env, seed=0)
    except Exception as error:  # SB3 and torch refuse settings with many exception types
        raise ConfigError(f"config section 'algorithm': {config.algo.upper()} refuses it "
                          f"({type(error).__name__}: {error})") from None
    finally:
        env.close()
    return trained_steps(config.training.total_timesteps, collection_steps(model))


def collection_steps(model) -> int:
    """The env steps a model collects at a time: a rollout of n_steps per env (PPO), one step
    per env (SAC, TQC)."""
    return int(getattr(model, "n_steps", 1)) * int(model.n_envs)


def trained_steps(budget: int, unit: int) -> int:
    """What Stable-Baselines3 trains for a budget: whole collections, so the budget rounded up
    to a multiple of ``unit`` (learn() stops after the collection that reaches it)."""
    return -(-budget // unit) * unit


def residual(env, config: Config):
    """``env`` flying the agent's actions added to (or as a gain on) the config's residual law,
    or as it is."""
    training = config.training
    return env if training.residual == NO_RESIDUAL else ResidualVecEnv(
        env, training.residual, config.env_kwargs(), training.residual_bound,
        training.residual_mode, training.residual_parameters)


def stacked(env, config: Config):
    """``env`` with the config's history of observations (VecFrameStack), or as it is."""
    frames = config.training.frame_stack
    return env if frames == 1 else VecFrameStack(env, frames)


def training_env(base, config: Config, monitor_file: str | None = None):
    """``base`` wrapped as the agent trains on it: its separation shaping, its residual law,
    its action range, the episode monitor (writing ``monitor_file`` when given) and its history
    of observations."""
    if config.training.separation_shaping > 0.0:
        base = SeparationShapingVecEnv(base, config.training.separation_shaping)
    env = residual(base, config)
    env = env if config.training.action_bound == 1.0 else WideActionVecEnv(
        env, config.training.action_bound)
    return stacked(VecMonitor(env, filename=monitor_file, info_keywords=MONITOR_KEYWORDS),
                   config)


def new_model(config: Config, env, seed: int, tensorboard_log: str | None = None):
    """A fresh model of the config's algorithm on ``env`` under the config's VecNormalize.  It
    gets a copy of the config's settings: SB3 writes into the ``policy_kwargs`` it is given
    (SAC and TQC add ``use_sde``), which would then differ from the config file."""
    env = VecNormalize(env, norm_obs=config.training.normalize_observations,
                       norm_reward=config.training.normalize_reward,
                       gamma=config.algorithm.get("gamma", 0.99))
    model = ALGORITHMS[config.algo](POLICY_NAMES[config.algo], env, seed=seed, device="cpu",
                                    verbose=0, tensorboard_log=tensorboard_log,
                                    **copy.deepcopy(config.algorithm))
    if tensorboard_log is None:  # no log: SB3's own logger would make a folder in the temp dir
        model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def resumed_model(config: Config, checkpoint: Checkpoint, env, tensorboard_log: str):
    """The model of ``checkpoint`` (checked as written, ``train.cli``) on ``env`` under its
    VecNormalize; :class:`UsageError` for one that cannot be read or that holds another step."""
    try:
        env = VecNormalize.load(str(checkpoint.path / "vecnormalize.pkl"), env)
        model = ALGORITHMS[config.algo].load(checkpoint.path / "model.zip", env=env,
                                             device="cpu", tensorboard_log=tensorboard_log)
        if config.algo in OFF_POLICY:
            model.load_replay_buffer(checkpoint.path / "replay_buffer.pkl")
    except Exception as error:  # pickle, zipfile, torch and SB3 refuse with many types
        raise UsageError(f"--resume: checkpoint {checkpoint.path} cannot be read "
                         f"({type(error).__name__}: {error}); move it away to resume from an "
                         "earlier one") from None
    if model.num_timesteps != checkpoint.steps:
        raise UsageError(f"--resume: checkpoint {checkpoint.path} holds a model of "
                         f"{model.num_timesteps} steps, not the {checkpoint.steps} its name says; "
                         "move it away to resume from an earlier one")
    return model


def describe_run(out: Path, config: Config, seed: int, argv: list[str]) -> dict:
    """Write config.yaml; run.json's description: command line, seed, the config's sha256 (a
    later edit of config.yaml is refused when the run is flown, ``agents.learned``) and
    provenance."""
    text = yaml.safe_dump(config.to_dict(), sort_keys=False)
    write_atomic(out / "config.yaml", text)
    return {"command": f"python -m train {shlex.join(argv)}", "seed": seed,
            "config_sha256": hashlib.sha256(text.encode()).hexdigest(),
            **provenance(TRAIN_PACKAGES)}


def train(config: Config, seed: int, out: Path, checkpoint: Checkpoint | None = None,
          progress: bool = True, argv: list[str] = ()) -> Path:
    """One session of a run into ``out``: a new run, or (``checkpoint``) the run continued from
    one of its checkpoints.  ``train.cli`` checks the folder, the config and the checkpoint."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run_path = out / "run.json"
    previous = run_record(out) if checkpoint else {}
    # the checkpoint steps each resumed session started from
    resumed_from = previous.get("resumed_from", []) + ([checkpoint.steps] if checkpoint else [])
    if checkpoint is None:  # the record first: interrupted from here on, the folder is a run's
        write_atomic(run_path, json.dumps({**describe_run(out, config, seed, list(argv)),
                                           "resumed_from": [], "timesteps_done": 0}, indent=2))
    set_random_seed(seed)
    torch.set_num_threads(config.training.torch_threads)

    env_kwargs = config.env_kwargs()
    base = TimedVecEnv(config.env.num_envs, seed=seed, **env_kwargs)
    monitor_name = f"monitor_resume{len(resumed_from)}" if checkpoint else "monitor"
    env = training_env(base, config, str(out / monitor_name))
    if checkpoint is not None:
        model = resumed_model(config, checkpoint, env, str(out / "tensorboard"))
    else:
        model = new_model(config, env, seed, str(out / "tensorboard"))
    description = describe_run(out, config, seed, list(argv))
    description["resumed_from"] = resumed_from
    # the budget as configured and what it trains (whole collections, trained_steps)
    description["timesteps_configured"] = config.training.total_timesteps
    description["timesteps_planned"] = trained_steps(config.training.total_timesteps,
                                                     collection_steps(model))
    record = RunRecord(run_path, description, base, previous)
    checkpoints = CheckpointCallback(out, config.algo, config.training.checkpoint_freq,
                                     after=record.write)
    evaluation = EvaluationCallback(out, env_kwargs, config)
    record.write(model.num_timesteps)
    # learn() also with nothing left (a resumed run at its budget): it binds the callbacks
    model.learn(config.training.total_timesteps - model.num_timesteps,
                callback=CallbackList([checkpoints, evaluation]), progress_bar=progress,
                reset_num_timesteps=checkpoint is None, tb_log_name="run")
    save_model(model, out, "final_model.zip", "vecnormalize.pkl")
    if not (out / "best_model.zip").exists():
        evaluation.evaluate()
    record.write(model.num_timesteps)
    from train.curves import plot_learning_curve

    plot_learning_curve(out)
    model.get_env().close()
    return out
