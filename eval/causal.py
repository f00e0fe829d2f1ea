"""``python -m eval.causal``: the causal references of a flight suite, per episode, cached.

Example (what the flight reports read)::

    python -m eval.causal --suite flight-heldout-v2 --shipped
    python -m eval.causal --suite flight-heldout --shipped

The clairvoyant oracle (``eval.oracle``) knows each episode's winds from t = 0; a lander knows
its velocity well, its position to the prior's kilometre until the first terrain-relative fix,
and the fix's metres after it.  Per episode of the suite's first ``--episodes`` (the oracle's
300 by default), flown with the env's own compiled step and the suite's navigation and hardware
(``chute_env.envs.core.Descents``; an episode is branched at a moment by
``Descents.snapshot``/``restore``, so the branch flies on bit for bit):

* **truth from the start**: reachable by continuity (``eval.reachable``: full thrust toward
  each side with the truth; the target between the two hand-over offsets) from t = 0, or landed
  by the oracle where its results are shipped;
* **truth from the first fix**: the same test from the first fix, no thrust before it;
* **the side relaxation** (an upper bracket of causal flying, an *estimate*): before the fix the
  lander is told one bit, the side of the target its unguided descent ends on, and thrusts a
  constant fraction a of T_max toward the target until the fix; from the fix, the truth (the
  continuity test).  The fraction is the best of :data:`SIDE_FRACTIONS` over the episodes
  (chosen on the suite itself: it brackets from above, it is not a policy being ranked);
* **per policy** (``--policies``): the policy flies as ``python -m eval`` flies it; where its
  navigation takes its first fix (flight-v2: a valid fix, which a swinging camera does not get;
  flight: the payload passing the TRN start altitude) its episode is branched and the continuity
  test run from there: *reachable at its own fix*.  Also its success and mission success.

Each reference also has its **mission** reach (:func:`reaches`): the episode flown on
from that moment with the truth at a constant mean thrust, a level of :data:`MISSION_LEVELS`
(whole pulses), ends in a hand-over that the lander's divert turns into a mission success
(``chute_env.mission.touchdown``: the separation's safety, the divert's authority and budget,
the pinpoint radius).  The truth from the start is the union of every reference's (each flies
with the truth); the side relaxation's fraction is chosen for the mission on its own.

From these, the **gap split** of a policy's success s (shares of the episodes, which sum to
1 - s): *physics* 1 - R_start (the episodes nobody lands, not even with the truth from t = 0);
*information* R_start - R_obs, where R_obs is the reach at the fix of the stated observable-only
law (:data:`LOWER_BRACKET`: drift null and prior lean before the fix, its own divert after it;
its success is the **lower bracket**: a causal law achieves it); *before-fix guidance* R_obs -
R_own; *after-fix guidance and estimation* R_own - s.  The same split of the mission success on
the mission's reach (:func:`gap_splits`); its after-fix term credits the truth of the winds to
come, which no lander has.  Which figures are bounds: the continuity
test only certifies an episode reachable (a constant thrust level lands it); an episode it does
not certify is *unresolved*, not unreachable, so each R is a lower bound of its reach, and the
split's terms are estimates.  R_start with the oracle's landings is the upper bound of any
policy (exact up to the episodes no solver resolved).  A term can come out negative: a policy
that lands episodes the constant-thrust test does not certify.

``--shipped`` writes ``eval/causal_results/SUITE.json`` (read by ``python -m eval``'s flight
report; nothing is recomputed there); ``--out DIR`` writes ``DIR/SUITE.json``.  A file of this
command for the same suite, version, episodes and mission model keeps its other policies'
entries, and its references while the shipped oracle results it took are the same (a run for
one more policy flies only that policy).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

import chute_env
from agents.catalogue import HEADLINE
from chute_env.envs.core import BODY_NAMES, STATE_KEYS, Descents, EnvSettings, env_settings
from chute_env.hardware import FLIGHT_NAVIGATION
from chute_env.mission import PoweredDescent, touchdown
from chute_env.physics import episode as E
from chute_env.physics import layout as L
from chute_env.physics import navigation as N
from chute_env.record import Conditions
from eval.commandline import (
    PROJECT_ROOT,
    UsageError,
    check_range,
    claim_output,
    command_main,
    description,
    parse_json,
    record_results_file,
    results_folder,
    results_kept,
    write_atomic,
)
from eval.metrics import SUCCESS_RADIUS_M
from eval.mission import descent_of, mission_model
from eval.options import add_episodes, add_policies, add_suite, parse_policies
from eval.policies import BATCH_WIDTH, PolicySpec, law_token
from eval.suites import AD_HOC_PREFIXES, Suite, SuiteError, load_suite

PROG = "python -m eval.causal"
RESULTS_DIR = PROJECT_ROOT / "eval" / "causal_results"
SHA256_HEX = re.compile(r"[0-9a-f]{64}")  # a learned agent's token: its model file's sha256
LAW_DIGEST = re.compile(r"[0-9a-f]{16}")  # a law's token: agents.catalogue.law_identity's digest
DEFAULT_OUT = PROJECT_ROOT / "reports" / "causal_results"
FORMAT = 2  # 2: the mission's reach
DEFAULT_EPISODES = 300
SIDE_FRACTIONS = (0.05, 0.1, 0.2, 0.3, 0.5, 1.0)  # of T_max, toward the target before the fix
LOWER_BRACKET = "flight_law"  # the stated observable-only law
# the constant mean thrusts (of T_max) the mission test flies from a moment to the hand-over
MISSION_LEVELS = tuple(round(-1.0 + 0.2 * k, 1) for k in range(11))
HANDOVER_COLUMNS = ("offset_m", "lateral_speed_m_s", "attitude_deg", "rate_deg_s")
_PAYLOAD = BODY_NAMES.index("payload") * L.BODY
PAYLOAD_THETA = _PAYLOAD + STATE_KEYS.index("theta_rad")
PAYLOAD_OMEGA = _PAYLOAD + STATE_KEYS.index("omega_rad_s")
QUIET = Conditions()  # the nominal episode, in a slot whose episode has ended
Snapshot = dict


# --- branching ---------------------------------------------------------------------------------
def settings_of(suite: Suite) -> EnvSettings:
    """The env settings of the suite's episodes (its own env, nominal randomisation)."""
    return env_settings(**{"randomization": "nominal", **suite.env})


