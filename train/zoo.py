"""RL Zoo hyperparameter files of the training configs: ``python -m train.zoo`` writes
``train/zoo/<name>.yml`` for every ``train/configs/<name>.yaml``; ``--check`` writes nothing and
exits with status 1 when a checked-in file differs from what it would write.

The configs are the one place of the numbers; a zoo file is derived from its config and its
header comment holds the command that trains it with the RL Zoo (``rl_zoo3``, the ``[zoo]``
extra), run from the repository root::

    python -m rl_zoo3.train --algo ppo --env MarsParachute-v0 --gym-packages chute_env \\
        -conf train/zoo/ppo.yml --eval-freq 100000 --eval-episodes 100 ...

How a config maps onto the RL Zoo (:func:`hyperparams`, :func:`command`):

``env.num_envs``                          ``n_envs``
``env.*`` (the rest)                      ``env_kwargs`` (``Config.env_kwargs()``)
``training.total_timesteps``              ``n_timesteps``
``training.normalize_observations`` and   ``normalize`` (``true``, ``false`` or
``training.normalize_reward``             ``"dict(norm_obs=..., norm_reward=...)"``; the zoo
                                          takes VecNormalize's gamma from ``gamma``, as we do)
``training.action_bound`` (above 1)       ``vec_env_wrapper``: ``WideActionVecEnv`` with ``bound``
``training.frame_stack`` (above 1)        ``vec_env_wrapper``: ``VecFrameStack``, below VecNormalize
``training.residual`` (not ``none``)      ``vec_env_wrapper``: ``ResidualVecEnv``, innermost
                                          (``residual_parameters``: its ``arguments``)
``training.separation_shaping`` (above 0) ``vec_env_wrapper``: ``SeparationShapingVecEnv``,
                                          inside the residual
``algo``                                  ``--algo`` (``recurrent_ppo``: ``ppo_lstm``), ``policy``
``algorithm.*``                           the same keys; ``policy_kwargs`` as a Python string
our monitor's info keywords               ``monitor_kwargs``
``training.eval_freq``, ``eval_episodes``  ``--eval-freq``, ``--eval-episodes`` (command line)
``training.checkpoint_freq``              ``--save-freq`` (command line)
``training.torch_threads``, the device    ``--num-threads``, ``--device cpu`` (command line)
the env settings (those not the default)  ``--eval-env-kwargs`` (command line): RL Zoo 2.8 to
                                          2.9.2 build the evaluation env from the command
                                          line only (:func:`eval_env_kwargs`)

What has no RL Zoo equivalent is listed in each file's header (:func:`unmatched`).  The files
need RL Zoo 2.8 or later: earlier versions do not read ``env_kwargs`` from a hyperparameter
file (they hand it on to the algorithm, which refuses it).
"""

from __future__ import annotations

import argparse
import inspect
import shlex
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from agents.residual import ADD, NO_RESIDUAL, SCALE, ResidualVecEnv, law_text
from agents.run_config import ALGORITHMS, Config
from chute_env.envs.core import env_settings
from chute_env.envs.sb3 import MONITOR_KEYWORDS, WideActionVecEnv
from train.config import CONFIG_DIR, load_config
from train.shaping import SeparationShapingVecEnv

ENV_ID = "MarsParachute-v0"
ROOT = Path(__file__).resolve().parents[1]
ZOO_FOLDER = "train/zoo"  # the files, relative to the repository root (where the command runs)
ZOO_DIR = ROOT / ZOO_FOLDER
LOG_FOLDER = "runs/zoo"  # ignored by git, like python -m train's runs/
WIDE_ACTIONS = f"{WideActionVecEnv.__module__}.{WideActionVecEnv.__qualname__}"
FRAME_STACK = "stable_baselines3.common.vec_env.VecFrameStack"
RESIDUAL = f"{ResidualVecEnv.__module__}.{ResidualVecEnv.__qualname__}"
SHAPING = f"{SeparationShapingVecEnv.__module__}.{SeparationShapingVecEnv.__qualname__}"
# our algo -> the RL Zoo's --algo and the SB3 policy
ZOO_ALGOS = {"ppo": ("ppo", "MlpPolicy"), "sac": ("sac", "MlpPolicy"),
             "tqc": ("tqc", "MlpPolicy"), "recurrent_ppo": ("ppo_lstm", "MlpLstmPolicy")}
