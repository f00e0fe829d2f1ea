"""Evaluate policies from Python: :func:`evaluate` flies them on a suite and returns the results.

``python -m eval`` (``eval.cli``) is this function after the checks of its arguments, followed
by the writing of the output folder (``episodes.csv``, ``summary.json``, the report)::

    from eval.api import evaluate

    result = evaluate(["pd", "zem"], "train-heldout", episodes=100, workers=2)
    result.summary["policies"]["zem"]["success_rate"]   # summary.json's content
    result.rows["zem"][0]["miss_distance_m"]            # episodes.csv's rows, per policy

Every policy flies the same episodes (common random numbers, ``eval.runner``); the statistics
are ``eval.metrics``', the mission figures ``eval.mission``'s, the oracle's row and comparisons
come from the shipped results of ``eval.oracle`` where they match the suite.
"""

from __future__ import annotations

import numbers
import platform
import subprocess
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, fields, is_dataclass
from importlib import metadata
from pathlib import Path

import chute_env
from agents.catalogue import UNGUIDED
from chute_env.conditions import OUTSIDE_FIELDS, Randomization, resolve_randomization
from chute_env.envs.core import EnvSettings
from chute_env.envs.core import env_settings as resolve_env_settings
from chute_env.mission import PoweredDescent, powered_descent
from eval import causal, metrics, mission
from eval.commandline import check_workers
from eval.policies import (
    PolicySpec,
    check_catalogue_name,
    distinct_specs,
    privileged,
    resolve_policies,
)
from eval.runner import run_policies
from eval.suites import Suite, check_frozen_name, check_suite, is_ad_hoc, load_suite
from eval.workers import BACKENDS

DEFAULT_SUITE = "train-heldout"
DEFAULT_REFERENCE = "pd"
EVAL_PACKAGES = ("numpy", "scipy", "numba", "gymnasium", "matplotlib")
LEARNED_PACKAGES = ("stable-baselines3", "torch")  # recorded when a learned agent flies
LOCAL_WORKERS_PER_CPU = 4  # more local worker processes than this only thrash (--workers)


@dataclass(frozen=True)
class EvaluationResult:
    """What :func:`evaluate` returns: the suite flown, the policies (with the env settings they
    flew with), each policy's per-episode rows (``eval.runner`` metrics with the episode's
    ``label`` and the ``eval.mission`` figures; sorted by episode) and the summary (the content
    of ``summary.json``: statistics, comparisons, identity, versions, ``timing``)."""

    suite: Suite
    specs: list[PolicySpec]
    rows: dict[str, list[dict]]
    summary: dict

    @property
    def reference(self) -> str:
        return self.summary["reference"]

    @property
    def timing(self) -> dict:
        """Backend, workers, wall time [s] of the flying, episodes and episodes per second."""
        return self.summary["timing"]


