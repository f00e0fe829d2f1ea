"""Run policies on a suite's episodes: common random numbers, any number of workers, same result.

Policies
--------
:func:`resolve_policy` turns a name into a :class:`PolicySpec`: the classical baselines of
``agents.baselines`` (``pd``, ``pid``, ``ff`` / ``ff_pid`` (wind feed-forward), ``zero``) and
of ``agents.guidance`` (``est``, ``zem``, ``mpc``, ``mpc_wind``), the learned configurations
of ``agents.catalogue`` (``agents/pretrained/NAME``, ``agents/experiments/NAME``), a path to a
training run folder
(``agents.learned.LearnedAgent``), or a user's ``module:attribute`` (an object with SB3's
``predict`` or a zero-argument factory of one, probed once on a batch of observations before
anything flies).  A policy flies with the env settings it declares (a baseline's or a user
object's ``env_kwargs`` attribute, a learned agent's training settings); one that sets a
privileged setting (:data:`PRIVILEGED_SETTINGS`: ``observe_wind=True``, as ``ff`` and
``mpc_wind`` do) is labelled privileged in its description.  A learned agent declares its
training distribution (its config's randomization and env settings), a user's object may (a
``trained_on`` attribute: a preset name or a ``Randomization``; its ``env_kwargs`` then are its
training env settings); the classical laws declare none.  A spec is small and picklable; the
policy itself is built inside the worker that flies it.

Env settings
------------
Each policy flies with its own env settings: a learned agent with the ``env_kwargs`` it was
trained with (e.g. ``control_rate_hz=5``), the baselines with the env defaults (10 Hz).  The
``randomization`` setting is replaced by ``"nominal"``: every episode is reset with its suite's
*complete* condition dict, so nothing is drawn from the env's stream and every policy meets the
same offset, winds, gust, turbulence seed and dispersions (common random numbers).

Execution and determinism
-------------------------
The episodes are cut into fixed chunks of ``CHUNK_EPISODES`` consecutive suite indices; a chunk is
the unit of work of a worker process (or a Ray task).  A chunk is flown in a native vector env
(``MarsParachuteVectorEnv``, one batched-kernel call per control step) of constant width
``BATCH_WIDTH``: a slot whose episode ends is reloaded with the chunk's next episode; slots without
one keep flying a discarded nominal descent, so every ``predict`` call sees the same batch shape.
The kernel and the baselines act row by row, and a constant batch shape keeps a network's
per-row arithmetic fixed, so an episode's result depends on (policy, conditions) only, never on
the worker, the number of workers or the backend.  Results are returned sorted by episode index.

Rollout
-------
:func:`fly` is the one rollout loop: the chunks here, the paper reproduction's episodes
(``eval.paper.experiments.run_episode``, one slot, trace recorded) and the training-time
evaluation (``train.run.run_episodes``, episodes drawn from seeds) all fly through it.
"""

from __future__ import annotations

import math
import os
import signal
import socket
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from agents.policy import Policy
from chute_env.conditions import Conditions, Randomization, resolve_randomization
from chute_env.envs.core import STATE_KEYS
from chute_env.envs.mars_parachute import BODY_NAMES
from chute_env.physics import layout as L
from chute_env.physics.episode import attitude_from_vertical
from eval.commandline import UsageError


class PolicyFailed(UsageError):
    """A user's policy raised while flying (its ``predict``): the run stops naming it."""


CHUNK_EPISODES = 32  # episodes per work unit (fixed: it is part of the determinism contract)
BATCH_WIDTH = 16  # vehicles flown side by side in one vector env
BACKENDS = ("local", "ray")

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

    def build(self):
        if self.kind == "baseline":
            from agents.catalogue import baseline_for

            return baseline_for(self.target, self.env_kwargs)
        if self.kind == "user":
            return load_user_policy(self.target)[0]
        import torch

        from agents.learned import LearnedAgent

        torch.set_num_threads(1)  # one core per worker; also fixes the reduction order
        return LearnedAgent(self.target)

    def flown_on(self, suite_env: dict) -> PolicySpec:
        """This policy with a suite's env settings (e.g. the flight setting's thrusters and
        navigation): the suite's settings win, so every policy flies the same episodes."""
        if not suite_env:
            return self
        return replace(self, env_kwargs={**self.env_kwargs, **suite_env})