# the training settings this module maps (hyperparams, command, unmatched): a new one fails here
# until it is mapped, instead of being left out of the zoo files unsaid
TRAINING_KEYS = {"total_timesteps", "eval_freq", "eval_episodes", "eval_seed", "checkpoint_freq",
                 "normalize_observations", "normalize_reward", "action_bound", "frame_stack",
                 "residual", "residual_bound", "residual_mode", "residual_parameters",
                 "select_on", "torch_threads", "separation_shaping"}


def config_names() -> list[str]:
    """The shipped configurations: the names of ``train/configs/*.yaml``."""
    return sorted(path.stem for path in CONFIG_DIR.glob("*.yaml"))


def zoo_path(name: str) -> Path:
    return ZOO_DIR / f"{name}.yml"


def python_literal(value: dict) -> str:
    """A mapping as the Python expression the RL Zoo evaluates (``dict(a=1, b=[2, 3])``)."""
    text = "dict(" + ", ".join(f"{key}={item!r}" for key, item in value.items()) + ")"
    if eval(text) != value:  # only plain YAML values (numbers, strings, lists, mappings) occur
        raise ValueError(f"{value!r} has no Python literal that evaluates back to it")
    return text


def normalize_setting(config: Config) -> bool | str:
    obs, reward = config.training.normalize_observations, config.training.normalize_reward
    if obs == reward:
        return obs
    return f"dict(norm_obs={obs}, norm_reward={reward})"


def zoo_algo(config: Config) -> tuple[str, str]:
    """The RL Zoo's name of ``config``'s algorithm and its policy."""
    if config.algo not in ZOO_ALGOS:
        raise ValueError(f"train.zoo does not know the RL Zoo's name of algo {config.algo!r}; "
                         f"known: {sorted(ZOO_ALGOS)}")
    return ZOO_ALGOS[config.algo]


def vec_env_wrappers(config: Config) -> list[dict[str, dict]]:
    """What ``python -m train`` wraps around the vector env before VecNormalize, in its order:
    the separation shaping, the residual law, the wide action range, then the history of
    observations."""
    wrappers: list[dict[str, dict]] = []
    if config.training.separation_shaping > 0.0:
        wrappers.append({SHAPING: {"weight": config.training.separation_shaping}})
    if config.training.residual != NO_RESIDUAL:
        bound = ({"bound": config.training.residual_bound}
                 if config.training.bounded_residual else {})
        mode = ({} if config.training.residual_mode == ADD
                else {"mode": config.training.residual_mode})
        arguments = ({"arguments": dict(config.training.residual_parameters)}
                     if config.training.residual_parameters else {})
        wrappers.append({RESIDUAL: {"law": config.training.residual,
                                    "env_kwargs": config.env_kwargs(), **bound, **mode,
                                    **arguments}})
    if config.training.action_bound != 1.0:
        wrappers.append({WIDE_ACTIONS: {"bound": config.training.action_bound}})
    frames = getattr(config.training, "frame_stack", 1)
    if frames != 1:
        wrappers.append({FRAME_STACK: {"n_stack": frames}})
    return wrappers


def hyperparams(config: Config) -> dict[str, Any]:
    """The RL Zoo hyperparameters of ``config`` (the value under the env id)."""
    unknown = {f.name for f in fields(config.training)} - TRAINING_KEYS
    if unknown:
        raise ValueError(f"train.zoo does not map training.{sorted(unknown)} onto the RL Zoo: "
                         "add it to train/zoo.py (a zoo key, a command-line option, or a line of "
                         "unmatched())")
    entry: dict[str, Any] = {
        "policy": zoo_algo(config)[1],
        "n_envs": config.env.num_envs,
        "n_timesteps": config.training.total_timesteps,
        "normalize": normalize_setting(config),
        "env_kwargs": config.env_kwargs(),
        "monitor_kwargs": f"dict(info_keywords={tuple(MONITOR_KEYWORDS)!r})",
    }
    if vec_env_wrappers(config):
        entry["vec_env_wrapper"] = vec_env_wrappers(config)
    for key, value in config.algorithm.items():
        entry[key] = python_literal(value) if key == "policy_kwargs" else value
    return entry


