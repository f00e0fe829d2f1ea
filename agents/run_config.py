"""What a run folder's ``config.yaml`` holds: the training configuration, validated.

A config has four sections:

``algo``       ``ppo``, ``sac`` (Stable-Baselines3), ``recurrent_ppo`` (an LSTM policy) or
               ``tqc`` (truncated quantile critics; both sb3-contrib)
``env``        MarsParachute-v0 settings (keyword arguments of the env) plus ``num_envs``
``training``   the pipeline: budget, evaluation, checkpoints, normalisation
``algorithm``  keyword arguments of the Stable-Baselines3 algorithm class

Unknown keys, wrong types, values out of their range (:data:`RANGES`) and a text that is not
valid YAML fail with a :class:`ConfigError` that names the key, the value and what is allowed.
Both the training pipeline (``train.config`` reads config files, with their ``base`` chains and
``--set`` overrides) and the loading of a learned agent (``agents.learned``) parse here.
"""


from __future__ import annotations

import copy
import inspect
import math
from dataclasses import asdict, dataclass, field, fields
from types import NoneType
from typing import Any

from chute_env.extras import requires_extra
from chute_env.validation import (
    ENV_BYTES,
    MEMORY_SHARE,
    UsageError,
    check_range,
    memory_budget_bytes,
)

with requires_extra("train"):
    import yaml
    from sb3_contrib import TQC, RecurrentPPO
    from stable_baselines3 import PPO, SAC

ALGORITHMS = {"ppo": PPO, "sac": SAC, "recurrent_ppo": RecurrentPPO, "tqc": TQC}
POLICY_NAMES = {"ppo": "MlpPolicy", "sac": "MlpPolicy", "recurrent_ppo": "MlpLstmPolicy",
                "tqc": "MlpPolicy"}
OFF_POLICY = ("sac", "tqc")  # a replay buffer (checkpointed with the model)
INF = math.inf
SELECT_ON = ("success", "mission")  # training.select_on: what the best model is chosen on
MAX_TIMESTEPS = 10**10  # about 50 days of a core at today's ~2,300 env steps/s
MAX_EVAL_EPISODES = 100_000  # a validation evaluation of minutes, not days
MAX_SEPARATION_SHAPING = 100.0  # ten mission successes per limit's worth of excess
MAX_TORCH_THREADS = 256  # torch's thread pool aborts the process far above the cores it has
# key -> (low, high, low_open): the values a run can work with (numbers only; SAC's ent_coef
# may also be "auto" / "auto_0.1").  The env settings are checked by the env itself.
RANGES = {
    "env.num_envs": (1, INF, False),
    "training.total_timesteps": (1, MAX_TIMESTEPS, False),
    "training.eval_freq": (1, INF, False),
    "training.eval_episodes": (1, MAX_EVAL_EPISODES, False),
    "training.eval_seed": (0, 2**32 - 1, False),
    "training.checkpoint_freq": (1, INF, False),
    "training.torch_threads": (1, MAX_TORCH_THREADS, False),
    "training.frame_stack": (1, 64, False),
    "training.separation_shaping": (0, MAX_SEPARATION_SHAPING, False),
    "algorithm.learning_rate": (0, INF, True),
    "algorithm.n_steps": (1, INF, False),
    "algorithm.batch_size": (2, INF, False),
    "algorithm.n_epochs": (1, INF, False),
    "algorithm.gamma": (0, 1, True),
    "algorithm.gae_lambda": (0, 1, False),
    "algorithm.clip_range": (0, INF, True),
    "algorithm.ent_coef": (0, INF, False),
    "algorithm.vf_coef": (0, INF, False),
    "algorithm.max_grad_norm": (0, INF, True),
    "algorithm.buffer_size": (1, INF, False),
    "algorithm.learning_starts": (0, INF, False),
    "algorithm.tau": (0, 1, True),
    "algorithm.train_freq": (1, INF, False),
    "algorithm.gradient_steps": (1, INF, False),
    "algorithm.target_update_interval": (1, INF, False),
}