def _learned_spec(name: str, run_dir: Path, description: str) -> PolicySpec:
    from agents.learned import LearnedAgent, RunFolderError

    # Loaded once here so that a broken run folder is refused before anything flies (the
    # workers load their own copy).
    try:
        agent = LearnedAgent(run_dir)
    except RunFolderError as error:
        raise ValueError(f"policy {name!r}: {error}") from None
    env_kwargs = dict(agent.env_kwargs)
    trained_on = env_kwargs.pop("randomization")
    law = agent.config["training"]["residual"]
    bound = agent.residual_bound
    residual = "" if agent.residual_on is None else (
        f" (a residual on {law}" + ("" if bound == 1.0 else f", within ±{bound:g} T_max") + ")")
    return PolicySpec(name, "learned", str(run_dir.resolve()), env_kwargs,
                      f"{agent.algo.upper()} agent{residual}, run folder {description}",
                      str(trained_on), dict(env_kwargs))


# Env settings that hand a policy information an onboard system would not have.
PRIVILEGED_SETTINGS = {"observe_wind": "wind observation"}


def privileged(env_kwargs: dict) -> list[str]:
    """What the env settings give away (the truthy ones of :data:`PRIVILEGED_SETTINGS`)."""
    return [what for key, what in PRIVILEGED_SETTINGS.items() if env_kwargs.get(key)]


def _described(description: str, env_kwargs: dict) -> str:
    given = privileged(env_kwargs)
    return f"{description} (privileged: {', '.join(given)})" if given else description


def resolve_policy(token: str) -> PolicySpec:
    """A policy by name (a classical law or a learned configuration of ``agents.catalogue``, an
    alias of a law), run folder, or ``module:attribute`` of a user's policy."""
    from agents.catalogue import canonical, classical_laws, learned_configurations

    key = canonical(token)
    laws, learned = classical_laws(), learned_configurations()
    if key in laws:
        env_kwargs = dict(laws[key].law_class().env_kwargs)
        return PolicySpec(key, "baseline", key, env_kwargs,
                          _described(laws[key].summary, env_kwargs))
    if key in learned and not Path(token).exists():
        run_dir = learned[key].folder
        if not run_dir.is_dir():
            raise ValueError(f"policy {token!r}: no agent at {run_dir}; pass a run folder "
                             f"instead (python -m train ... --out DIR)")
        return _learned_spec(key, run_dir, f"agents/{learned[key].shipped}")
    path = Path(token)
    if path.is_dir():
        return _learned_spec(path.resolve().name, path, str(path))
    if ":" in token:
        return _user_spec(token.strip())
    raise ValueError(f"unknown policy {token!r}: use one of {sorted(laws)}, {list(learned)}, "
                     f"an alias of a law, a run folder or module:attribute")


def load_user_policy(target: str):
    """A user's policy from ``module:attribute`` (an object with SB3's ``predict``, or a
    zero-argument factory returning one) and the env settings it declares (its ``env_kwargs``
    attribute, a dict; default none).  Errors are ValueErrors naming the policy."""
    import importlib

    module_name, _, attribute = target.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"policy {target!r}: a user policy is 'module:attribute'")
    try:
        module = importlib.import_module(module_name)
    except (Exception, SystemExit) as error:  # any import-time failure of the user's module
        raise ValueError(f"policy {target!r}: cannot import {module_name!r}: "
                         f"{type(error).__name__}: {error}") from None
    obj = module
    for part in attribute.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"policy {target!r}: {module_name!r} has no attribute "
                             f"{attribute!r}")
        obj = getattr(obj, part)
    if not callable(getattr(obj, "predict", None)):
        if not callable(obj):
            raise ValueError(f"policy {target!r}: {attribute!r} has no predict() and is not "
                             f"a factory")
        try:
            obj = obj()
        except (Exception, SystemExit) as error:
            raise ValueError(f"policy {target!r}: the factory {attribute}() failed: "
                             f"{type(error).__name__}: {error}") from None
        if not callable(getattr(obj, "predict", None)):
            raise ValueError(f"policy {target!r}: {attribute}() returned {type(obj).__name__}, "
                             f"which has no predict(observation, state, episode_start, "
                             f"deterministic)")
    env_kwargs = getattr(obj, "env_kwargs", None) or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"policy {target!r}: env_kwargs must be a dict, got "
                         f"{type(env_kwargs).__name__}")
    return obj, {k: v for k, v in env_kwargs.items() if k != "randomization"}