def eval_env_kwargs(config: Config) -> dict[str, Any]:
    """The env settings of ``config`` that differ from the env's defaults: what the RL Zoo's
    evaluation env has to be given on the command line (``--eval-env-kwargs``), because RL Zoo
    2.8 to 2.9.2 build it from the command line's env kwargs only, never from the file's."""
    defaults = inspect.signature(env_settings).parameters
    return {key: value for key, value in config.env_kwargs().items()
            if value != defaults[key].default}


def command(name: str, config: Config) -> list[str]:
    """The ``rl_zoo3`` command line that trains ``name``'s zoo file (from the repository root):
    the settings of ours that the zoo takes from its command line, not from the file."""
    training = config.training
    evaluation = eval_env_kwargs(config)
    return ["python", "-m", "rl_zoo3.train", "--algo", zoo_algo(config)[0], "--env", ENV_ID,
            "--gym-packages", "chute_env", "-conf", f"{ZOO_FOLDER}/{name}.yml",
            "--eval-freq", str(training.eval_freq), "--eval-episodes", str(training.eval_episodes),
            *(["--eval-env-kwargs", *(f"{key}:{value!r}" for key, value in evaluation.items())]
              if evaluation else []),
            "--save-freq", str(training.checkpoint_freq),
            "--num-threads", str(training.torch_threads), "--device", "cpu", "--seed", "0",
            "--log-folder", LOG_FOLDER]


def shell_lines(argv: list[str], width: int = 94) -> list[str]:
    """``argv`` as shell text, never split between an option and its first value, lines
    continued with a backslash: the first line as it is, the others indented by four."""
    groups: list[list[str]] = []
    for token in argv:
        quoted = f'"{token}"' if "'" in token else shlex.quote(token)
        if groups and groups[-1][0].startswith("-") and len(groups[-1]) == 1:
            groups[-1].append(quoted)
        else:
            groups.append([quoted])
    lines = [""]
    for group in (" ".join(g) for g in groups):
        if lines[-1] and len(lines[-1]) + 1 + len(group) > width:
            lines.append("    ")
        lines[-1] += (" " if lines[-1].strip() else "") + group
    return [line + " \\" for line in lines[:-1]] + lines[-1:]


def unmatched(config: Config) -> list[str]:
    """The settings of ``python -m train`` without an RL Zoo equivalent, one line each."""
    training = config.training
    return [
        f"training.eval_seed {training.eval_seed}: ours draws the evaluation episodes from "
        "held-out seeds; the RL Zoo seeds its evaluation env with the training seed (--seed)",
        ("the best model: ours has the highest evaluation mission success rate (then success "
         "rate, then mean reward), the RL Zoo's the highest mean reward"
         if training.select_on == "mission" else
         "the best model: ours has the highest evaluation success rate (then mean reward), the "
         "RL Zoo's the highest mean reward"),
        "checkpoints: ours hold the model, its VecNormalize statistics"
        + (" and the replay buffer"
           if issubclass(ALGORITHMS[config.algo], OffPolicyAlgorithm) else "")
        + " (python -m train --resume); the RL Zoo's (--save-freq) the model alone",
    ]


def differences() -> list[str]:
    """What the RL Zoo does differently with the same settings, one line each."""
    return [
        "the vector env: the RL Zoo steps n_envs single MarsParachute-v0 envs in a DummyVecEnv: "
        "the same episodes as python -m train's batched NativeVecEnv at the same seed "
        "(tests/test_vector_env.py), one kernel call per env and step instead of one per step",
        "the run folder: the RL Zoo writes its own (monitor CSVs, evaluations.npz, config.yml), "
        "not run.json, evaluations.csv and learning_curve.png",
    ]


def comment(lines: list[str], width: int = 98) -> list[str]:
    """``lines`` as YAML comment lines, wrapped at ``width`` characters."""
    out = []
    for line in lines:
        words, current = line.split(" "), "#"
        indent = "#  " if line.startswith("- ") else "#"
        for word in words:
            if len(current) + 1 + len(word) > width and current.strip("# "):
                out.append(current)
                current = indent
            current += " " + word
        out.append(current.rstrip())
    return out


