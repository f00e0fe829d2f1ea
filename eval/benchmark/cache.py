"""The benchmark's cache: one entry per (policy, suite, env version, mission model, episodes),
in ``benchmark.json`` beside the table."""

from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path

import chute_env
from eval import api
from eval.benchmark import PROG
from eval.commandline import (
    UsageError,
    parse_json,
    write_atomic,
)
from eval.mission import has_handover, mission_model
from eval.policies import PolicySpec, flies_alike
from eval.suites import Suite, canonical_json

CACHE_FORMAT = 1
# the figures of an evaluation's summary that are cached: key -> (column heading, scale,
# decimals); the success on the reachable episodes is counted when the table is built, from the
# cached per-episode success and the oracle results shipped then (eval.api.oracle_results)
CACHED_FIGURES = {"success_rate": ("success %", 100.0, 1),
                  "mission_success_rate": ("mission success %", 100.0, 1),
                  "miss_p50_m": ("median miss [m]", 1.0, 1),
                  "total_propellant_mean_kg": ("mean total propellant [kg]", 1.0, 2)}
EPISODE_FIELDS = ("success", "mission_success", "numerical_failure", "miss_distance_m",
                  "total_propellant_kg")


# --- the cache ----------------------------------------------------------------------------------
def suite_identity(suite: Suite) -> str:
    """The suite's sha256, with its env settings' when it has any (a flight suite)."""
    if not suite.env:
        return suite.sha256
    env = hashlib.sha256(canonical_json(suite.env).encode()).hexdigest()
    return f"{suite.sha256}+env:{env}"


def cache_key(policy: str, suite: Suite, episodes: int) -> str:
    """``policy`` (``model:SHA256`` of a run, ``eval.policies.law_token`` of a classical law:
    ``law:NAME@DIGEST``), the suite's
    identity, the env version, the mission model and the episodes flown."""
    return f"{policy}|{suite.name}:{suite_identity(suite)}|chute_env {chute_env.__version__}|" \
           f"mission {mission_model()}|{episodes} episodes"


def _number(value, digits: int = 3):
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits)


def cache_entry(policy: str, spec: PolicySpec, suite: Suite, result: api.EvaluationResult
                ) -> dict:
    """What the tables need of one evaluation: the figures, the privileged and distribution
    markings, and the per-episode values (:data:`EPISODE_FIELDS`; miss and propellant None for
    a numerical failure, rounded to 1e-3)."""
    name = result.specs[0].name
    summary = result.summary["policies"][name]
    rows = result.rows[name]
    episodes: dict[str, list] = {}
    for field in EPISODE_FIELDS:
        if field in ("miss_distance_m", "total_propellant_kg"):
            episodes[field] = [None if not has_handover(r) or r[field] is None
                               else _number(r[field]) for r in rows]
        else:
            episodes[field] = [int(bool(r[field])) for r in rows]
    entry = {"policy": policy, "name": name, "kind": spec.kind, "suite": suite.name,
             "suite_sha256": suite_identity(suite), "chute_env": chute_env.__version__,
             "mission_model": mission_model(),
             "episodes": len(rows),
             "figures": {key: summary[key] for key in (*CACHED_FIGURES, "numerical_failures")},
             "privileged": summary["privileged"],
             "flown_env": spec.flown_on(suite.env).env_kwargs,
             "timing": {"wall_s": round(result.timing["wall_s"], 2),
                        "workers": result.timing["workers"]},
             "per_episode": episodes}
    if "distribution" in summary:  # eval.api's in/out-of-distribution marking, where it has one
        entry["distribution"] = distribution_entry(summary["distribution"])
    return entry


def distribution_entry(marking: dict | None) -> dict | None:
    """What an entry keeps of ``eval.api.training_distribution``'s marking."""
    return None if marking is None else {"in_distribution": marking["in_distribution"],
                                         "reason": marking["reason"]}


def remarked(entry: dict, spec: PolicySpec, suite: Suite) -> dict:
    """A cached entry with its distribution marking made again for ``spec`` on ``suite`` (a
    marking depends on the episodes' conditions and the settings alone, not on the flight, so
    a cached result keeps up with the marking's rules without being flown again)."""
    if "distribution" not in entry:
        return entry
    flown = spec.flown_on(suite.env)
    return {**entry, "distribution": distribution_entry(api.training_distribution(flown, suite))}