def _probe(target: str, policy, env_kwargs: dict) -> None:
    """One ``predict`` on a batch of the env's first observations: (n, 1) finite actions."""
    from chute_env.envs.vector import MarsParachuteVectorEnv

    try:
        env = MarsParachuteVectorEnv(num_envs=BATCH_WIDTH, randomization="nominal",
                                     **env_kwargs)
    except (TypeError, ValueError) as error:
        raise ValueError(f"policy {target!r}: its env_kwargs {env_kwargs!r} are refused by "
                         f"MarsParachute-v0: {error}") from None
    obs, _ = env.reset(seed=0)
    try:
        out = policy.predict(obs, state=None, episode_start=np.ones(BATCH_WIDTH, dtype=bool),
                             deterministic=True)
    except (Exception, SystemExit) as error:
        raise ValueError(f"policy {target!r}: predict() failed on a batch of "
                         f"{BATCH_WIDTH} observations of shape {obs.shape[1:]}: "
                         f"{type(error).__name__}: {error}") from None
    if not (isinstance(out, tuple) and len(out) == 2):
        raise ValueError(f"policy {target!r}: predict() must return (actions, state) like "
                         f"SB3, got {type(out).__name__}")
    actions = np.asarray(out[0])
    if actions.shape != (BATCH_WIDTH, 1) or not np.issubdtype(actions.dtype, np.number):
        raise ValueError(f"policy {target!r}: predict() on {BATCH_WIDTH} observations must "
                         f"return actions of shape ({BATCH_WIDTH}, 1), got {actions.shape} "
                         f"{actions.dtype}")
    if not np.all(np.isfinite(actions)):
        raise ValueError(f"policy {target!r}: predict() returned non-finite actions")


def _user_spec(target: str) -> PolicySpec:
    policy, env_kwargs = load_user_policy(target)
    _probe(target, policy, env_kwargs)
    trained_on = getattr(policy, "trained_on", None)  # a declared training distribution
    if trained_on is not None:
        try:
            resolve_randomization(trained_on)
        except ValueError as error:
            raise ValueError(f"policy {target!r}: trained_on must name its training "
                             f"distribution: {error}") from None
    return PolicySpec(target, "user", target, env_kwargs,
                      _described(f"user policy {target}", env_kwargs), trained_on,
                      dict(env_kwargs) if trained_on is not None else None)


def resolve_policies(tokens: Iterable[str]) -> list[PolicySpec]:
    """Specs for a list of names (``headline``: ``agents.catalogue.headline_policies()``);
    duplicate display names get a ``#2`` suffix."""
    from agents.catalogue import HEADLINE, headline_policies

    specs, seen = [], {}
    expanded = [name for token in tokens for name in (
        headline_policies() if token.strip().lower() == HEADLINE else (token,))]
    for token in expanded:
        spec = resolve_policy(token)
        count = seen.get(spec.name, 0) + 1
        seen[spec.name] = count
        if count > 1:
            spec = replace(spec, name=f"{spec.name}#{count}")
        specs.append(spec)
    return specs


# --- flying a chunk ------------------------------------------------------------------------------
_CACHE: dict = {}  # per process: spec key -> (policy, vector env, its last observation)


def _key(spec: PolicySpec) -> tuple:
    return spec.name, spec.kind, spec.target, repr(sorted(spec.env_kwargs.items()))


def _policy_and_env(spec: PolicySpec):
    """The process's policy and vector env for ``spec`` (built once) and its last observation."""
    key = _key(spec)
    if key not in _CACHE:
        from chute_env.envs.vector import MarsParachuteVectorEnv

        env = MarsParachuteVectorEnv(num_envs=BATCH_WIDTH, randomization="nominal",
                                     **spec.env_kwargs)
        obs, _ = env.reset(seed=0)
        _CACHE[key] = (spec.build(), env, obs)
    return _CACHE[key]