def render(name: str) -> str:
    """The text of ``train/zoo/<name>.yml``: header comment, then the hyperparameters."""
    config = load_config(CONFIG_DIR / f"{name}.yaml")
    header = comment([
        f"RL Zoo hyperparameters of train/configs/{name}.yaml, written by `python -m train.zoo`: "
        "edit the config and rerun it, never this file (tests/test_zoo.py checks that they "
        "agree).  The reasons for the values are the config's comments.",
        "",
        "Train with RL Zoo (pip install -e '.[zoo]'), from the repository root:",
    ])
    header += [f"#   {line}" for line in shell_lines(command(name, config))]
    header += ["#"]
    header += comment([
        "Given on that command line (the RL Zoo has no key for them in this file): "
        "training.eval_freq (--eval-freq), training.eval_episodes (--eval-episodes), "
        "training.checkpoint_freq (--save-freq), training.torch_threads (--num-threads), "
        "the device (cpu)"
        + (", and the env settings again, those that differ from the env's defaults "
           "(--eval-env-kwargs): RL Zoo 2.8 to 2.9.2 build the evaluation env from the command "
           "line's env kwargs, never from env_kwargs here (it would evaluate the default env; "
           "a --env-kwargs given on the command line replaces env_kwargs here)."
           if eval_env_kwargs(config) else "."),
    ])
    if config.training.residual != NO_RESIDUAL:
        law = law_text(config.training.residual, config.training.residual_parameters)
        header += comment([
            f"training.residual {law}: "
            f"vec_env_wrapper {RESIDUAL}, the wrapper python -m train uses (the env flies "
            + ("the law's action times the gain 1 + the agent's)."
               if config.training.residual_mode == SCALE else
               "the law's action plus the agent's"
               + (f", the agent's within ±{config.training.residual_bound:g})."
                  if config.training.bounded_residual else ").")),
        ])
    if config.training.separation_shaping > 0.0:
        header += comment([
            f"training.separation_shaping {config.training.separation_shaping:g}: "
            f"vec_env_wrapper {SHAPING}, the wrapper python -m train uses (at each hand-over, "
            "minus the weight times the payload's tilt and rate beyond the separation limits).",
        ])
    if config.training.action_bound != 1.0:
        header += comment([
            f"training.action_bound {config.training.action_bound:g}: vec_env_wrapper "
            f"{WIDE_ACTIONS}, the wrapper python -m train uses (the policy acts on "
            f"[-{config.training.action_bound:g}, {config.training.action_bound:g}], the env "
            "clips to [-1, 1]).",
        ])
    frames = getattr(config.training, "frame_stack", 1)
    if frames != 1:
        header += comment([
            f"training.frame_stack {frames}: vec_env_wrapper {FRAME_STACK}, below VecNormalize "
            "as in python -m train (the RL Zoo's own frame_stack key would stack the normalised "
            "observations instead).",
        ])
    header += ["#", "# No RL Zoo equivalent:"]
    header += comment([f"- {item}" for item in unmatched(config)])
    header += ["#", "# Different:"]
    header += comment([f"- {item}" for item in differences()])
    body = yaml.safe_dump({ENV_ID: hyperparams(config)}, sort_keys=False,
                          default_flow_style=False, width=100)
    return "\n".join(header) + "\n" + body


def shown(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m train.zoo",
        description="Write the RL Zoo hyperparameter file train/zoo/<name>.yml of every "
                    "training config train/configs/<name>.yaml.")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a file is missing, stale or left over")
    args = parser.parse_args(argv)
    names = config_names()
    expected = {zoo_path(name): render(name) for name in names}
    stale = sorted(set(ZOO_DIR.glob("*.yml")) - set(expected))
    if args.check:
        wrong = [path for path, text in expected.items()
                 if not path.exists() or path.read_text() != text]
        for path in wrong:
            print(f"{shown(path)}: differs from its config (run python -m train.zoo)")
        for path in stale:
            print(f"{shown(path)}: no config train/configs/{path.stem}.yaml")
        return 1 if wrong or stale else 0
    ZOO_DIR.mkdir(exist_ok=True)
    for path, text in expected.items():
        path.write_text(text)
        print(f"wrote {shown(path)}")
    for path in stale:
        path.unlink()
        print(f"removed {shown(path)} (no config train/configs/{path.stem}.yaml)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