@dataclass
class EnvSection:
    randomization: str = "train"  # preset name of chute_env.conditions.PRESETS
    control_rate_hz: float = 10.0
    observe_wind: bool = False
    reward_weights: dict = field(default_factory=dict)  # RewardWeights fields
    navigation_noise: dict = field(default_factory=dict)  # NavigationNoise fields
    thrusters: str = "ideal"  # or "pulsed" (chute_env.hardware)
    navigation: str = "truth"  # or "flight"
    observe_propellant: bool = False
    reward: str = "paper"  # or "mission" (chute_env.mission: the touchdown through the divert)
    # overrides of the MPF vehicle's numbers (chute_env.params.vehicle_from_dict), e.g. the
    # flight-v2 thrusters' Isp: {thrusters: {isp_s: 217.5}}
    vehicle: dict = field(default_factory=dict)
    num_envs: int = 8


@dataclass
class TrainingSection:
    total_timesteps: int = 1_000_000
    eval_freq: int = 50_000  # timesteps between evaluations
    eval_episodes: int = 64  # held-out episodes per evaluation
    eval_seed: int = 1_000_000  # base seed of the evaluation episodes (never used in training)
    checkpoint_freq: int = 100_000  # timesteps between checkpoints
    normalize_observations: bool = True
    normalize_reward: bool = True
    # the policy acts on [-action_bound, action_bound] and the env clips to [-1, 1]: above 1,
    # a tanh-squashed SAC policy can hold full thrust (see chute_env.envs.sb3.WideActionVecEnv)
    action_bound: float = 1.0
    # the policy sees its last frame_stack observations side by side (SB3's VecFrameStack;
    # agents.learned.ModelPolicy keeps the same history when it flies): 1 = the observation only
    frame_stack: int = 1
    # "none", or the classical law whose action the agent's is added to (agents.residual)
    residual: str = "none"
    # the largest correction a residual agent adds to its law's action, a fraction of T_max
    # (agents.residual); 1 = full authority
    residual_bound: float = 1.0
    # how a residual agent's action meets its law's (agents.residual): "add" (added to it) or
    # "scale" (a gain 1 + action on it, from 0: a coast, to 2)
    residual_mode: str = "add"
    # the residual law's constructor arguments in place of its defaults (agents.catalogue.
    # baseline_for), e.g. {coast_s: 6.0}: a run keeps flying the law it trained on when a
    # default of that law moves
    residual_parameters: dict = field(default_factory=dict)
    # what the best model is chosen on: "success" (the success rate within 100 m at the
    # hand-over, then the mean reward) or "mission" (the mission success rate, then the success
    # rate, then the mean reward; train.run's evaluation then flies the preset's validation
    # episodes from eval_seed and scores their touchdowns)
    select_on: str = "success"
    torch_threads: int = 1
    # training only: at each hand-over, minus this weight times the payload's tilt and rate
    # beyond the separation's limits, each as a fraction of its limit (train.shaping); 0: none
    separation_shaping: float = 0.0

    @property
    def bounded_residual(self) -> bool:
        """Whether the agent's corrections are bounded below full authority."""
        return self.residual_bound != 1.0

    @property
    def policy_action_field(self) -> str:
        """The setting that bounds the action space the policy acts on: ``residual_bound`` for
        a bounded residual agent, else ``action_bound``."""
        return "residual_bound" if self.bounded_residual else "action_bound"

    @property
    def policy_action_bound(self) -> float:
        return getattr(self, self.policy_action_field)


@dataclass
class Config:
    algo: str
    env: EnvSection
    training: TrainingSection
    algorithm: dict

    def to_dict(self) -> dict:
        return {"algo": self.algo, "env": asdict(self.env), "training": asdict(self.training),
                "algorithm": copy.deepcopy(self.algorithm)}

    def env_kwargs(self) -> dict:
        kwargs = asdict(self.env)
        kwargs.pop("num_envs")
        for key in ("reward_weights", "navigation_noise", "vehicle"):
            kwargs[key] = kwargs[key] or None
        return kwargs


class ConfigError(UsageError):
    """An invalid config (a command line exits with status 2)."""


def _typed_section(cls, values: Any, section: str):
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ConfigError(f"config section '{section}' must be a mapping, got {values!r}")
    known = {f.name: f for f in fields(cls)}
    for key, value in values.items():
        if key not in known:
            raise ConfigError(f"unknown key '{section}.{key}'; allowed: {sorted(known)}")
        default = cls().__dict__[key]
        _check_type(f"{section}.{key}", value, (type(default),))
        _check_value(f"{section}.{key}", value)
    return cls(**values)