def run_chunk(spec: PolicySpec, chunk: list[tuple[int, Conditions | dict]],
              record: bool = False) -> list[dict]:
    """Fly the chunk's ``(index, conditions)`` episodes in the process's vector env of ``spec``
    (:func:`fly`); one metrics dict per episode, in index order."""
    policy, env, obs = _policy_and_env(spec)
    try:
        results, obs = fly(policy, env, obs, chunk, record)
    except (Exception, SystemExit) as error:
        if spec.kind != "user":  # our own code: a bug, with its traceback
            raise
        raise PolicyFailed(f"policy {spec.target!r} failed while flying episodes "
                           f"{chunk[0][0]} to {chunk[-1][0]}: {type(error).__name__}: "
                           f"{error}") from None
    _CACHE[_key(spec)] = (policy, env, obs)
    return results


def fly(policy: Policy, env, obs: np.ndarray,
        episodes: list[tuple[int, Conditions | dict]] | int,
        record: bool = False) -> tuple[list[dict], np.ndarray]:
    """The rollout loop: ``policy`` (SB3's ``predict``) flies a ``MarsParachuteVectorEnv``
    whose last observation is ``obs``; returns one metrics dict per episode and the env's last
    observation.

    ``episodes``: ``(index, conditions)`` pairs, loaded one by one into the slots as they free
    up (slots left without one keep flying a discarded descent), results in index order; or a
    count ``n``: the first ``n`` episodes to finish among those the env starts itself (its
    ``reset(seed=..., options=...)``'s, then each slot's next draw from its own stream), in the
    order they finish (``"episode"``: 0, 1, ...).  Each dict holds the metrics of
    :func:`_episode_metrics` and the episode's ``"return"`` (sum of rewards); with ``record``,
    also its trajectory (``"trajectory"``: :data:`TRACE_FIELDS` per control step)."""
    obs = obs.copy()
    width = env.num_envs
    drawn = isinstance(episodes, int)
    queue = [] if drawn else list(episodes)[::-1]
    target = episodes if drawn else len(queue)
    slot_episode = [0 if drawn else -1] * width  # -1: no episode of ours in the slot
    steps = np.zeros(width, dtype=np.int64)
    returns = np.zeros(width)
    traces: list[list | None] = [None] * width

    def start(slot: int) -> None:
        if queue:
            slot_episode[slot], conditions = queue.pop()
            obs[slot] = env.reset_at(slot, options=conditions)
        if record and slot_episode[slot] >= 0:
            bodies = env.states[slot].reshape(L.N_BODIES, L.BODY)  # columns: STATE_KEYS
            traces[slot] = [(float(env.t_s[slot]), 0.0, float(env.wind_m_s[slot]),
                             bodies.T.copy())]

    for slot in range(width):
        start(slot)
    starts = np.ones(width, dtype=bool)
    results: list[dict] = []
    state = None
    while len(results) < target:
        actions, state = policy.predict(obs, state=state, episode_start=starts,
                                        deterministic=True)
        starts = np.zeros(width, dtype=bool)
        obs, rewards, terminated, truncated, info = env.step(actions)
        steps += 1
        returns += rewards
        if record:
            t, thrust, wind, states = info["t_s"], info["thrust_n"], info["wind_m_s"], info["state"]
            for slot in range(width):
                if traces[slot] is not None:
                    traces[slot].append((float(t[slot]), float(thrust[slot]),
                                         float(wind[slot]),
                                         [states[key][slot] for key in STATE_KEYS]))
        for slot in np.flatnonzero(terminated | truncated):
            slot = int(slot)
            if slot_episode[slot] >= 0:
                result = _episode_metrics(info, slot, int(steps[slot]), bool(terminated[slot]))
                result["episode"] = len(results) if drawn else slot_episode[slot]
                result["return"] = float(returns[slot])
                if record:
                    result["trajectory"] = _stack(traces[slot])
                results.append(result)
            steps[slot], returns[slot], starts[slot] = 0, 0.0, True
            slot_episode[slot] = 0 if drawn else -1
            traces[slot] = None
            start(slot)
    if drawn:
        return results[:target], obs
    results.sort(key=lambda r: r["episode"])
    return results, obs


# episodes.csv's column of each final-step figure of the env's info (``final_metrics``): the same
# name where it is a number, else the CSV's established name (``is_success`` is SB3's name, a
# per-body array is one column per body, in BODY_NAMES order)
INFO_COLUMNS = {"miss_distance_m": "miss_distance_m", "final_offset_m": "final_offset_m",
                "lateral_speed_m_s": "lateral_speed_m_s", "fuel_kg": "fuel_kg",
                "impulse_n_s": "impulse_n_s", "saturated_time_s": "saturated_time_s",
                "is_success": "success", "numerical_failure": "numerical_failure",
                "descent_time_s": "descent_time_s"}