def flies_as_cached(entry: dict, spec: PolicySpec, suite: Suite) -> bool:
    """Whether a cached entry was flown with the env settings the policy flies the suite with
    now: those it records, or, for an entry written before it recorded them, the policy's own
    settings under the suite's (the rule of chute-env 0.2.0)."""
    then = entry.get("flown_env")
    if not isinstance(then, dict):
        then = {**spec.env_kwargs, **suite.env}
    try:
        return flies_alike(then, spec.flown_on(suite.env).env_kwargs)
    except (TypeError, ValueError):  # a recorded setting the env refuses now: fly it again
        return False


def holds_cache_marker(record) -> bool:
    return (isinstance(record, dict) and str(record.get("command", "")).startswith(PROG)
            and isinstance(record.get("entries"), dict))


def read_cache(path: Path) -> dict:
    """The cache's entries (none for a missing file); :class:`UsageError` for a file that is
    not this command's."""
    if not path.exists():
        return {}
    try:
        record = parse_json(path.read_text())
    except (OSError, ValueError):
        record = None
    if not holds_cache_marker(record) or record.get("format") != CACHE_FORMAT:
        raise UsageError(f"--cache {path} exists and is not an earlier output of {PROG} (a JSON "
                         f"object whose 'command' names it, format {CACHE_FORMAT}); it is left "
                         "as it is: move it or give another --cache")
    entries = record["entries"]
    whole = {key: entry for key, entry in entries.items() if _whole_entry(entry)}
    if len(whole) < len(entries):
        print(f"{PROG}: {len(entries) - len(whole)} entries of --cache {path} are incomplete "
              "(edited?); they are flown again", file=sys.stderr)
    return whole


def _whole_entry(entry) -> bool:
    """Whether a cache entry has everything :func:`cache_entry` writes that the tables read."""
    return (isinstance(entry, dict)
            and isinstance(entry.get("figures"), dict)
            and all(key in entry["figures"] for key in CACHED_FIGURES)
            and isinstance(entry.get("per_episode"), dict)
            and all(isinstance(entry["per_episode"].get(f), list) for f in EPISODE_FIELDS)
            and all(key in entry for key in ("policy", "name", "suite", "episodes",
                                             "privileged")))


def _dump(value, indent: int = 0) -> str:
    """JSON with one key per line and each list of numbers on one line."""
    pad = " " * (indent + 2)
    if isinstance(value, dict) and value:
        items = [f"{pad}{json.dumps(k)}: {_dump(v, indent + 2)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    return json.dumps(value, allow_nan=False)


def still_ours(path: Path, option: str, owned: Callable[[Path], bool]) -> None:
    """Refuse to replace a file that was replaced meanwhile by one this command did not write."""
    if path.exists() and not owned(path):
        raise UsageError(f"{option} {path} was replaced during the run by a file {PROG} did not "
                         "write; it is left as it is")


def _holds_cache(path: Path) -> bool:
    try:
        return holds_cache_marker(parse_json(path.read_text()))
    except (OSError, ValueError):
        return False


def shipped_entries(path: Path) -> dict:
    """The shipped cache's entries, read only (none where it is missing or not readable)."""
    try:
        return read_cache(path)
    except UsageError:
        return {}


def write_cache(path: Path, entries: dict, command: str) -> None:
    """Write the cache (atomically): the entries of this ``chute_env`` version and mission
    model, with those
    another run of the command added to the file meanwhile (``entries`` takes them too)."""
    still_ours(path, "--cache", _holds_cache)
    if path.exists():
        for key, entry in read_cache(path).items():
            entries.setdefault(key, entry)
    current = {k: e for k, e in entries.items()
               if _whole_entry(e) and e.get("chute_env") == chute_env.__version__
               and e.get("mission_model") == mission_model()}
    record = {"command": command, "format": CACHE_FORMAT,
              "note": "cache of python -m eval.benchmark: one entry per (policy, suite, env "
                      "version, episodes); BENCHMARK.md is rendered from it",
              "entries": dict(sorted(current.items()))}
    write_atomic(path, _dump(record) + "\n")
