"""Policies by name: what a worker needs to build a policy and the env settings it flies with.

:func:`resolve_policy` turns a name into a :class:`PolicySpec`: the classical baselines of
``agents.baselines`` (``pd``, ``pid``, ``ff`` / ``ff_pid`` (wind feed-forward), ``zero``) and
of ``agents.guidance`` (``est``, ``zem``, ``mpc``, ``mpc_wind``), the learned configurations
of ``agents.catalogue`` (``agents/pretrained/NAME``, ``agents/experiments/NAME``), a path to a
training run folder (``agents.learned.LearnedAgent``), or a user's ``module:attribute`` (an
object with SB3's ``predict``, its class (instantiated with no arguments) or a zero-argument
factory of one, probed once on a batch of observations before anything flies).  A policy
flies with the env settings it declares (a baseline's or a user object's ``env_kwargs``
attribute, a learned agent's training settings); one that sets a privileged setting
(:data:`PRIVILEGED_SETTINGS`: ``observe_wind=True``, as ``ff`` and ``mpc_wind`` do) is
labelled privileged in its description.  A learned agent declares its
training distribution (its config's randomization and env settings), a user's object may (a
``trained_on`` attribute: a preset name or a ``Randomization``; its ``env_kwargs`` then are its
training env settings); the classical laws declare none.  A spec is small and picklable; the
policy itself is built inside the worker that flies it.
"""

from __future__ import annotations

import inspect
import signal
import threading
from collections.abc import Iterable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from chute_env.conditions import Randomization, resolve_randomization
from eval.commandline import Terminated, UsageError


class PolicyFailed(UsageError):
    """A user's policy raised while flying (its ``predict``): the run stops naming it."""


@contextmanager
def user_code(message: str, error_type: type[Exception] = ValueError):
    """Run a user's code: anything it raises (a BaseException subclass, GeneratorExit,
    SystemExit...) becomes ``error_type("MESSAGE: TYPE: ERROR")``; Ctrl-C and SIGTERM keep their
    meaning."""
    try:
        yield
    except (KeyboardInterrupt, Terminated):
        raise
    except BaseException as error:
        raise error_type(f"{message}: {type(error).__name__}: {error}") from None


BATCH_WIDTH = 16  # vehicles flown side by side in one vector env (the probe's batch too)
PREDICT_LIMIT_S = 60.0  # a user policy's longest predict() call (--policy-timeout-s)

@dataclass(frozen=True)
class PolicySpec:
    """What a worker needs to build a policy and its env.

    ``kind``: "baseline" (``target`` = a classical law of ``agents.catalogue``), "learned"
    (``target`` = run folder) or "user" (``target`` = ``module:attribute``, imported again in the
    worker: only strings travel, so the spec pickles whatever the user's object is).
    ``env_kwargs``: MarsParachute-v0 settings it flies with (``randomization`` excluded, see the
    module docstring).  ``trained_on``: the training distribution a learned agent (or a user
    policy with a ``trained_on`` attribute) declares, a preset name of
    ``chute_env.conditions.PRESETS`` or a ``Randomization``, and ``trained_env`` the env settings
    it was trained with (``randomization`` excluded; :meth:`flown_on` leaves them as they are):
    ``eval.api.training_distribution`` marks a suite in or out of them.  None for the classical
    laws: they declare no training distribution."""

    name: str
    kind: str
    target: str
    env_kwargs: dict = field(default_factory=dict)
    description: str = ""
    trained_on: str | Randomization | None = None
    trained_env: dict | None = None
    predict_limit_s: float = PREDICT_LIMIT_S  # a user policy's longest predict() call

    def build(self):
        if self.kind == "baseline":
            from agents.catalogue import baseline_for

            return baseline_for(self.target, self.env_kwargs)
        if self.kind == "user":
            return TimedPolicy(load_user_policy(self.target, self.predict_limit_s)[0],
                               self.target, self.predict_limit_s)
        import torch

        from agents.learned import LearnedAgent

        torch.set_num_threads(1)  # one core per worker; also fixes the reduction order
        return LearnedAgent(self.target)

    def flown_on(self, suite_env: dict) -> PolicySpec:
        """This policy on a suite: its own control rate and observation options
        (:data:`POLICY_SETTINGS`), everything else the suite's env settings (a learned agent
        trained on the flight hardware flies an ideal suite's ideal thrusters), so every policy
        flies the same task."""
        own = {k: v for k, v in self.env_kwargs.items() if k in POLICY_SETTINGS}
        return replace(self, env_kwargs={**own, **suite_env})