PER_BODY_COLUMNS = {"max_attitude_excursion_deg": "peak_attitude_{body}_deg",
                    "rms_attitude_excursion_deg": "rms_attitude_{body}_deg"}
BOOLEAN_COLUMNS = ("success", "numerical_failure")


def _episode_metrics(info: dict, slot: int, steps: int, terminated: bool) -> dict:
    """An episode's row of episodes.csv from the env's final info (:data:`INFO_COLUMNS`,
    :data:`PER_BODY_COLUMNS`), with the hand-over swing, ``timed_out`` and ``steps``."""
    final = info["final_info"]
    out: dict = {}
    for key, column in INFO_COLUMNS.items():
        value = final[key][slot]
        out[column] = bool(value) if column in BOOLEAN_COLUMNS else float(value)
    failed = out["numerical_failure"]
    out.update(timed_out=bool(not terminated and not failed), steps=steps)
    for key, column in PER_BODY_COLUMNS.items():
        values = np.asarray(final[key][slot], dtype=float)
        for b, body in enumerate(BODY_NAMES):
            out[column.format(body=body)] = float(values[b])
    # the payload's swing at the hand-over: its state at the step that crosses it (the step's
    # info, taken before the slot is reloaded); NaN for a numerical failure, as the miss
    payload = BODY_NAMES.index("payload")
    theta, omega = (float(info["state"][key][slot, payload]) for key in ("theta_rad",
                                                                          "omega_rad_s"))
    out["handover_attitude_payload_deg"] = math.nan if failed else math.degrees(
        attitude_from_vertical(theta))
    out["handover_rate_payload_deg_s"] = math.nan if failed else math.degrees(omega)
    return out


# An episode's trajectory, per control step from the start: the time, the thrust of the step
# ending then (0 at the start), the wind at the canopy, each body's state (n, 3) and attitude
# from vertical (n, 3); SI units, bodies in BODY_NAMES order.
TRACE_FIELDS = ("t_s", "thrust_n", "wind_m_s", *STATE_KEYS, "attitude_rad")


def _stack(rows: list) -> dict:
    """The trace of an episode from its rows (time, thrust, wind, one array per state key)."""
    t, thrust, wind, states = zip(*rows, strict=True)
    out = {"t_s": np.array(t), "thrust_n": np.array(thrust), "wind_m_s": np.array(wind)}
    out.update({key: np.array([row[k] for row in states], dtype=float)
                for k, key in enumerate(STATE_KEYS)})
    out["attitude_rad"] = attitude_from_vertical(out["theta_rad"])
    return out


def _run_task(task: tuple) -> tuple:
    """Worker entry point: (policy index, spec, chunk, record) -> (policy index, results)."""
    index, spec, chunk, record = task
    return index, run_chunk(spec, chunk, record)


THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "NUMBA_NUM_THREADS")


def _threads_env() -> None:
    # One core per worker: numpy/torch thread pools would fight each other over 2 cores.
    for var in THREAD_VARIABLES:
        os.environ.setdefault(var, "1")


def spawn_pool(workers: int):
    """A spawn-context pool of ``workers`` single-threaded workers that ignore Ctrl-C.

    The workers are started inside this call with one thread per library in their environment
    and SIGINT ignored, which a spawned interpreter inherits from its first instruction (Ctrl-C
    is the parent's: it terminates the pool, with no traceback from a worker still importing);
    the parent's environment and handler are restored at once (numba refuses a changed
    NUMBA_NUM_THREADS once its own threads run, at its next compilation)."""
    import multiprocessing

    saved = {var: os.environ.get(var) for var in THREAD_VARIABLES}
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    _threads_env()
    try:
        return multiprocessing.get_context("spawn").Pool(workers, initializer=_threads_env)
    finally:
        signal.signal(signal.SIGINT, handler)
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