def evaluate(policies: Sequence[str | PolicySpec], suite: str | Suite = DEFAULT_SUITE, *,
             episodes: int | None = None, reference: str | PolicySpec = DEFAULT_REFERENCE,
             seed: int = 0, workers: int = 1, backend: str = "local",
             ray_address: str | None = None, progress: Callable[[int], None] | None = None,
             command: str | None = None, descent: PoweredDescent | dict | None = None,
             unguided: bool = True) -> EvaluationResult:
    """Fly ``policies`` (names as ``python -m eval --policies`` takes them, or specs of
    ``eval.policies.resolve_policy``) on ``suite`` (a name, a suite file, ``preset:NAME``,
    ``draw:NAME``, or a :class:`~eval.suites.Suite`; its first ``episodes`` when given) against
    ``reference`` (added first when missing) and summarise them.  ``seed``: the bootstrap
    resampling's (and a preset:NAME or draw:NAME suite's base seed); ``workers``, ``backend``,
    ``ray_address``: as ``eval.runner.run_policies``; ``progress(n)``: called as n more episodes
    finish; ``command``: how the result is reproduced (the summary's ``command``);
    ``descent``: the lander after the hand-over (``chute_env.mission.PoweredDescent`` or a dict
    of overrides; None: the suite's env's ``powered_descent``, else the defaults);
    ``unguided``: add ``zero`` (the unguided descent, the row to beat) when missing.  Refusals
    are ValueErrors."""
    check_arguments(suite, episodes, seed, workers, backend, ray_address=ray_address,
                    unguided=unguided, command=command)
    # a numpy integer's arithmetic below would overflow its type, and JSON writes no numpy int
    seed, workers = int(seed), int(workers)
    if isinstance(policies, (str, bytes)) or not isinstance(policies, Sequence):
        raise ValueError(f"policies must be a list of policy names or PolicySpecs, got "
                         f"{type(policies).__name__}")
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be a function of the count of episodes finished (or "
                         f"None), got {type(progress).__name__}")
    if isinstance(suite, Suite):
        check_suite(suite, "suite")
        check_frozen_name(suite, "the Suite")
        suite = suite.first(episodes)
    else:
        suite = load_suite(suite, episodes, seed)
    # the lander: the one given, else the suite's own (its env's powered_descent), else the default
    descent = powered_descent(descent if descent is not None
                              else suite.env.get("powered_descent"))
    specs, reference_name = policy_specs(policies, reference, suite, unguided)
    start = time.perf_counter()
    results = run_policies(specs, suite.episodes, workers, backend, progress=progress,
                           ray_address=ray_address)
    wall_s = time.perf_counter() - start
    for spec, rows in zip(specs, results):
        for row in rows:
            row["label"] = suite.labels[row["episode"]]
        mission.add_mission_figures(rows, descent, mission.loaded_propellant_kg(spec, suite))
    by_name = {spec.name: rows for spec, rows in zip(specs, results)}
    n = len(suite.episodes)
    if command is None:
        command = (f"eval.api.evaluate({[s.name for s in specs]!r}, {_token(suite)!r}, "
                   f"episodes={n}, reference={reference_name!r}, seed={seed})")
    summary = summarize(suite, specs, by_name, reference_name, seed, descent)
    summary.update({
        "command": command,
        "versions": provenance(EVAL_PACKAGES + (
            LEARNED_PACKAGES if any(s.kind == "learned" for s in specs) else ())),
        "timing": {"backend": backend, "workers": workers, "wall_s": wall_s,
                   "episodes": n * len(specs), "episodes_per_s": n * len(specs) / wall_s},
        "definitions": DEFINITIONS})
    return EvaluationResult(suite, specs, by_name, summary)


def check_arguments(suite, episodes, seed, workers, backend,
                    names: dict[str, str] | None = None, *, ray_address=None,
                    unguided: object = True, command: object = None,
                    workers_per_cpu: int = LOCAL_WORKERS_PER_CPU) -> None:
    """The one check of what an evaluation is asked (``evaluate``'s arguments; ``python -m
    eval`` calls it with its option names in ``names``): a suite name or Suite, whole numbers
    for the counts and seeds, a known backend, the workers, backend and Ray address by
    ``eval.commandline.check_workers`` (the command lines' rule: locally at most
    ``workers_per_cpu`` workers per CPU, an address only with Ray), ``unguided`` a bool and
    ``command`` a string or None.  ValueError names the argument, the value and what is
    allowed."""
    names = names or {}
    if not isinstance(suite, (str, Suite)):
        raise ValueError(f"{names.get('suite', 'suite')} must be a suite name, a suite file, "
                         f"preset:NAME, draw:NAME or an eval.suites.Suite, got "
                         f"{type(suite).__name__}")
    for name, value, low in (("episodes", episodes, 1), ("seed", seed, 0)):
        if name == "episodes" and value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ValueError(f"{names.get(name, name)} must be a whole number >= {low}, got "
                             f"{value!r}")
        if value < low:
            raise ValueError(f"{names.get(name, name)} must be >= {low}, got {value!r}")
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"{names.get('backend', 'backend')} must be one of {list(BACKENDS)}, "
                         f"got {backend!r}")
    if isinstance(workers, numbers.Integral) and not isinstance(workers, bool):
        workers = int(workers)  # numpy's integers too, as before
    check_workers(workers, backend, ray_address, workers_per_cpu, names)
    if not isinstance(unguided, bool):
        raise ValueError(f"unguided must be True or False, got {unguided!r}"[:300])
    if command is not None and not isinstance(command, str):
        raise ValueError(f"command must be a string or None, got {type(command).__name__}")


def policy_specs(policies: Sequence[str | PolicySpec], reference: str | PolicySpec,
                 suite: Suite, unguided: bool = True) -> tuple[list[PolicySpec], str]:
    """The specs flown, with the suite's env settings (the reference first when it is not among
    them, ``zero`` last when ``unguided`` and it is not), and the reference's name."""
    for what, value in (*(("policies", p) for p in policies), ("reference", reference)):
        if not isinstance(value, (str, PolicySpec)):
            raise ValueError(f"{what} must be policy names or eval.policies.PolicySpec, got "
                             f"{type(value).__name__}")
        if isinstance(value, PolicySpec):
            check_catalogue_name(value)
    specs = distinct_specs([spec for p in policies for spec in (
        [p] if isinstance(p, PolicySpec) else resolve_policies([p]))])
    if not specs:
        raise ValueError("no policies to evaluate")
    if not isinstance(reference, PolicySpec):
        reference = resolve_policies([reference])[0]
    if reference.name not in [s.name for s in specs]:
        specs.insert(0, reference)
    if unguided and UNGUIDED not in [s.name for s in specs]:
        specs.append(resolve_policies([UNGUIDED])[0])
    return [spec.flown_on(suite.env) for spec in specs], reference.name