def law_token(spec: PolicySpec, suite_env: dict) -> str:
    """A classical law's identity in the caches of results (``eval.benchmark``,
    ``eval.causal``): ``law:`` and ``agents.catalogue.law_identity`` of the law as it flies a
    suite of ``suite_env``."""
    from agents.catalogue import law_identity

    if spec.kind != "baseline":
        raise ValueError(f"law_token: {spec.name!r} is not a classical law ({spec.kind})")
    return f"law:{law_identity(spec.target, spec.flown_on(suite_env).env_kwargs)}"


def _learned_spec(name: str, run_dir: Path, description: str) -> PolicySpec:
    from agents.learned import LearnedAgent, RunFolderError
    from agents.residual import SCALE, law_text

    # Loaded once here so that a broken run folder is refused before anything flies (the
    # workers load their own copy).
    try:
        agent = LearnedAgent(run_dir)
    except RunFolderError as error:
        raise ValueError(f"policy {name!r}: {error}") from None
    env_kwargs = dict(agent.env_kwargs)
    trained_on = env_kwargs.pop("randomization")
    training = agent.config["training"]
    law = law_text(training["residual"], training.get("residual_parameters"))
    bound = agent.residual_bound
    residual = "" if agent.residual_on is None else (
        f" (a gain on {law})" if agent.residual_mode == SCALE else
        f" (a residual on {law}" + ("" if bound == 1.0 else f", within ±{bound:g} T_max") + ")")
    return PolicySpec(name, "learned", str(run_dir.resolve()), env_kwargs,
                      f"{agent.algo.upper()} agent{residual}, run folder {description}",
                      str(trained_on), dict(env_kwargs))


# Env settings that hand a policy information an onboard system would not have.
PRIVILEGED_SETTINGS = {"observe_wind": "wind observation"}
# what a user's policy may set of the env: its control rate and its observation options (the
# vehicle, the hardware, the navigation, the success radius, the time limit ... are the task)
POLICY_SETTINGS = ("control_rate_hz", "observe_wind", "observe_propellant")


# settings that change the reward only, never an episode's flight or its figures
REWARD_SETTINGS = ("reward", "reward_weights")


def flies_alike(a: dict, b: dict) -> bool:
    """Whether two sets of env settings fly every episode alike (the same resolved settings
    but for the reward)."""
    from chute_env.envs.core import env_settings

    def flight(kwargs: dict):
        given = {k: v for k, v in kwargs.items() if k not in (*REWARD_SETTINGS, "randomization")}
        return env_settings(randomization="nominal", **given)

    return flight(a) == flight(b)


def privileged(env_kwargs: dict) -> list[str]:
    """What the env settings give away (the truthy ones of :data:`PRIVILEGED_SETTINGS`)."""
    return [what for key, what in PRIVILEGED_SETTINGS.items() if env_kwargs.get(key)]


def _described(description: str, env_kwargs: dict) -> str:
    given = privileged(env_kwargs)
    return f"{description} (privileged: {', '.join(given)})" if given else description


def _is_folder(token: str) -> bool:
    """Whether ``token`` names a folder (a name too long for the system, or with a NUL, does
    not)."""
    try:
        return Path(token).is_dir()
    except (OSError, ValueError):
        return False