def _check_value(name: str, value: Any) -> None:
    if name in RANGES and isinstance(value, (int, float)) and not isinstance(value, bool):
        low, high, low_open = RANGES[name]
        try:
            check_range(name, value, low, high, low_open)
        except UsageError as error:
            raise ConfigError(str(error)) from None


def _is_a(value: Any, kind: type) -> bool:
    """YAML's scalars as the settings take them: an int is a float too, a bool is no number."""
    if isinstance(value, bool):
        return kind is bool
    if kind is float:
        return isinstance(value, (int, float))
    return isinstance(value, kind)


def _check_type(name: str, value: Any, allowed: tuple[type, ...]) -> None:
    if not any(_is_a(value, kind) for kind in allowed):
        names = " or ".join("None" if kind is NoneType else kind.__name__ for kind in allowed)
        raise ConfigError(f"'{name}' must be of type {names}, got {type(value).__name__} "
                          f"({value!r})")


SCALARS = {"bool": bool, "int": int, "float": float, "str": str, "None": NoneType}


def _scalar_types(parameter: inspect.Parameter) -> tuple[type, ...]:
    """The YAML scalar types an algorithm's parameter takes, from its annotation (``float |
    None``, ``str | float``) or else its default's type; none where it takes no scalar (a
    dict, a callable) or the annotation is not a plain union."""
    annotation = parameter.annotation
    text = annotation.__name__ if isinstance(annotation, type) else str(annotation)
    names = [part.strip() for part in text.split("|")]
    if all(n in SCALARS for n in names):  # an unannotated one reads "_empty": not a scalar
        return tuple(SCALARS[n] for n in names)
    default = parameter.default
    return (type(default),) if isinstance(default, (bool, int, float, str)) else ()


def _check_algorithm(algo: str, values: Any) -> dict:
    if not isinstance(values, dict):
        raise ConfigError(f"config section 'algorithm' must be a mapping, got {values!r}")
    parameters = inspect.signature(ALGORITHMS[algo]).parameters
    reserved = {"self", "policy", "env", "seed", "tensorboard_log", "verbose", "device",
                "_init_setup_model"}
    for key, value in values.items():
        if key not in parameters or key in reserved:
            allowed = sorted(set(parameters) - reserved)
            raise ConfigError(f"unknown key 'algorithm.{key}' for {algo}; allowed: {allowed}")
        scalars = _scalar_types(parameters[key])
        if scalars:
            _check_type(f"algorithm.{key}", value, scalars)
        _check_value(f"algorithm.{key}", value)
    return dict(values)


def _algorithm_value(config: Config, key: str) -> Any:
    """An algorithm setting: the config's, or the algorithm class's default."""
    if key in config.algorithm:
        return config.algorithm[key]
    return inspect.signature(ALGORITHMS[config.algo]).parameters[key].default


def _yaml_number(number: float) -> str:
    """How to write ``number`` so that YAML 1.1 reads a number: a whole number as an integer,
    else with a point and a signed exponent (``1.0e-05``; PyYAML reads ``1e-5`` as text)."""
    if number.is_integer() and abs(number) < 1e15:
        return str(int(number))
    text = repr(number)  # the shortest text that reads back as the same float
    if "e" not in text:
        return text
    mantissa, exponent = text.split("e")
    mantissa += "" if "." in mantissa else ".0"
    return f"{mantissa}e{exponent if exponent[0] in '+-' else '+' + exponent}"