def summarize(suite: Suite, specs: list[PolicySpec], by_name: dict[str, list[dict]],
              reference: str, seed: int, descent: PoweredDescent | None = None) -> dict:
    """The summary's statistics and identity: per policy ``eval.metrics`` (and the mission
    figures, the oracle comparison where shipped, the rank, the paired differences and the
    benchmark bar against the reference, the comparison with ``zero``, bootstrap seeds from
    ``seed``)."""
    descent = descent or PoweredDescent()
    ref_rows = by_name[reference]
    unguided = by_name.get(UNGUIDED)
    winds = [c.wind_m_s for c in suite.episodes]
    records, oracle = oracle_results(suite)
    entries = {}
    for spec in specs:
        rows = by_name[spec.name]
        entry = metrics.summarize(rows)
        entry.update(metrics.mission_summary(rows))
        entry["guided"] = mission.is_guided(rows)
        entry["separation_sensitivity"] = mission.separation_sensitivity(rows, descent)
        entry.update({"kind": spec.kind, "description": spec.description,
                      "privileged": privileged(spec.env_kwargs),
                      "env_kwargs": env_settings(spec),
                      "trained_on": distribution_name(spec.trained_on),
                      "distribution": training_distribution(spec, suite),
                      "source": spec.target})
        if records:
            entry["oracle_relative"] = metrics.oracle_relative(rows, records)
        entries[spec.name] = entry
    best = metrics.best_classical(entries)
    best_mission = metrics.best_classical(entries, on="mission")
    ranks = metrics.ranking(entries)
    for k, spec in enumerate(specs):
        entry = entries[spec.name]
        entry["rank"] = ranks[spec.name]
        if unguided is not None and spec.name != UNGUIDED:
            entry["versus_unguided"] = metrics.versus_unguided(
                unguided, by_name[spec.name], seed=seed + 1000 * k + 700)
        if spec.name != reference:
            entry["paired_vs_reference"] = metrics.paired_differences(
                ref_rows, by_name[spec.name], seed=seed + 1000 * k)
            entry["benchmark_bar"] = metrics.full_bar(
                ref_rows, by_name[spec.name], winds, by_name[best] if best else None,
                yardstick=spec.name == best, seed=seed + 1000 * k + 500)
    return {
        "suite": {"name": suite.name, "version": suite.version, "sha256": suite.sha256,
                  "source": suite.source if suite.source != "named" else "eval/suites/"
                  f"{suite.name}.json", "description": suite.description,
                  "episodes": len(suite.episodes)},
        "reference": reference,
        "best_classical": best,
        "best_classical_mission": best_mission,
        "policies": entries,
        "oracle": oracle,
        "causal": causal.report_summary(suite, specs, by_name),
        "powered_descent": descent.to_dict(),
    }


def _token(suite: Suite) -> str:
    """How ``--suite`` names the suite (its name, its file, ``preset:NAME``, ``draw:NAME``)."""
    return suite.name if suite.source == "named" else suite.source or suite.name


def oracle_results(suite: Suite) -> tuple[dict[int, dict] | None, dict]:
    """The shipped oracle records of the flown episodes
    (``eval.oracle.results.oracle_metrics``, keyed by the suite's sha256 and the env version:
    the suite's own, or those of the whole named suite or suite file it is the first episodes
    of) and the summary's ``oracle`` entry."""
    from eval.oracle.results import flown_records

    token = _token(suite)
    ad_hoc = is_ad_hoc(suite)
    # an ad-hoc suite reaches the oracle as the suite.json an evaluation writes of it
    command = f"python -m eval.oracle --suite {'suite.json' if ad_hoc else token} --shipped"
    records = flown_records(suite, token)
    if not records:
        what = (f"a {suite.source.split(':')[0]}:NAME suite has no frozen identity; fly its "
                "suite.json and give that file to python -m eval.oracle --suite FILE --shipped"
                if ad_hoc else f"compute them with `{command}`")
        return None, {"available": False, "command": command,
                      "note": f"No oracle results exist for this suite ({suite.name}, sha256 "
                              f"{suite.sha256[:12]}..., chute_env {chute_env.__version__}): "
                              f"{what}."}
    return records, {"available": True, "command": command, "episodes": sorted(records),
                     "summary": metrics.oracle_summary(records),
                     "note": f"Oracle results for {len(records)} of the {len(suite.episodes)} "
                             f"episodes (eval/oracle_results/{suite.name}.json; more with "
                             f"`{command} --episodes N`)."}