def resolve_policy(token: str, predict_limit_s: float | None = None) -> PolicySpec:
    """A policy by name (a classical law or a learned configuration of ``agents.catalogue``, an
    alias of a law), run folder, or ``module:attribute`` of a user's policy."""
    from agents.catalogue import canonical, classical_laws, learned_configurations

    if not isinstance(token, str):
        raise ValueError(f"a policy must be a name, a run folder or module:attribute (a "
                         f"string), got {type(token).__name__}")
    if not token.strip():  # '' would be read as the folder "."
        raise ValueError(f"policy {token!r} is empty: give a policy name, a run folder or "
                         "module:attribute")
    key = canonical(token)
    laws, learned = classical_laws(), learned_configurations()
    if key in laws:
        env_kwargs = dict(getattr(laws[key].law_class(), "env_kwargs", {}))
        return PolicySpec(key, "baseline", key, env_kwargs,
                          _described(laws[key].summary, env_kwargs))
    if key in learned and not _is_folder(token):
        run_dir = learned[key].folder
        if not run_dir.is_dir():
            raise ValueError(f"policy {token!r}: no agent at {run_dir}; pass a run folder "
                             f"instead (python -m train ... --out DIR)")
        return _learned_spec(key, run_dir, f"agents/{learned[key].shipped}")
    path = Path(token)
    if _is_folder(token):
        spec = _learned_spec(path.resolve().name, path, str(path))
        check_catalogue_name(spec)
        return spec
    if ":" in token:
        return _user_spec(token.strip(), predict_limit_s or PREDICT_LIMIT_S)
    raise ValueError(f"unknown policy {token!r}: use one of {sorted(laws)}, {list(learned)}, "
                     f"an alias of a law, a run folder or module:attribute")


# the rows of references beside the policies, found by name: no policy may carry these
ORACLE_ROW, HINDSIGHT_ROW = "oracle", "hindsight"
REFERENCE_ROWS = {ORACLE_ROW: "the clairvoyant oracle's row",
                  HINDSIGHT_ROW: "python -m eval.crossover's hindsight envelope"}


def check_catalogue_name(spec: PolicySpec) -> None:
    """A policy may carry a name of ``agents.catalogue`` (a law's, an alias, a learned
    configuration's) only as that policy, and none of :data:`REFERENCE_ROWS`: the unguided row
    (``zero``), the reference and the references' rows are found by name.  ValueError
    otherwise."""
    from agents.catalogue import canonical, classical_laws, learned_configurations

    row = REFERENCE_ROWS.get(spec.name.strip().lower())
    if row is not None:
        raise ValueError(f"policy {spec.target!r} would be named {spec.name!r}, the name of "
                         f"{row}; rename it (a run folder: rename the folder)")
    key = canonical(spec.name)
    laws, learned = classical_laws(), learned_configurations()
    if key in laws:
        genuine = spec.kind == "baseline" and spec.target == key
    elif key in learned:
        genuine = spec.kind == "learned" and Path(spec.target) == learned[key].folder.resolve()
    else:
        return
    if not genuine:
        raise ValueError(f"policy {spec.target!r} would be named {spec.name!r}, the catalogue's "
                         f"policy {key!r}, which it is not (rows are told apart by name: "
                         f"{key!r} would be replaced); rename it (a run folder: rename the "
                         f"folder)")


def load_user_policy(target: str, limit_s: float = PREDICT_LIMIT_S):
    """A user's policy from ``module:attribute`` (an object with SB3's ``predict``, a class
    of such objects, instantiated with no arguments, or a zero-argument factory returning one)
    and the env settings it declares (its ``env_kwargs`` attribute, a dict; default none),
    built within ``limit_s`` (the import and the factory).  Errors are ValueErrors naming the
    policy."""
    try:
        with time_limit(limit_s, "building the policy (its import and factory)"):
            return _load_user_policy(target)
    except PredictTooLong as error:
        raise ValueError(f"policy {target!r}: {error}") from None