# --- many chunks ---------------------------------------------------------------------------------
def chunks(episodes: list[Conditions], indices: Iterable[int] | None = None,
           size: int = CHUNK_EPISODES) -> list[list[tuple[int, Conditions]]]:
    """(index, conditions) pairs cut into consecutive chunks of ``size``."""
    pairs = [(i, episodes[i]) for i in (range(len(episodes)) if indices is None else indices)]
    return [pairs[k:k + size] for k in range(0, len(pairs), size)]


def run_policies(specs: list[PolicySpec], episodes: list[Conditions], workers: int = 1,
                 backend: str = "local", progress: Callable[[int], None] | None = None,
                 indices: Iterable[int] | None = None, record: bool = False,
                 chunk_size: int = CHUNK_EPISODES, ray_address: str | None = None
                 ) -> list[list[dict]]:
    """Every policy on every episode (or on ``indices``).  Returns, per spec, the episodes'
    metrics sorted by index; ``progress(n)`` is called as n more episodes finish."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    parts = chunks(episodes, indices, chunk_size)
    tasks = [(p, spec, chunk, record) for p, spec in enumerate(specs) for chunk in parts]
    results: list[list[dict]] = [[] for _ in specs]

    def collect(index: int, rows: list[dict]) -> None:
        results[index].extend(rows)
        if progress is not None:
            progress(len(rows))

    run_tasks(_run_task, tasks, workers, collect, backend, ray_address)
    for rows in results:
        rows.sort(key=lambda r: r["episode"])
    return results


def run_tasks(function, tasks: list[tuple], workers: int, collect, backend: str = "local",
              ray_address: str | None = None) -> None:
    """``collect(*function(task))`` for every task, as each finishes: in this process (one
    worker or one task), in a pool of ``workers`` spawned processes, or as Ray tasks
    (``backend="ray"``, :func:`run_ray`).  ``function`` must be importable (a module-level
    function) for the pool and Ray."""
    if backend == "ray":
        run_ray(function, tasks, workers, collect, ray_address)
    elif workers == 1 or len(tasks) <= 1:
        for task in tasks:
            collect(*function(task))
    else:
        # spawn: fresh interpreters (no inherited numba/torch thread pools); the numba kernels
        # come from the on-disk cache.  Leaving the block terminates the workers: Ctrl-C or an
        # error stops at once, without running the queued tasks.
        with spawn_pool(min(workers, len(tasks))) as pool:
            for result in pool.imap_unordered(function, tasks):
                collect(*result)


def run_ray(function, tasks: list[tuple], workers: int, collect,
            address: str | None) -> None:
    """``collect(*function(task))`` for every task, as Ray tasks of one CPU each, on a local Ray
    of ``workers`` CPUs or the cluster at ``address``; an error or Ctrl-C cancels the rest."""
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("--backend ray needs Ray: pip install 'chute-env[ray]'") from error
    started = False
    if not ray.is_initialized():
        if address:
            _connect_ray(ray, address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    pending = []
    try:
        remote = ray.remote(num_cpus=1)(function)
        pending = [remote.remote(task) for task in tasks]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                collect(*ray.get(ref))
    finally:
        for ref in pending:  # an error or Ctrl-C: the queued tasks are not run
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


RAY_CONNECT_TIMEOUT_S = 10.0  # socket probe of --ray-address


def _connect_ray(ray, address: str) -> None:
    """``ray.init(address)``, or a :class:`~eval.commandline.UsageError` within about a minute:
    a socket probe first (nothing listening, no route, unknown host), then Ray's own connection
    with one attempt (about 40 s against a port that answers but is not Ray)."""
    from eval.commandline import UsageError

    if address != "auto":
        host, _, port = address.removeprefix("ray://").rpartition(":")
        if not (host and port.isdigit() and 0 < int(port) < 65536):
            raise UsageError(f"--ray-address must be HOST:PORT, ray://HOST:PORT or auto, got "
                             f"{address!r}")
        try:
            socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
        except OSError as error:
            raise UsageError(f"--ray-address {address}: cannot connect within "
                             f"{RAY_CONNECT_TIMEOUT_S:g} s ({error})") from None
    os.environ.setdefault("RAY_gcs_server_port_wait_time_s", "1")
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    except Exception as error:  # Ray raises ConnectionError, RuntimeError, its own types...
        raise UsageError(f"--ray-address {address}: Ray did not connect "
                         f"({type(error).__name__}: {error})") from None