def env_settings(spec: PolicySpec) -> dict:
    """The env settings a policy flew with (env defaults for what it does not set)."""
    settings = {"control_rate_hz": 10.0, "observe_wind": False}
    settings.update(spec.env_kwargs)
    return settings


# EnvSettings fields that are no distribution matter (the rest are compared): what the episode
# is scored by, how finely it is integrated, and the agent's own control rate.
NOT_DISTRIBUTION = {
    "randomization": "the conditions: compared episode by episode (Randomization.outside)",
    "control_period_s": "the agent flies at its own control rate",
    "physics_dt_s": "the integration step", "physics_substeps": "the integration step",
    "success_radius_m": "the scoring", "reward_weights": "the scoring", "reward": "the scoring",
    "powered_descent": "the scoring (the lander after the hand-over)",
    "time_limit_s": "the episode's limit, not its conditions"}


def distribution_name(trained_on: str | Randomization | None) -> str | None:
    """A declared training distribution by name (a custom Randomization: "custom")."""
    return trained_on if trained_on is None or isinstance(trained_on, str) else "custom"


def _plain(value):
    return asdict(value) if is_dataclass(value) and not isinstance(value, type) else value


def env_outside(trained: dict, flown: dict) -> dict[str, dict]:
    """The env settings that put a flight outside the training distribution: each setting
    (an ``EnvSettings`` field, both sides resolved with the env's defaults) that differs between
    the ``trained`` and ``flown`` keyword arguments, as ``{"trained": ..., "flown": ...}``.  Not
    compared: :data:`NOT_DISTRIBUTION` (the truth navigation takes no navigation sensors, so
    theirs differ only where a flight navigation flies)."""
    a, b = resolve_env_settings(**trained), resolve_env_settings(**flown)
    out = {}
    for f in fields(EnvSettings):
        name = f.name
        if name in NOT_DISTRIBUTION:
            continue
        before, after = getattr(a, name), getattr(b, name)
        if before != after:
            out[name] = {"trained": _plain(before), "flown": _plain(after)}
    return out


def training_distribution(spec: PolicySpec, suite: Suite) -> dict | None:
    """Whether ``suite``, flown with ``spec``'s env settings, lies inside the training
    distribution the policy declares (``spec.trained_on`` and ``spec.trained_env``; None, no
    marking, for a policy that declares none: the classical laws).

    An episode is outside when its conditions lie outside the training randomization's support
    (``Randomization.outside``; the thruster conditions count only where the policy flies the
    pulsed thrusters, since the ideal thruster ignores them) or when the policy flies env
    settings it was not trained with (:func:`env_outside`: then every episode).  The suite is
    ``in`` when no episode is outside.  Returns ``in_distribution``, ``episodes``,
    ``episodes_outside``, ``conditions_outside`` (episodes outside by their conditions),
    ``fields`` (episodes outside per field, in the record's order), ``env_settings`` and
    ``reason`` (one line for the report)."""
    if spec.trained_on is None:
        return None
    randomization = resolve_randomization(spec.trained_on)
    env = env_outside(spec.trained_env or {}, spec.env_kwargs)
    pulsed = resolve_env_settings(**spec.env_kwargs).thrusters == "pulsed"
    counts: dict[str, int] = {}
    outside = 0
    for conditions in suite.episodes:
        names = [f for f in randomization.outside(conditions)
                 if pulsed or not f.startswith("thrusters.")]
        outside += bool(names)
        for f in names:
            counts[f] = counts.get(f, 0) + 1
    counts = {k: counts[k] for k in sorted(counts, key=OUTSIDE_FIELDS.index)}
    n = len(suite.episodes)
    episodes_outside = n if env else outside
    name = distribution_name(spec.trained_on)
    if not episodes_outside:
        reason = f"in: all {n} episodes inside {name}, flown with its training env settings"
    else:
        parts = []
        if outside:
            parts.append(f"{outside} of {n} episodes' conditions outside {name} ("
                         + ", ".join(f"{k} {v}" for k, v in counts.items()) + ")")
        if env:
            parts.append("flown with env settings it was not trained with (" + ", ".join(
                f"{k}: trained {setting_text(v['trained'])}, flown {setting_text(v['flown'])}"
                for k, v in env.items()) + "): every episode")
        reason = f"out: {episodes_outside} of {n} episodes; " + "; ".join(parts)
    return {"trained_on": name, "randomization": randomization.to_dict(),
            "in_distribution": not episodes_outside, "episodes": n,
            "episodes_outside": episodes_outside, "conditions_outside": outside,
            "fields": counts, "env_settings": env, "reason": reason}