def _refuse_number_text(value: Any, path: str = "") -> None:
    """Refuse a number that YAML read as text (``1e9``, ``3e-4``: YAML 1.1 wants a point and a
    signed exponent), anywhere in a raw config, saying how to write it, and a number that is
    not finite (``.nan``, ``.inf``: no setting takes one, and one deep in ``policy_kwargs``
    reached torch unchecked)."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"'{path}' must be a finite number, got {value!r}")
    if isinstance(value, dict):
        for key, item in value.items():
            _refuse_number_text(item, f"{path}.{key}" if path else str(key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            _refuse_number_text(item, f"{path}[{index}]")
    elif isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            return
        how = (f"write {_yaml_number(number)}" if math.isfinite(number)
               else "every number here must be finite")
        raise ConfigError(f"'{path}': YAML reads {value!r} as text, not a number; {how}")


def parse_config(raw: Any) -> Config:
    if not isinstance(raw, dict):
        raise ConfigError(f"a config must be a mapping with sections algo, env, training, "
                          f"algorithm; got a YAML {type(raw).__name__}")
    _refuse_number_text(raw)
    unknown = set(raw) - {"algo", "env", "training", "algorithm"}
    if unknown:
        raise ConfigError(f"unknown config section(s) {sorted(unknown)}; allowed: "
                          f"['algo', 'env', 'training', 'algorithm']")
    algo = raw.get("algo")
    if algo not in ALGORITHMS:
        raise ConfigError(f"'algo' must be one of {sorted(ALGORITHMS)}, got {algo!r}")
    config = Config(algo, _typed_section(EnvSection, raw.get("env"), "env"),
                    _typed_section(TrainingSection, raw.get("training"), "training"),
                    _check_algorithm(algo, raw.get("algorithm") or {}))
    _check_env(config)
    _check_together(config)
    return config


def _check_env(config: Config) -> None:
    """Build the env settings once so that a bad preset or weight fails before training."""
    from chute_env.envs.mars_parachute import MarsParachuteEnv
    from chute_env.envs.sb3 import ACTION_BOUND_RANGE

    try:
        MarsParachuteEnv(**config.env_kwargs())
    except ValueError as error:
        raise ConfigError(f"config section 'env': {error}") from None
    from agents.residual import (
        ADD,
        NO_RESIDUAL,
        check_residual,
        check_residual_bound,
        check_residual_mode,
        residual_law,
    )

    try:
        check_residual(config.training.residual)
        check_residual_bound(config.training.residual_bound)
        check_residual_mode(config.training.residual_mode)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    try:  # the law built once: an unknown or bad argument fails before training
        residual_law(config.training.residual, config.env_kwargs(),
                     config.training.residual_parameters)
    except ValueError as error:
        raise ConfigError(f"'training.residual_parameters': {error}"[:400]) from None
    if config.training.residual_mode != ADD and (config.training.residual == NO_RESIDUAL
                                                 or config.training.bounded_residual
                                                 or config.training.action_bound != 1.0):
        raise ConfigError(f"'training.residual_mode' {config.training.residual_mode!r} sets a "
                          "gain on a residual agent's law: it needs a training.residual law "
                          f"(got {config.training.residual!r}), training.residual_bound 1 (got "
                          f"{config.training.residual_bound:g}) and training.action_bound 1 "
                          f"(got {config.training.action_bound:g})")
    if config.training.bounded_residual and (config.training.residual == NO_RESIDUAL
                                             or config.training.action_bound != 1.0):
        raise ConfigError(f"'training.residual_bound' {config.training.residual_bound:g} "
                          "bounds a residual agent's corrections: it needs a training.residual "
                          f"law (got {config.training.residual!r}) and training.action_bound 1 "
                          f"(got {config.training.action_bound:g})")
    if config.training.select_on not in SELECT_ON:
        raise ConfigError(f"'training.select_on' must be one of {list(SELECT_ON)}, got "
                          f"{config.training.select_on!r}")
    low, high = ACTION_BOUND_RANGE
    if not low <= config.training.action_bound <= high:
        raise ConfigError(f"'training.action_bound' must be in [{low:g}, {high:g}], got "
                          f"{config.training.action_bound}")


# memory a training run needs (an estimate, to refuse what cannot fit before it starts): its
# envs (chute_env.validation.ENV_BYTES each), an on-policy rollout 4-byte floats of its
# observations (twice: observation and the next one's normalisation copy) and about 8 more per
# step and env (action, reward, value, log-prob, ...)
ROLLOUT_FLOATS_PER_STEP = 8


def memory_estimate_bytes(config: Config) -> int:
    """The memory the config's vector env and rollout buffer take (:data:`ENV_BYTES`)."""
    n = config.env.num_envs
    total = n * ENV_BYTES
    if config.algo not in OFF_POLICY:
        obs = 10 * config.training.frame_stack + 2  # the observation with its options
        total += 4 * _algorithm_value(config, "n_steps") * n * (2 * obs
                                                                  + ROLLOUT_FLOATS_PER_STEP)
    return int(total)


