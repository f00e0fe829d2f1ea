"""The benchmark's tables, built from the cache: per configuration and suite the runs, the
across-seed statistics, the median seed and the best classical law; the aggregates over runs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import chute_env
from eval import api, metrics
from eval.benchmark.cache import CACHED_FIGURES, cache_key
from eval.benchmark.manifest import Configuration, Run
from eval.commandline import (
    PROJECT_ROOT,
)
from eval.policies import PolicySpec, law_token
from eval.stats import (
    median_index,
    seed_sd,
    stratified_bootstrap_iqm,
    t_interval,
)
from eval.suites import Suite

FIGURES = {**CACHED_FIGURES, "reachable_success_rate": ("success on reachable %", 100.0, 1)}
ONE_SEED = "n/a (one seed)"


@dataclass(frozen=True)
class Plan:
    configurations: list[Configuration]
    suites: list[Suite]  # the episodes flown (the first --episodes of each)
    full_sizes: dict[str, int]
    classical: list[PolicySpec]
    specs: dict[str, PolicySpec]  # run folder (resolved) -> spec
    out: Path
    cache: Path
    manifest: Path


# --- the tables ---------------------------------------------------------------------------------
def _figures_row(label: str, seed, figures: dict) -> dict:
    return {"label": label, "seed": seed, **{k: figures.get(k) for k in FIGURES}}


def _values(rows: list[dict], key: str) -> list[float]:
    return [r[key] for r in rows if r[key] is not None]


def oracle_coverage(suite: Suite) -> tuple[int, list[int]]:
    """How many flown episodes of ``suite`` have shipped oracle results, and those of them the
    oracle lands within the success radius (0 and none where it has no results)."""
    records, _ = api.oracle_results(suite)
    records = records or {}
    return len(records), sorted(i for i, r in records.items() if metrics.reachable(r))


def build_tables(plan: Plan, entries: dict) -> dict:
    """The content of BENCHMARK.md: per configuration and suite the runs' rows and their
    statistics, the best classical law, the distribution marking; the aggregates over runs."""
    coverage = {suite.name: oracle_coverage(suite) for suite in plan.suites}

    def entry(policy: str, suite: Suite) -> dict:
        cached = entries[cache_key(policy, suite, len(suite.episodes))]
        success = cached["per_episode"]["success"]
        on_reachable = [success[i] for i in coverage[suite.name][1]]
        rate = sum(on_reachable) / len(on_reachable) if on_reachable else None
        return {**cached, "figures": {**cached["figures"], "reachable_success_rate": rate}}

    configurations = []
    aggregates = []
    for configuration in plan.configurations:
        per_suite: list[dict] = []
        for suite in plan.suites:
            runs = [(r, entry(f"model:{r.model_sha256}", suite)) for r in configuration.runs]
            rows = [_figures_row(f"{r.folder}{' (shipped)' if r.shipped else ''}", r.seed,
                                 e["figures"]) for r, e in runs]
            statistics = {}
            for key in FIGURES:
                values = _values(rows, key)
                statistics[key] = {"n": len(values),
                                   "mean": float(np.mean(values)) if values else None,
                                   "ci95": t_interval(values), "sd": seed_sd(values)}
            median = median_index([r["success_rate"] for r in rows])
            classical = {s.name: entry(law_token(s, suite.env), suite) for s in plan.classical}
            laws = {n: {**e["figures"], "privileged": e["privileged"]}
                    for n, e in classical.items()}
            best = metrics.best_classical(laws)
            best_mission = metrics.best_classical(laws, on="mission")
            # eval.api's marking of the suite against the runs' training distribution: the
            # shipped run's (the runs share a configuration); "unmarked" where the summary has
            # no such field
            markings = [e.get("distribution", "unmarked") for _, e in runs]
            shipped = next(m for (r, _), m in zip(runs, markings) if r.shipped)
            per_suite.append({
                "suite": suite.name, "episodes": len(suite.episodes),
                "suite_size": plan.full_sizes[suite.name],
                "oracle_episodes": coverage[suite.name][0],
                "reachable": len(coverage[suite.name][1]), "rows": rows,
                "statistics": statistics, "median": {**rows[median], "run": median},
                "best_classical": None if best is None else _figures_row(
                    best, None, classical[best]["figures"]),
                "best_classical_mission": None if best_mission is None else _figures_row(
                    best_mission, None, classical[best_mission]["figures"]),
                "distribution": "unmarked" if "unmarked" in markings else shipped,
                "outside": any(isinstance(m, dict) and not m["in_distribution"]
                               for m in markings)})
        configurations.append({"name": configuration.name, "selection": configuration.selection,
                               "runs": [_run_record(r) for r in configuration.runs],
                               "suites": per_suite})
        strata = {key: [[r[key] for r in s["rows"]] for s in per_suite]
                  for key in ("success_rate", "mission_success_rate")}
        aggregates.append({"name": configuration.name, "runs": len(configuration.runs),
                           **{key: stratified_bootstrap_iqm(v) for key, v in strata.items()}})
    for spec in plan.classical:
        strata = {key: [[entry(law_token(spec, s.env), s)["figures"][key]] for s in plan.suites]
                  for key in ("success_rate", "mission_success_rate")}
        aggregates.append({"name": spec.name, "runs": 1, "classical": True,
                           **{key: stratified_bootstrap_iqm(v) for key, v in strata.items()}})
    classical_rows = {spec.name: {s.name: entry(law_token(spec, s.env), s)["figures"]
                                  for s in plan.suites} for spec in plan.classical}
    return {"chute_env": chute_env.__version__, "manifest": _shown(plan.manifest),
            "cache": _shown(plan.cache),
            "suites": [s.name for s in plan.suites], "configurations": configurations,
            "aggregates": aggregates, "classical": classical_rows,
            "capped": {s.name: len(s.episodes) for s in plan.suites
                       if len(s.episodes) < plan.full_sizes[s.name]}}


def _shown(path: Path) -> str:
    """``path`` relative to the project's root where it lies inside it."""
    try:
        return str(path.resolve().relative_to(PROJECT_ROOT))
    except ValueError:
        return str(path)


def _run_record(r: Run) -> dict:
    return {"folder": r.folder, "seed": r.seed, "shipped": r.shipped, "command": r.command,
            "timesteps": r.timesteps, "model_sha256": r.model_sha256}