def _load_user_policy(target: str):
    import importlib

    module_name, _, attribute = target.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"policy {target!r}: a user policy is 'module:attribute'")
    with user_code(f"policy {target!r}: cannot import {module_name!r}"):
        module = importlib.import_module(module_name)
    obj: object = module
    for part in attribute.split("."):
        with user_code(f"policy {target!r}: {module_name!r}.{attribute} failed"):
            found = hasattr(obj, part)
            obj = getattr(obj, part) if found else None
        if not found:
            raise ValueError(f"policy {target!r}: {module_name!r} has no attribute "
                             f"{attribute!r}")
    if isinstance(obj, type):  # a class (README's MyPolicy): its predict is an instance's
        with user_code(f"policy {target!r}: the class {attribute} could not be instantiated "
                       f"with no arguments ({attribute}())"):
            obj = obj()
        if not callable(getattr(obj, "predict", None)):
            raise ValueError(f"policy {target!r}: the class {attribute} has no "
                             f"predict(observation, state, episode_start, deterministic)")
    elif not callable(getattr(obj, "predict", None)):
        if not callable(obj):
            raise ValueError(f"policy {target!r}: {attribute!r} has no predict() and is not "
                             f"a factory")
        with user_code(f"policy {target!r}: the factory {attribute}() failed"):
            obj = obj()
        if not callable(getattr(obj, "predict", None)):
            raise ValueError(f"policy {target!r}: {attribute}() returned {type(obj).__name__}, "
                             f"which has no predict(observation, state, episode_start, "
                             f"deterministic)")
    with user_code(f"policy {target!r}: reading its env_kwargs failed"):
        env_kwargs = getattr(obj, "env_kwargs", None) or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"policy {target!r}: env_kwargs must be a dict, got "
                         f"{type(env_kwargs).__name__}")
    env_kwargs = {k: v for k, v in env_kwargs.items() if k != "randomization"}
    from chute_env.envs.core import env_settings

    known = set(inspect.signature(env_settings).parameters)
    unknown = sorted(str(k) for k in env_kwargs if k not in known)
    if unknown:
        raise ValueError(f"policy {target!r}: env_kwargs {unknown} are not MarsParachute-v0 "
                         f"settings; it may set only {list(POLICY_SETTINGS)} (how the policy "
                         "is flown)"[:400])
    task = sorted(str(k) for k in env_kwargs if k not in POLICY_SETTINGS)
    if task:
        raise ValueError(f"policy {target!r}: env_kwargs may set only {list(POLICY_SETTINGS)} "
                         f"(how the policy is flown); {task} belong to the task, which is the "
                         "suite's (its env settings and conditions)"[:400])
    return obj, env_kwargs


class PredictTooLong(Exception):
    """A user policy's ``predict`` ran past its time limit."""


