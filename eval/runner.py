"""Run policies on a suite's episodes: common random numbers, any number of workers, same result.

The policies are ``eval.policies``' specs; the worker pools and Ray are ``eval.workers``.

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
from collections.abc import Callable, Iterable

import numpy as np

from agents.policy import Policy
from chute_env.conditions import Conditions
from chute_env.envs.core import STATE_KEYS
from chute_env.envs.mars_parachute import BODY_NAMES
from chute_env.physics import layout as L
from chute_env.physics.episode import attitude_from_vertical
from chute_env.validation import check_number
from eval.policies import BATCH_WIDTH, PolicyFailed, PolicySpec, user_code
from eval.workers import BACKENDS, WorkerDied, run_tasks

CHUNK_EPISODES = 32  # episodes per work unit (fixed: it is part of the determinism contract)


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
    if spec.kind == "user":
        with user_code(f"policy {spec.target!r} failed while flying episodes {chunk[0][0]} to "
                       f"{chunk[-1][0]}", PolicyFailed):
            results, obs = fly(policy, env, obs, chunk, record)
    else:  # our own code: a bug, with its traceback
        results, obs = fly(policy, env, obs, chunk, record)
    _CACHE[_key(spec)] = (policy, env, obs)
    return results


def fly(policy: Policy, env, obs: np.ndarray,
        episodes: list[tuple[int, Conditions | dict]] | int,
        record: bool = False, observer=None) -> tuple[list[dict], np.ndarray]:
    """The rollout loop: ``policy`` (SB3's ``predict``) flies a ``MarsParachuteVectorEnv``
    whose last observation is ``obs``; returns one metrics dict per episode and the env's last
    observation.

    ``episodes``: ``(index, conditions)`` pairs, loaded one by one into the slots as they free
    up (slots left without one keep flying a discarded descent), results in index order; or a
    count ``n``: the first ``n`` episodes to finish among those the env starts itself (its
    ``reset(seed=..., options=...)``'s, then each slot's next draw from its own stream), in the
    order they finish (``"episode"``: 0, 1, ...).  Each dict holds the metrics of
    :func:`_episode_metrics` and the episode's ``"return"`` (sum of rewards); with ``record``,
    also its trajectory (``"trajectory"``: :data:`TRACE_FIELDS` per control step).
    ``observer(env, slot_episode, done)``, where given, is called after every step, before an
    ended slot is reloaded: the episode index of each slot (-1: none of ours) and the slots
    whose episode ended at the step (their core already holds the env's next draw)."""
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
        if observer is not None:
            observer(env, slot_episode, terminated | truncated)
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
    workers = int(check_number("workers", workers, 1, integer=True))
    parts = chunks(episodes, indices, chunk_size)
    tasks = [(p, spec, chunk, record) for p, spec in enumerate(specs) for chunk in parts]
    results: list[list[dict]] = [[] for _ in specs]

    def collect(index: int, rows: list[dict]) -> None:
        results[index].extend(rows)
        if progress is not None:
            progress(len(rows))

    try:
        run_tasks(_run_task, tasks, workers, collect, backend, ray_address)
    except WorkerDied as error:  # the user's code is the suspect: ours does not end processes
        users = [spec.target for spec in specs if spec.kind == "user"]
        if not users:
            raise
        raise PolicyFailed(f"{error}, flying user policy {' or '.join(map(repr, users))}"
                           ) from None
    for rows in results:
        rows.sort(key=lambda r: r["episode"])
    return results
