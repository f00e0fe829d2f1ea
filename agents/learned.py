"""Learned agents: a policy of ``agents.run_config.ALGORITHMS`` loaded from its run folder with its
normalisation.

``LearnedAgent(run_dir)`` answers the same ``predict(observation, state, episode_start,
deterministic)`` as the classical baselines (:class:`ModelPolicy`): it keeps the history of
frames the agent was trained with (``training.frame_stack``), normalises raw env observations
with the VecNormalize statistics saved beside the model, so evaluation code passes raw
observations to every policy alike, carries a recurrent policy's LSTM state in ``state``, adds
the classical law's action to its own when it was trained as a residual on one
(``training.residual``, ``agents.residual``), and clips its actions to the env's [-1, 1] like
theirs.  ``env_kwargs`` are the env settings the agent was trained with.

Loading checks the run folder as a whole and raises :class:`RunFolderError` for what does not
hold together: ``config.yaml`` missing or invalid (``agents.run_config``), the model zip missing or
unreadable, a model whose observation or action space is not the one its config trains on, the
normalisation statistics missing although the config says they were used (never a silently
unnormalised agent) or not matching the model.
"""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from chute_env.extras import requires_extra

with requires_extra("eval"):  # a learned agent loads with SB3 (torch) and its YAML config
    from agents.run_config import ALGORITHMS, ConfigError, load_yaml, parse_config

from agents.policy import check_observation
from agents.residual import ADD, residual_command, residual_law

STATS_FILES = {"best": "best_vecnormalize.pkl", "final": "vecnormalize.pkl"}


class RunFolderError(ValueError):
    """A run folder that cannot be loaded as one consistent agent."""


def stack_frames(history: np.ndarray | None, obs: np.ndarray, episode_start, frames: int
                 ) -> np.ndarray:
    """The last ``frames`` observations of each row side by side, oldest first, as SB3's
    VecFrameStack holds them: a row whose episode starts (``episode_start``; every row without
    a history) is zeros but for its newest observation."""
    width = obs.shape[-1]
    if history is None:
        history = np.zeros(obs.shape[:-1] + (frames * width,), dtype=obs.dtype)
    else:
        history = np.roll(history, -width, axis=-1)
    if episode_start is not None:
        history[np.asarray(episode_start, dtype=bool)] = 0.0
    history[..., -width:] = obs
    return history


class ModelPolicy:
    """An SB3 model as a :class:`agents.policy.Policy`: the history of ``frame_stack`` frames,
    the observation normalisation of :attr:`normalizer` (when it has one), the model's
    ``predict`` (a recurrent model's LSTM state carried in ``state`` with the history), plus
    ``residual_on``'s action (a classical law, ``training.residual``; it sees the raw
    observation and keeps its own state) with the model's correction within
    ``±residual_bound`` (or, ``residual_mode`` "scale", times the model's gain),
    actions clipped to [-1, 1].  ``state``: None at the
    first call, then what the last call returned.  A policy with a state (an LSTM, a history of
    frames, a stateful law under a residual) called again with neither ``state`` nor
    ``episode_start`` starts afresh at every call, which flies it wrong without an error: it
    warns, once."""

    def __init__(self, model, frame_stack: int = 1, normalizer=None, residual_on=None,
                 residual_bound: float = 1.0, residual_mode: str = ADD) -> None:
        self.model, self.frame_stack, self._normalizer = model, frame_stack, normalizer
        self.residual_on, self.residual_bound = residual_on, residual_bound
        self.residual_mode = residual_mode
        self._stateless_calls = 0  # calls without state or episode_start that returned one

    @property
    def normalizer(self):
        return self._normalizer

    @property
    def observation_size(self) -> int | None:
        """The size of one env observation (the model's input over ``frame_stack``), or None
        where the model declares no observation space."""
        shape = getattr(getattr(self.model, "observation_space", None), "shape", None)
        return shape[0] // self.frame_stack if shape else None

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        if self.observation_size is not None:  # the laws' check (agents.policy)
            check_observation(observation, self.observation_size)
        raw = obs = np.asarray(observation, dtype=np.float32)
        history, recurrent, law_state = state if state is not None else (None, None, None)
        if self.frame_stack > 1:
            obs = history = stack_frames(history, obs, episode_start, self.frame_stack)
        normalizer = self.normalizer
        if normalizer is not None and normalizer.norm_obs:
            obs = normalizer.normalize_obs(obs)
        actions, recurrent = self.model.predict(obs, recurrent, episode_start, deterministic)
        if self.residual_on is not None:  # as agents.residual.ResidualVecEnv trained it
            law_actions, law_state = self.residual_on.predict(raw, law_state, episode_start,
                                                              deterministic=True)
            actions = residual_command(law_actions, actions, self.residual_bound,
                                       self.residual_mode)
        # a policy trained with training.action_bound > 1 acts beyond ±1; the env would clip
        # it, and clipping here keeps every agent's predict() within the env's action space
        carried = (history, recurrent, law_state)
        state_out = None if all(part is None for part in carried) else carried
        self._warn_if_state_dropped(state is None and episode_start is None, state_out)
        return np.clip(actions, -1.0, 1.0), state_out

    def _warn_if_state_dropped(self, stateless: bool, state_out: Any) -> None:
        if not stateless or state_out is None:
            return
        self._stateless_calls += 1
        if self._stateless_calls == 2:  # the first may be an episode's start
            warnings.warn("this agent carries a state between calls (an LSTM, a history of "
                          "frames or a stateful law); pass back what predict returns, "
                          "action, state = agent.predict(obs, state, episode_start): called "
                          "with state=None it starts afresh at every call", stacklevel=3)