def _check_together(config: Config) -> None:
    """The values that are only wrong together."""
    need, have = memory_estimate_bytes(config), memory_budget_bytes()
    if need > have:
        raise ConfigError(f"env.num_envs = {config.env.num_envs} needs about {need / 2**30:.1f} "
                          f"GiB for its envs and rollouts, more than {MEMORY_SHARE:.0%} of this "
                          f"machine's memory ({have / 2**30:.1f} GiB): use fewer envs (or a "
                          f"shorter algorithm.n_steps)")
    if config.algo not in OFF_POLICY:
        rollout = _algorithm_value(config, "n_steps") * config.env.num_envs
        batch = _algorithm_value(config, "batch_size")
        if not 2 <= batch <= rollout:
            raise ConfigError(f"algorithm.batch_size must be in [2, algorithm.n_steps x "
                              f"env.num_envs = {rollout}] (one rollout), got {batch}")
    else:
        starts = _algorithm_value(config, "learning_starts")
        if starts >= config.training.total_timesteps:
            raise ConfigError(f"algorithm.learning_starts must be below "
                              f"training.total_timesteps ({config.training.total_timesteps}): "
                              f"no update would run; got {starts}")


class _ConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader without aliases (``*a`` repeats an anchored node: a few lines of
    them expand to billions of nodes) and without a key given twice in one mapping (the last
    would silently win)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.events.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.composer.ComposerError(None, None, "a config may not use aliases (*name)",
                                              mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, (str, int, float, bool)):
                if key in seen:  # the repeat is named where it stands
                    raise yaml.constructor.ConstructorError(
                        None, None, f"the key {key!r} is given twice", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep)

    def construct_yaml_int(self, node):
        self._refuse_base_60(node)
        return super().construct_yaml_int(node)

    def construct_yaml_float(self, node):
        self._refuse_base_60(node)
        return super().construct_yaml_float(node)

    def _refuse_base_60(self, node) -> None:
        """YAML 1.1 reads ``1:30`` as 90 (base 60): a time, a ratio or a typo becomes a number
        silently; refused, saying what YAML would have read."""
        if ":" in node.value:
            value = (super().construct_yaml_float(node) if "." in node.value
                     else super().construct_yaml_int(node))
            raise yaml.constructor.ConstructorError(
                None, None, f"YAML reads {node.value!r} as a base-60 number ({value}); write "
                f"{value} or quote it", node.start_mark)


_ConfigLoader.add_constructor("tag:yaml.org,2002:int", _ConfigLoader.construct_yaml_int)
_ConfigLoader.add_constructor("tag:yaml.org,2002:float", _ConfigLoader.construct_yaml_float)


def load_yaml(text: str, what: str) -> Any:
    """The YAML ``text`` read safely, with neither aliases nor repeated keys
    (:class:`_ConfigLoader`); any failure is a :class:`ConfigError` of one line, ``WHAT is not
    valid YAML: ...``, with the line and column where PyYAML has them."""
    try:
        return yaml.load(text, Loader=_ConfigLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as error:
        problem = _yaml_problem(error)
    except (ValueError, TypeError) as error:  # a tag's constructor: "!!int 1e9", "!!float x"
        problem = f"a tagged value cannot be built ({error})"
    except RecursionError:
        problem = "nested too deeply"
    raise ConfigError(f"{what} is not valid YAML: {problem}")


def _yaml_problem(error: yaml.YAMLError) -> str:
    """PyYAML's error on one line: where (line and column, from 1) and what."""
    if not isinstance(error, yaml.MarkedYAMLError) or error.problem_mark is None:
        return " ".join(str(error).split())
    mark = error.problem_mark
    where = f"line {mark.line + 1}, column {mark.column + 1}: {error.problem}"
    if error.context and error.context_mark is not None:
        begun = error.context_mark
        where += (f" ({error.context} that began at line {begun.line + 1}, column "
                  f"{begun.column + 1})")
    return where