@contextmanager
def time_limit(seconds: float, what: str):
    """Raise :class:`PredictTooLong` in the block once ``seconds`` have passed (SIGALRM: in a
    process's main thread, where every worker flies; elsewhere the block runs unlimited)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def expired(signum, frame):
        raise PredictTooLong(f"{what} took more than {seconds:g} s (--policy-timeout-s)")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


class TimedPolicy:
    """A user's policy whose every ``predict`` call is held to ``limit_s`` (a policy that hangs
    stops the run naming it, never the run itself)."""

    def __init__(self, policy, target: str, limit_s: float):
        self.policy, self.target, self.limit_s = policy, target, limit_s

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        with time_limit(self.limit_s, "one predict() call"):
            return self.policy.predict(observation, state=state, episode_start=episode_start,
                                       deterministic=deterministic)


def _probe(target: str, policy, env_kwargs: dict, limit_s: float) -> None:
    """One ``predict`` on a batch of the env's first observations: (n, 1) finite actions."""
    from chute_env.envs.vector import MarsParachuteVectorEnv

    try:
        env = MarsParachuteVectorEnv(num_envs=BATCH_WIDTH, randomization="nominal",
                                     **env_kwargs)
    except (TypeError, ValueError) as error:
        raise ValueError(f"policy {target!r}: its env_kwargs {env_kwargs!r} are refused by "
                         f"MarsParachute-v0: {error}") from None
    obs, _ = env.reset(seed=0)
    with user_code(f"policy {target!r}: predict() failed on a batch of {BATCH_WIDTH} "
                   f"observations of shape {obs.shape[1:]}"):
        with time_limit(limit_s, "predict() on the first observations"):
            out = policy.predict(obs, state=None,
                                 episode_start=np.ones(BATCH_WIDTH, dtype=bool),
                                 deterministic=True)
    if not (isinstance(out, tuple) and len(out) == 2):
        raise ValueError(f"policy {target!r}: predict() must return (actions, state) like "
                         f"SB3, got {type(out).__name__}")
    actions = np.asarray(out[0])
    if actions.shape != (BATCH_WIDTH, 1):
        raise ValueError(f"policy {target!r}: predict() on {BATCH_WIDTH} observations must "
                         f"return actions of shape ({BATCH_WIDTH}, 1), got {actions.shape}")
    real = (np.issubdtype(actions.dtype, np.integer) or np.issubdtype(actions.dtype, np.floating)
            ) and actions.dtype != np.bool_
    if not real:
        raise ValueError(f"policy {target!r}: predict() must return real numbers (floats), "
                         f"got actions of dtype {actions.dtype}")
    if not np.all(np.isfinite(actions)):
        raise ValueError(f"policy {target!r}: predict() returned non-finite actions")


def _user_spec(target: str, predict_limit_s: float) -> PolicySpec:
    policy, env_kwargs = load_user_policy(target, predict_limit_s)
    _probe(target, policy, env_kwargs, predict_limit_s)
    message = f"policy {target!r}: trained_on must name its training distribution"
    with user_code(message):
        trained_on = getattr(policy, "trained_on", None)  # a declared training distribution
    if trained_on is not None:
        if not isinstance(trained_on, (str, Randomization)):
            raise ValueError(f"{message}: a preset name or a Randomization, got "
                             f"{type(trained_on).__name__}")
        try:
            resolve_randomization(trained_on)
        except ValueError as error:
            raise ValueError(f"{message}: {error}") from None
    return PolicySpec(target, "user", target, env_kwargs,
                      _described(f"user policy {target}", env_kwargs), trained_on,
                      dict(env_kwargs) if trained_on is not None else None, predict_limit_s)


def resolve_policies(tokens: Iterable[str], predict_limit_s: float | None = None
                     ) -> list[PolicySpec]:
    """Specs for a list of names (``headline``: ``agents.catalogue.headline_policies()``), each
    flown once (:func:`distinct_specs`)."""
    from agents.catalogue import HEADLINE, headline_policies

    expanded = [name for token in tokens for name in (
        headline_policies() if token.strip().lower() == HEADLINE else (token,))]
    return distinct_specs([resolve_policy(token, predict_limit_s) for token in expanded])


def distinct_specs(specs: Iterable[PolicySpec]) -> list[PolicySpec]:
    """``specs`` with a policy named again (the same law, run folder or user policy, however
    spelt) flown once, and different policies that would show the same name told apart by a
    ``#2`` suffix."""
    out: list[PolicySpec] = []
    seen: dict[str, int] = {}
    flown: set[tuple[str, str]] = set()
    for spec in specs:
        identity = (spec.kind, str(Path(spec.target).resolve()) if spec.kind == "learned"
                    else spec.target)
        if identity in flown:
            continue
        flown.add(identity)
        count = seen.get(spec.name, 0) + 1
        seen[spec.name] = count
        if count > 1:
            spec = replace(spec, name=f"{spec.name}#{count}")
        out.append(spec)
    return out