def check_unedited(run_dir: Path, config_text: str) -> None:
    """A run folder's config.yaml as it was trained: the sha256 its run.json records (runs
    trained before the record have none, and are read as they are).  The run record itself
    must be there and readable: without it an edited config.yaml could not be told."""
    import hashlib
    import json

    path = run_dir / "run.json"
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise RunFolderError(f"{run_dir} has no run.json (python -m train writes it with the "
                             "config's sha256): not a run folder as trained") from None
    except (OSError, ValueError, RecursionError) as error:
        raise RunFolderError(f"{path} is not a readable run record: {type(error).__name__}")\
            from None
    if not isinstance(record, dict):
        raise RunFolderError(f"{path} is not a run record (a JSON object)")
    recorded = record.get("config_sha256")
    actual = hashlib.sha256(config_text.encode()).hexdigest()
    if recorded is not None and recorded != actual:
        raise RunFolderError(f"{run_dir / 'config.yaml'} changed since the run was trained "
                             f"(run.json records sha256 {str(recorded)[:12]}..., the file has "
                             f"{actual[:12]}...): restore it, or train a new run")


class LearnedAgent(ModelPolicy):
    def __init__(self, run_dir: str | Path, model: str = "best") -> None:
        from chute_env.envs.mars_parachute import MarsParachuteEnv

        run_dir = Path(run_dir)
        if model not in STATS_FILES:
            raise ValueError(f"model must be one of {sorted(STATS_FILES)}, got {model!r}")
        config_path = run_dir / "config.yaml"
        if not config_path.is_file():
            raise RunFolderError(f"{run_dir} is not a run folder (no config.yaml)")
        try:
            text = config_path.read_text()
            check_unedited(run_dir, text)
            raw = load_yaml(text, str(config_path))
        except ConfigError as error:
            raise RunFolderError(str(error)) from None
        except UnicodeDecodeError:
            raise RunFolderError(f"{config_path}: not UTF-8 text") from None
        try:
            config = parse_config(raw)
        except ConfigError as error:
            raise RunFolderError(f"{config_path}: {error}") from None
        self.config = config.to_dict()
        self.algo = config.algo
        self.env_kwargs = config.env_kwargs()  # MarsParachute-v0 settings it was trained with
        model_path = run_dir / f"{model}_model.zip"
        if not model_path.is_file():
            raise RunFolderError(f"no {model_path.name} in {run_dir}")
        try:
            self.model = ALGORITHMS[self.algo].load(model_path, device="cpu")
        except Exception as error:  # a damaged zip fails in many ways (zipfile, torch, pickle)
            raise RunFolderError(f"{model_path} is not a readable {self.algo.upper()} model: "
                                 f"{type(error).__name__}: {error}") from None
        frames = config.training.frame_stack
        single = MarsParachuteEnv(**self.env_kwargs).observation_space.shape
        obs_shape = (single[0] * frames,)
        if self.model.observation_space.shape != obs_shape:
            raise RunFolderError(f"{model_path} observes {self.model.observation_space.shape}, "
                                 f"but its config's env gives observations of shape {single}"
                                 f" x training.frame_stack {frames} = {obs_shape}")
        training = config.training
        bound = training.policy_action_bound
        if not np.allclose(self.model.action_space.high, bound):
            raise RunFolderError(f"{model_path} acts on ±{self.model.action_space.high}, but its "
                                 f"config says training.{training.policy_action_field} {bound}")
        super().__init__(self.model, frames, self._load_stats(
            run_dir / STATS_FILES[model], obs_shape, training.normalize_observations),
            residual_law(training.residual, self.env_kwargs, training.residual_parameters),
            training.residual_bound,
            training.residual_mode)
        self.run_dir = run_dir
        self.name = run_dir.name

    @staticmethod
    def _load_stats(path: Path, obs_shape: tuple, used: bool):
        """The VecNormalize statistics, required when the config says they were used."""
        if not path.is_file():
            if used:
                raise RunFolderError(f"no {path.name} in {path.parent}, but its config says "
                                     "training.normalize_observations: true")
            return None
        with requires_extra("eval"):
            from stable_baselines3.common.vec_env import VecNormalize

        try:
            with open(path, "rb") as handle:
                normalizer = pickle.load(handle)
        except Exception as error:  # unpickling a damaged file fails in many ways
            raise RunFolderError(f"{path} is not readable normalisation statistics: "
                                 f"{type(error).__name__}: {error}") from None
        if not isinstance(normalizer, VecNormalize):
            raise RunFolderError(f"{path} holds a {type(normalizer).__name__}, not VecNormalize "
                                 "statistics")
        # vars(): an unpickled VecNormalize has no venv to forward missing attributes to
        norm_obs = bool(vars(normalizer).get("norm_obs"))
        shape = normalizer.obs_rms.mean.shape if norm_obs else obs_shape
        if norm_obs != used or shape != obs_shape:
            raise RunFolderError(f"{path} (norm_obs {norm_obs}, shape {shape}) does not match "
                                 f"its config (training.normalize_observations {used}, "
                                 f"observations {obs_shape})")
        normalizer.training = False
        return normalizer


def pretrained(name: str) -> LearnedAgent:
    """A learned configuration of ``agents.catalogue`` by name or alias (a shipped agent of
    agents/pretrained/ or an experiment of agents/experiments/; ``flight_agent``: the shipped
    agent for the flight setting)."""
    from agents.catalogue import canonical, learned_configurations

    configurations = learned_configurations()
    key = canonical(name) if isinstance(name, str) else None
    if key not in configurations:
        aliases = sorted(a for c in configurations.values() for a in c.aliases)
        raise ValueError(f"no pretrained agent {name!r}; available: {list(configurations)} "
                         f"(aliases {aliases})"[:400])
    return LearnedAgent(configurations[key].folder)