def setting_text(value) -> str:
    """An env setting of :func:`env_outside` in a sentence (a record's fields: "custom")."""
    return "custom" if isinstance(value, dict) else str(value)


def provenance(distributions: Iterable[str]) -> dict:
    """What produced a result (an evaluation's ``versions``, a training run's run.json): the
    Python version, the platform, the checkout's git revision (``+dirty`` when tracked files
    differ from it; None outside a git checkout) and the versions of chute-env (its
    ``__version__``: an editable install's metadata can be stale) and of the named
    distributions (None for one not installed)."""
    packages: dict[str, str | None] = {"chute-env": chute_env.__version__}
    for name in distributions:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    root = Path(__file__).resolve().parent.parent
    revision: str | None = None
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, timeout=10).stdout
        revision = head + ("+dirty" if dirty.strip() else "") if head else None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"git_revision": revision, "python": platform.python_version(),
            "platform": platform.platform(), "packages": packages}


DEFINITIONS = {
    "miss_distance_m": "|payload y| at the hand-over altitude (1000 m), interpolated",
    "success": "miss distance <= 100 m at the hand-over altitude",
    "miss_cvar10_m": "mean of the worst ceil(10 %) miss distances",
    "success_ci95": "Wilson score interval (scipy.stats.binomtest)",
    "paired_vs_reference": "mean of (policy - reference) over the same episodes, "
                           "BCa bootstrap 95 % interval (scipy.stats.bootstrap)",
    "benchmark_bar": "against the reference: " + metrics.bar_description("the reference")
                     + "; and " + metrics.classical_bar_description("best_classical")
                     + " (all_met: both parts; the yardstick itself: n/a)",
    "best_classical": "the highest success rate among " + ", ".join(
        metrics.CLASSICAL_LAWS) + " flown without privileged information (ties: the "
        "lower mean total propellant)",
    "best_classical_mission": "the highest mission success rate among the same laws (then "
                              "success, then the lower mean total propellant): the yardstick "
                              "of a mission",
    "privileged": "what the policy's env settings give away (observe_wind: the wind); "
                  "privileged policies are ranked apart (rank P1, P2, ...)",
    "rank": "by mission success rate, then higher mean landed mass",
    "divert_dv_m_s": "least lateral Delta-v of the lander's divert after the backshell "
                     "avoidance (minimum-fuel double integrator within the divert time at the "
                     "lateral authority of powered_descent, chute_env.mission); infeasible: "
                     "the full-authority least-miss divert's Delta-v",
    "touchdown_miss_m": "where the lander touches down after the avoidance and the divert "
                        "(0 for a feasible divert; None: no safe touchdown or no hand-over)",
    "total_propellant_kg": "system propellant: the parachute phase's plus the lander's "
                           "avoidance and divert (its vertical need, the same for all, left "
                           "out)",
    "landed_mass_kg": "mass on the surface at a fixed entry mass: the lander less its "
                      "powered-descent propellant, less the backshell thrusters and their "
                      "loaded propellant for a guided policy (chute_env.mission)",
    "mission_success": "a safe separation (payload attitude and swing rate at the hand-over "
                       "within powered_descent's limits), the lander's propellant within its "
                       "budget and a touchdown within the pinpoint radius; an episode cut off "
                       "by the time limit is never one",
    "versus_unguided": "against zero (the unguided descent and divert) on the same episodes: "
                       "paired mission success and landed mass; pays: more missions (interval "
                       "above 0), or the same missions (interval around 0) on more landed mass",
    "oracle_relative": "on the episodes with oracle results (eval.oracle): success on "
                       "the reachable ones (oracle miss <= 100 m), miss regret (policy - "
                       "oracle), propellant over oracle_fuel_kg at 100 m (episodes the "
                       "policy lands) and at the policy's own miss (the tightest stored "
                       "radius holding it)",
    "miss_p50_m": "median |miss| (the footprint is one-dimensional: not a CEP)",
    "excursion": "attitude from vertical |theta + 90 deg|: peak per episode, RMS over "
                 "the control steps",
    "numerical_failures": "episodes the env flags numerical_failure: failures in "
                          "success, left out of every other statistic and of the paired "
                          "differences of those metrics (None where none is left)"}