def has_fix(core: Descents) -> np.ndarray:
    """Per slot: whether its navigation has had its first fix (flight-v2: a valid fix taken;
    flight: the payload below the TRN start altitude)."""
    if core.settings.navigation == "flight-v2":
        return core.nav[:, N.FIXES] > 0.0
    altitude = _PAYLOAD + STATE_KEYS.index("z_m")
    return core.states[:, altitude] < core.settings.navigation_sensors.fix_below_altitude_m


def ended(core: Descents) -> np.ndarray:
    return core.outcome[:, E.TERMINATED] | core.outcome[:, E.TRUNCATED]


def pulses(residue: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """The whole-period pulses (-1, 0, 1) whose running mean is ``levels`` (pulse-density
    modulation: a pulsed thruster's minimum on-time would swallow a partial-period command);
    ``residue`` (the level not yet flown) is updated in place."""
    residue += levels
    fired = np.clip(np.rint(residue), -1.0, 1.0)
    residue -= fired
    return fired


def hand_over_states(snapshots: Sequence[Snapshot | None], command: Callable[[int], float]
                     ) -> np.ndarray:
    """The hand-over states of the snapshots' episodes flown on from them at the constant mean
    thrust ``command(i)`` (a fraction of T_max in [-1, 1], flown as whole pulses) each: per
    row the payload's offset [m], lateral velocity [m/s], attitude from vertical [deg] and swing
    rate [deg/s] (:data:`HANDOVER_COLUMNS`); NaN for a missing snapshot or an episode with no
    hand-over (cut off or failed)."""
    states = np.full((len(snapshots), len(HANDOVER_COLUMNS)), np.nan)
    present = {i: s for i, s in enumerate(snapshots) if s is not None}
    by_settings: dict[EnvSettings, list[int]] = {}
    for i, snapshot in present.items():
        by_settings.setdefault(snapshot["settings"], []).append(i)
    for settings, indices in by_settings.items():
        core = Descents(settings, len(indices))
        for slot, i in enumerate(indices):
            core.restore(slot, present[i])
        levels = np.array([command(i) for i in indices], dtype=float)
        residue = np.zeros(len(indices))
        running = ~ended(core)
        while running.any():
            core.step(np.where(running, pulses(residue, levels), 0.0))
            stopped = running & ended(core)
            for slot in np.flatnonzero(stopped).tolist():
                if core.outcome[slot, E.TERMINATED] and not core.outcome[slot, E.FAILED]:
                    theta = core.states[slot, PAYLOAD_THETA]
                    omega = core.states[slot, PAYLOAD_OMEGA]
                    states[indices[slot]] = (core.book[slot, E.FINAL_Y_M],
                                             core.book[slot, E.FINAL_VY_M_S],
                                             math.degrees(E.attitude_from_vertical(theta)),
                                             math.degrees(omega))
                core.load(slot, QUIET)  # flown on unread until every episode has ended
            running &= ~stopped
    return states


def constant(level: float) -> Callable[[int], float]:
    """The same command for every episode."""
    return lambda i: level


def within_reach(plus: np.ndarray, minus: np.ndarray, radius_m: float) -> np.ndarray:
    """The target within ``radius_m`` of the interval between two hand-over offsets (NaN:
    not)."""
    low, high = np.fmin(plus, minus), np.fmax(plus, minus)
    return (low - radius_m <= 0.0) & (0.0 <= high + radius_m)  # NaN compares False


def continuity(snapshots: Sequence[Snapshot | None], radius_m: float = SUCCESS_RADIUS_M
               ) -> np.ndarray:
    """Per snapshot: reachable by continuity from it (the target within ``radius_m`` of the
    interval between the full-thrust hand-over offsets toward +y and -y); False for None."""
    plus, minus = (hand_over_states(snapshots, constant(d))[:, 0] for d in (1.0, -1.0))
    return within_reach(plus, minus, radius_m)


def reaches(snapshot_sets: Sequence[Sequence[Snapshot | None]], descent: PoweredDescent,
            radius_m: float = SUCCESS_RADIUS_M) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per set of snapshots, per snapshot: (the 100 m circle reachable by continuity, as
    :func:`continuity`; the mission reachable: a constant thrust, a level of
    :data:`MISSION_LEVELS` flown as whole pulses with the truth, whose hand-over the lander's
    divert turns into a mission success, ``chute_env.mission.touchdown``, a safe separation
    included); False for None.  Every set at every level flies in one batch (the full-thrust
    levels are continuity's)."""
    flat = [s for snapshots in snapshot_sets for s in snapshots]
    n = len(flat)
    states = hand_over_states([s for _ in MISSION_LEVELS for s in flat],
                              lambda j: MISSION_LEVELS[j // n]).reshape(len(MISSION_LEVELS), n,
                                                                        len(HANDOVER_COLUMNS))
    circle = np.asarray(within_reach(states[MISSION_LEVELS.index(1.0), :, 0],
                                     states[MISSION_LEVELS.index(-1.0), :, 0], radius_m))
    wins = np.array([[not math.isnan(y) and touchdown(y, vy, attitude, rate,
                                                      descent).mission_success
                      for y, vy, attitude, rate in level] for level in states.tolist()],
                    dtype=bool)
    mission = np.asarray(wins.any(axis=0))
    out, start = [], 0
    for snapshots in snapshot_sets:
        end = start + len(snapshots)
        out.append((circle[start:end], mission[start:end]))
        start = end
    return out


def start_snapshots(settings: EnvSettings, episodes: list[Conditions]) -> list[Snapshot]:
    """Each episode as it starts."""
    core = Descents(settings, 1)
    out = []
    for conditions in episodes:
        core.load(0, conditions)
        out.append(core.snapshot(0))
    return out


def open_loop_fix_snapshots(settings: EnvSettings, episodes: list[Conditions],
                            level: Callable[[int], float]) -> list[Snapshot | None]:
    """Each episode flown at the mean thrust ``level(i)`` (a fraction of T_max, in [-1, 1])
    until its first fix, as it stands there; None for an episode that ends before one.  The
    level is flown as whole-period pulses whose running mean it is (:func:`pulses`)."""
    n = len(episodes)
    core = Descents(settings, n)
    for i, conditions in enumerate(episodes):
        core.load(i, conditions)
    levels = np.array([level(i) for i in range(n)], dtype=float)
    residue = np.zeros(n)
    out: list[Snapshot | None] = [None] * n
    running = np.ones(n, dtype=bool)
    while running.any():
        core.step(np.where(running, pulses(residue, levels), 0.0))
        fixed = running & has_fix(core) & ~ended(core)
        for i in np.flatnonzero(fixed).tolist():
            out[i] = core.snapshot(i)
        stopped = running & (fixed | ended(core))
        for i in np.flatnonzero(stopped).tolist():
            core.load(i, QUIET)
        running &= ~stopped
    return out


def policy_fix_snapshots(spec: PolicySpec, suite: Suite) -> tuple[list[Snapshot | None],
                                                                    list[dict]]:
    """The policy (flown on the suite as ``python -m eval`` flies it) at each episode's first
    fix (None: it ended before one), and its episodes' metrics rows with the mission figures."""
    from chute_env.envs.vector import MarsParachuteVectorEnv
    from eval import mission
    from eval.runner import fly

    flown = spec.flown_on(suite.env)
    env = MarsParachuteVectorEnv(num_envs=min(BATCH_WIDTH, len(suite.episodes)),
                                 randomization="nominal", **flown.env_kwargs)
    obs, _ = env.reset(seed=0)
    out: list[Snapshot | None] = [None] * len(suite.episodes)
    waiting = np.zeros(env.num_envs, dtype=bool)  # slots of ours that have had no fix yet
    last = [-1] * env.num_envs

    def observe(env, slot_episode: list[int], done: np.ndarray) -> None:
        for slot, episode in enumerate(slot_episode):
            if episode != last[slot]:  # a new episode in the slot
                last[slot], waiting[slot] = episode, episode >= 0
        fixed = waiting & has_fix(env.core) & ~done
        for slot in np.flatnonzero(fixed).tolist():
            out[slot_episode[slot]] = env.core.snapshot(slot)
        waiting[fixed | done] = False

    rows, _ = fly(flown.build(), env, obs, list(enumerate(suite.episodes)), observer=observe)
    env.close()
    mission.add_mission_figures(rows, descent_of(suite), mission.loaded_propellant_kg(flown, suite))
    return out, rows


# --- the references ----------------------------------------------------------------------------
def oracle_landed(suite: Suite, radius_m: float = SUCCESS_RADIUS_M) -> list:
    """Per episode, whether the shipped oracle lands within ``radius_m`` (0/1; None where it is
    not solved)."""
    from eval.oracle.results import flown_records

    records = flown_records(suite) or {}
    return [None if i not in records else int(records[i]["oracle_miss_m"] <= radius_m)
            for i in range(len(suite.episodes))]


def references(suite: Suite, radius_m: float = SUCCESS_RADIUS_M) -> dict:
    """The policy-free references per episode (module docstring): 0/1 lists ``start``
    (continuity), ``oracle`` (landed by the shipped oracle; None where not solved),
    ``first_fix`` and ``side`` (at the best fraction ``side_fraction``; each fraction's in
    ``side_by_fraction``); and the same for the mission (:func:`reaches`):
    ``mission_start`` (from t = 0, or any of the other references: each flies with the truth),
    ``mission_first_fix``, ``mission_side`` (at its own best fraction ``mission_side_fraction``;
    each in ``mission_side_by_fraction``)."""
    settings, descent = settings_of(suite), descent_of(suite)
    episodes = suite.episodes
    starts = start_snapshots(settings, episodes)
    oracle = oracle_landed(suite, radius_m)
    first_fix = open_loop_fix_snapshots(settings, episodes, constant(0.0))
    unguided = hand_over_states(starts, constant(0.0))[:, 0]
    toward = -np.sign(np.nan_to_num(unguided))  # the one bit: the side of the target
    sides = []
    for fraction in SIDE_FRACTIONS:
        def level(i: int, f: float = fraction) -> float:
            return float(f * toward[i])

        sides.append(open_loop_fix_snapshots(settings, episodes, level))
    (start, mission_start), (fix, mission_first_fix), *side_reach = reaches(
        [starts, first_fix, *sides], descent, radius_m)
    side_by = {f"{f:g}": [int(v) for v in circle]
               for f, (circle, _) in zip(SIDE_FRACTIONS, side_reach)}
    mission_side_by = {f"{f:g}": [int(v) for v in mission]
                       for f, (_, mission) in zip(SIDE_FRACTIONS, side_reach)}

    def best(by: dict) -> str:
        return max(by, key=lambda f: (sum(by[f]), -float(f)))

    return {"start": [int(v) for v in start], "oracle": oracle,
            "first_fix": [int(v) for v in fix],
            "side": side_by[best(side_by)], "side_fraction": float(best(side_by)),
            "side_by_fraction": side_by,
            "mission_start": [int(v) for v in np.any(np.array(
                [mission_start, mission_first_fix, *mission_side_by.values()], dtype=bool),
                axis=0)],
            "mission_first_fix": [int(v) for v in mission_first_fix],
            "mission_side": mission_side_by[best(mission_side_by)],
            "mission_side_fraction": float(best(mission_side_by)),
            "mission_side_by_fraction": mission_side_by}


def policy_token(spec: PolicySpec, suite: Suite) -> str:
    """The policy's identity in the cache: a law's ``eval.policies.law_token`` on ``suite``
    (``law:NAME@DIGEST``), or ``model:SHA256`` of its model."""
    if spec.kind == "baseline":
        return law_token(spec, suite.env)
    from eval.benchmark import MODEL_FILE
    from eval.benchmark.manifest import file_sha256

    return f"model:{file_sha256(Path(spec.target) / MODEL_FILE)}"


POLICY_FIELDS = {"token", "reachable_at_fix", "mission_reachable_at_fix", "fixed", "success",
                 "mission_success"}


def policy_entry(spec: PolicySpec, suite: Suite, radius_m: float = SUCCESS_RADIUS_M) -> dict:
    """A policy's per-episode figures: ``reachable_at_fix`` and ``mission_reachable_at_fix``
    (:func:`reaches` from its first fix), ``fixed`` (a fix came
    before the end), ``success`` and ``mission_success`` (0/1 lists) and its ``token``."""
    snapshots, rows = policy_fix_snapshots(spec, suite)
    [(circle, mission)] = reaches([snapshots], descent_of(suite), radius_m)
    return {"token": policy_token(spec, suite),
            "reachable_at_fix": [int(v) for v in circle],
            "mission_reachable_at_fix": [int(v) for v in mission],
            "fixed": [int(s is not None) for s in snapshots],
            "success": [int(bool(r["success"])) for r in rows],
            "mission_success": [int(bool(r["mission_success"])) for r in rows]}


def truth_start(refs: dict, count: int) -> list[int]:
    """Per episode of the first ``count``: reachable with the truth from t = 0 (continuity, or
    the oracle's landing)."""
    return [int(refs["start"][i] or bool(refs["oracle"][i])) for i in range(count)]


def gap_split(start: list[int], lower: list[int] | None, own: list[int], success: list[int]
              ) -> dict:
    """The split of 1 - success into physics, information, before-fix and after-fix guidance
    (shares of the episodes; module docstring) from the per-episode reach of the truth from the
    start, of the lower bracket at its fix (None: not cached, information and before-fix are
    None) and of the policy at its own fix; the 100 m circle's or the mission's alike."""
    n = len(success)
    start_rate = float(np.mean(start[:n]))
    own_rate, success_rate = float(np.mean(own[:n])), float(np.mean(success))
    obs = None if lower is None else float(np.mean(lower[:n]))
    return {"physics": 1.0 - start_rate,
            "information": None if obs is None else start_rate - obs,
            "before_fix": None if obs is None else obs - own_rate,
            "after_fix": own_rate - success_rate}


def gap_splits(refs: dict, lower: dict | None, own: dict, success: list[int],
               missions: list[int]) -> dict:
    """A policy's two gap splits: ``success`` (the 100 m circle at the hand-over, its reach with
    the oracle's landings) and ``mission`` (:func:`reaches`); ``own``/``lower``: cached
    policy entries (``lower`` None: not cached)."""
    n = len(success)
    return {"success": gap_split(truth_start(refs, n),
                                 None if lower is None else lower["reachable_at_fix"],
                                 own["reachable_at_fix"], success),
            "mission": gap_split(refs["mission_start"],
                                 None if lower is None else lower["mission_reachable_at_fix"],
                                 own["mission_reachable_at_fix"], missions)}


# --- the results file --------------------------------------------------------------------------
def results_path(suite_name: str, folder: Path = RESULTS_DIR) -> Path:
    return Path(folder) / f"{suite_name}.json"


def results_key(suite: Suite, episodes: int, radius_m: float) -> dict:
    """The identity of a results file: the whole suite's, the env version's, the episodes (its
    first ``episodes``), the radius and the mission model its missions are scored with
    (``eval.mission.mission_model``)."""
    return {"suite": suite.name, "suite_version": suite.version, "suite_sha256": suite.sha256,
            "chute_env_version": chute_env.__version__, "episodes": episodes,
            "radius_m": radius_m, "format": FORMAT,
            "mission_model": mission_model(descent_of(suite))}


def read_results(path: Path) -> dict | None:
    """A results file of ours (None: no file); ValueError saying what else it is."""
    if not path.exists():
        return None
    if not path.is_file() or path.is_symlink():
        raise ValueError("not a regular file")
    try:
        data = parse_json(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(str(error)) from None
    if not (isinstance(data, dict) and str(data.get("command", "")).startswith(PROG)
            and isinstance(data.get("key"), dict) and isinstance(data.get("references"), dict)
            and isinstance(data.get("policies"), dict)):
        raise ValueError("its command, key, references or policies are not those it writes")
    if data["key"].get("format") != FORMAT:
        return data  # an older format of ours: its key is not this one's, it is replaced
    n = data["key"].get("episodes")
    if not references_whole(data["references"], n):
        raise ValueError("its references are not those it writes")
    for name, entry in data["policies"].items():
        if not (isinstance(entry, dict) and set(entry) == POLICY_FIELDS
                and isinstance(entry["token"], str)
                and all(zero_one_list(entry[k], n) for k in POLICY_FIELDS - {"token"})):
            raise ValueError(f"its entry of policy {str(name)[:80]!r} is not one this command "
                             "writes")
        if not token_names(entry["token"], str(name)):
            raise ValueError(f"its entry of policy {str(name)[:80]!r} holds another policy's "
                             f"token {entry['token'][:80]!r}")
        if any(r > f for key in ("reachable_at_fix", "mission_reachable_at_fix")
               for r, f in zip(entry[key], entry["fixed"])):
            raise ValueError(f"its entry of policy {str(name)[:80]!r} has an episode reachable "
                             "at a fix it never had")
    return data


REFERENCE_LISTS = ("start", "first_fix", "side", "mission_start", "mission_first_fix",
                   "mission_side")


def zero_one_list(values, n, missing_allowed: bool = False) -> bool:
    """Whether ``values`` is a list of ``n`` episodes' 0/1 (None too, with ``missing_allowed``)."""
    return isinstance(values, list) and len(values) == n and all(
        (v is None and missing_allowed) or (v in (0, 1) and not isinstance(v, float))
        for v in values)


def references_whole(refs: dict, n) -> bool:
    """Whether ``refs`` has every reference :func:`references` writes, each a 0/1 list of ``n``
    episodes (the oracle's may hold None)."""
    def by_fraction(value) -> bool:
        return isinstance(value, dict) and len(value) > 0 and all(
            zero_one_list(v, n) for v in value.values())

    return (isinstance(n, int) and all(zero_one_list(refs.get(k), n) for k in REFERENCE_LISTS)
            and zero_one_list(refs.get("oracle"), n, missing_allowed=True)
            and all(isinstance(refs.get(k), float) for k in ("side_fraction",
                                                              "mission_side_fraction"))
            and by_fraction(refs.get("side_by_fraction"))
            and by_fraction(refs.get("mission_side_by_fraction")))


def token_names(token: str, name: str) -> bool:
    """Whether ``token`` (:func:`policy_token`) can be the policy ``name``'s: a law's is
    ``law:NAME@DIGEST``; a learned agent's is ``model:`` and its model's sha256, under a name
    that is no law's."""
    from agents.catalogue import classical_laws

    if token.startswith("law:"):
        digest = token.removeprefix(f"law:{name}@")
        return digest != token and LAW_DIGEST.fullmatch(digest) is not None
    digest = token.removeprefix("model:")
    return (token.startswith("model:") and SHA256_HEX.fullmatch(digest) is not None
            and name not in classical_laws())


def cached(suite: Suite, folder: Path | None = None) -> dict | None:
    """The causal results in ``folder`` (None: the shipped ones, :data:`RESULTS_DIR`) covering
    the suite's episodes (it may be the first episodes of the cached one: the per-episode lists
    are read to its length); None when there are none."""
    try:
        whole = load_suite(suite.name) if suite.source == "named" else suite
        data = read_results(results_path(suite.name, RESULTS_DIR if folder is None else folder))
    except (ValueError, SuiteError):
        return None
    if data is None:
        return None
    key = data["key"]
    n = len(suite.episodes)
    if not (key.get("suite_sha256") == whole.sha256 and key.get("format") == FORMAT
            and key.get("chute_env_version") == chute_env.__version__
            and key.get("mission_model") == mission_model(descent_of(whole))
            and suite.episodes == whole.episodes[:n] and key.get("episodes", 0) >= n):
        return None
    return data


# --- the reports -------------------------------------------------------------------------------
def report_summary(suite: Suite, specs: list[PolicySpec], by_name: dict[str, list[dict]]
                   ) -> dict:
    """An evaluation summary's ``causal`` entry: ``available`` False with a note on a suite with
    no shipped causal results (or not a flight suite); else the references' reach over the
    flown episodes, the 100 m circle's and the mission's, and per policy (where its identity is
    cached) its reach at its own fix and the gap splits of its success and its mission success
    as flown (:func:`gap_splits`)."""
    from eval.stats import wilson_interval

    command = f"python -m eval.causal --suite {suite.name} --shipped"
    if suite.env.get("navigation") not in FLIGHT_NAVIGATION:
        return {"available": False, "note": "Not a flight suite: no causal references."}
    data = cached(suite)
    if data is None:
        return {"available": False, "note": f"No causal results are shipped for these episodes "
                                            f"of {suite.name}: `{command}` computes them."}
    refs, n = data["references"], len(suite.episodes)
    lower = data["policies"].get(LOWER_BRACKET)

    def reach(values: list) -> dict:
        k = int(sum(bool(v) for v in values[:n]))
        return {"rate": k / n, "ci95": list(wilson_interval(k, n))}

    summaries: dict[str, dict | None] = {}
    out = {"available": True, "episodes": n, "command": command,
           "oracle_solved": sum(v is not None for v in refs["oracle"][:n]),
           "references": {"start": reach(truth_start(refs, n)),
                          "first_fix": reach(refs["first_fix"]),
                          "side": reach(refs["side"]), "side_fraction": refs["side_fraction"],
                          "mission_start": reach(refs["mission_start"]),
                          "mission_first_fix": reach(refs["mission_first_fix"]),
                          "mission_side": reach(refs["mission_side"]),
                          "mission_side_fraction": refs["mission_side_fraction"]},
           "mission_levels": list(MISSION_LEVELS),
           "lower_bracket": LOWER_BRACKET, "lower_bracket_cached": lower is not None,
           "policies": summaries}
    for spec in specs:
        entry = data["policies"].get(spec.name)
        if entry is None or entry["token"] != policy_token(spec, suite):
            summaries[spec.name] = None
            continue
        flown = by_name[spec.name]
        splits = gap_splits(refs, lower, entry, [int(bool(r["success"])) for r in flown],
                            [int(bool(r["mission_success"])) for r in flown])
        summaries[spec.name] = {
            "reachable_at_fix": reach(entry["reachable_at_fix"]),
            "mission_reachable_at_fix": reach(entry["mission_reachable_at_fix"]),
            "split": splits["success"], "mission_split": splits["mission"]}
    return out


def shipped_references(suite: Suite) -> dict | None:
    """The shipped references of a suite (its first cached episodes): ``episodes`` and, per
    reference (``start``, ``side``, ``first_fix``, ``lower_bracket`` where cached), the 0/1 list
    of episodes whose 100 m circle is reached, and under ``mission`` those whose mission is;
    None when none are shipped."""
    try:
        data = read_results(results_path(suite.name))
    except ValueError:
        return None
    if data is None or not isinstance(data["key"].get("episodes"), int):
        return None
    n = data["key"]["episodes"]
    if cached(suite.first(n)) is None:
        return None
    refs = data["references"]
    out = {"episodes": n, "start": truth_start(refs, n), "side": refs["side"],
           "first_fix": refs["first_fix"],
           "mission": {"start": refs["mission_start"], "side": refs["mission_side"],
                       "first_fix": refs["mission_first_fix"]}}
    if LOWER_BRACKET in data["policies"]:
        lower = data["policies"][LOWER_BRACKET]
        out["lower_bracket"] = lower["reachable_at_fix"]
        out["mission"]["lower_bracket"] = lower["mission_reachable_at_fix"]
    return out


# --- the command -------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__))
    add_suite(parser, None, ad_hoc=False)
    add_episodes(parser, None, ad_hoc=False,
                 default_text=f"{DEFAULT_EPISODES}, or all of a smaller suite")
    add_policies(parser, HEADLINE, note="their reach at their own first fix", adds_zero=False)
    parser.add_argument("--out", type=Path, default=None,
                        help="folder of the results file (SUITE.json); a file there is kept "
                             "and extended only when it is this command's own. Default: "
                             f"{DEFAULT_OUT.relative_to(PROJECT_ROOT)}")
    parser.add_argument("--shipped", action="store_true",
                        help="write the shipped results, eval/causal_results/SUITE.json, which "
                             "the flight reports read (the only way to write there)")
    return parser


def validate(args: argparse.Namespace) -> tuple:
    if args.suite.startswith(AD_HOC_PREFIXES):
        raise UsageError("--suite must be a named suite or a suite JSON file (a preset:NAME or "
                         f"draw:NAME suite has no frozen identity), got {args.suite!r}")
    try:
        suite = load_suite(args.suite)
    except SuiteError as error:
        raise UsageError(f"--suite {args.suite}: {error}") from None
    if args.episodes is not None:
        check_range("--episodes", args.episodes, 1, len(suite.episodes))
    count = min(DEFAULT_EPISODES, len(suite.episodes)) if args.episodes is None else args.episodes
    navigation = suite.env.get("navigation")
    if navigation not in FLIGHT_NAVIGATION:
        raise UsageError(f"--suite {args.suite}: the causal references need a flight suite "
                         f"(navigation {' or '.join(FLIGHT_NAVIGATION)}), this one flies "
                         f"navigation={navigation!r}")
    specs = parse_policies(args)
    users = [s.target for s in specs if s.kind == "user"]
    if users:
        raise UsageError(f"--policies: the causal results hold the catalogue's policies; "
                         f"{', '.join(users)} is a user policy (python -m eval flies it)")
    out = results_folder(args.shipped, args.out, RESULTS_DIR, DEFAULT_OUT)
    path = results_path(suite.name, out)
    try:
        data = read_results(path)
    except ValueError as error:
        raise UsageError(f"{path} is not a results file of {PROG} ({error}); it is left as it "
                         "is: move it or choose another --out") from None
    # keyed by the whole suite's identity: a report flies its first episodes
    key = results_key(suite, count, SUCCESS_RADIUS_M)
    suite = suite.first(key["episodes"])
    if data is not None and data["key"] != key:
        print(f"{PROG}: {path} was computed for another suite, env version, episode count or "
              f"file format ({data['key']}); it is replaced", file=sys.stderr)
        data = None
    claim_output(path)
    record_results_file(args, path)
    return suite, specs, path, data, key


def run(suite: Suite, specs: list[PolicySpec], path: Path, data: dict | None, key: dict,
        args: argparse.Namespace, command: str) -> dict:
    n = len(suite.episodes)
    if data is not None and data["references"]["oracle"] == oracle_landed(suite):
        refs = data["references"]  # the file's key is this run's: its references are too
        print(f"{command}\n{suite.name}, {n} episodes: the references of {path}", file=sys.stderr,
              flush=True)
    else:
        print(f"{command}\n{suite.name}, {n} episodes: the references", file=sys.stderr,
              flush=True)
        refs = references(suite)
    data = {"command": command, "key": key, "references": refs,
            "policies": {} if data is None else data["policies"]}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(data, indent=1) + "\n")
    for spec in specs:
        print(f"{PROG}: {spec.name}", file=sys.stderr, flush=True)
        data["policies"][spec.name] = policy_entry(spec, suite)
        write_atomic(path, json.dumps(data, indent=1) + "\n")
    print_table(data)
    print(f"{PROG}: {path}", file=sys.stderr)
    return data


def rate(values: list) -> float:
    return float(np.mean([bool(v) for v in values]))


def print_table(data: dict) -> None:
    refs, policies = data["references"], data["policies"]
    n = data["key"]["episodes"]
    solved = sum(v is not None for v in refs["oracle"])
    print(f"{data['key']['suite']}, {n} episodes: reachable, the 100 m circle / the mission "
          "(certified; the rest unresolved)")
    print(f"  truth from the start        {100 * rate(truth_start(refs, n)):5.1f} % / "
          f"{100 * rate(refs['mission_start']):5.1f} %  (continuity {100 * rate(refs['start']):.1f}"
          f" %, oracle solved {solved})")
    print(f"  truth from the first fix    {100 * rate(refs['first_fix']):5.1f} % / "
          f"{100 * rate(refs['mission_first_fix']):5.1f} %")
    print(f"  side relaxation             {100 * rate(refs['side']):5.1f} % / "
          f"{100 * rate(refs['mission_side']):5.1f} %  (a={refs['side_fraction']:g} / "
          f"{refs['mission_side_fraction']:g}; upper bracket, estimate)")
    lower = policies.get(LOWER_BRACKET)
    print(f"{'policy':<26}{'':9}{'rate':>7}{'reach@fix':>11}{'physics':>9}{'inform.':>9}"
          f"{'pre-fix':>9}{'post-fix':>9}")
    for name, p in policies.items():
        splits = gap_splits(refs, lower, p, p["success"], p["mission_success"])
        for what, rate_key, reach_key in (("success", "success", "reachable_at_fix"),
                                          ("mission", "mission_success",
                                           "mission_reachable_at_fix")):
            cells = [f"{100 * rate(p[rate_key]):7.1f}", f"{100 * rate(p[reach_key]):11.1f}"]
            cells += ["        —" if v is None else f"{100 * v:9.1f}"
                      for v in splits[what].values()]
            print(f"{name if what == 'success' else '':<26}{what:<9}{''.join(cells)}")
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> dict:
    return command_main(PROG, build_parser(), argv, validate, run, interrupted)


def interrupted(args: argparse.Namespace):
    return results_kept(args, "the references and the policies finished so far are kept in "
                              "the results file")


if __name__ == "__main__":
    main()
