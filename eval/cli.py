"""``python -m eval``: any policy against the PD on a frozen scenario suite, in one command.

Example (what ``make report`` runs)::

    python -m eval --policies pd,pid,est,zem,mpc,ppo,sac --suite train-heldout \\
        --episodes 1000 --workers 2 --out reports/eval

writes to ``--out``:

``episodes.csv``   one row per (policy, episode): miss distance at the hand-over altitude, signed
                   final offset, final lateral speed, propellant and impulse, peak and RMS
                   attitude excursion per body, time saturated, the payload's attitude and
                   swing rate at the hand-over, the divert's Delta-v and feasibility, total
                   propellant (``eval.mission``), success, mission success, numerical failure
``summary.json``   per policy: success rate with its Wilson 95 % interval, miss distance
                   mean / median / p95 / max / CVaR(10 %), propellant median and mean, attitude
                   excursion median and p95 per body, mission success, divert Delta-v, total
                   propellant, env settings, what it knows that it should not (privileged) and
                   its rank; against the oracle's shipped results where they match the suite
                   (``eval.oracle``): success on the reachable episodes, miss regret, propellant
                   over the oracle's; paired differences against the reference (the PD) with
                   bootstrap 95 % intervals and the benchmark bar (against the PD and the best
                   classical law); the powered-descent parameters; suite identity (name,
                   version, sha256), command, versions, timing
``suite.json``     the exact conditions flown (a suite file: ``--suite DIR/suite.json`` replays)
``report.md``      the tables and figures (``figures/*.png``)
``report.html``    the same, self-contained (images embedded), for a browser without network

Every argument, the suite, the policies (a run folder's model, config and normalisation) and
``--out`` are checked before the first episode flies; a refusal exits with status 2 and one line
(``eval.commandline``).  ``--out`` is replaced only when it is an earlier output of this command
(``summary.json`` and only the files listed above); outputs are written to a temporary folder
beside it and moved into place at the end: a run that fails or is interrupted (Ctrl-C: exit 130)
leaves the previous output as it was.  See ``eval.suites`` (suites), ``eval.runner`` (policies,
workers, determinism), ``eval.api`` (the same evaluation from Python, returning the results
without writing), ``eval.metrics`` (statistics) and ``eval.reports.evaluation`` (figures).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from agents.catalogue import policy_help
from eval import api, metrics
from eval.commandline import (
    OutputKind,
    UsageError,
    check_output,
    check_range,
    claim_output,
    command_main,
    powered_descent_option,
    staged_output,
)
from eval.options import (
    add_backend,
    add_episodes,
    add_out,
    add_policies,
    add_policy_timeout,
    add_powered_descent,
    add_progress,
    add_seed,
    add_suite,
    add_workers,
    check_policy_timeout,
    whole_number,
)
from eval.policies import resolve_policies
from eval.reports.evaluation import fmt, write_report
from eval.suites import (
    FIRST_SUITE_SEED,
    VALIDATION_SEED,
    SuiteError,
    is_ad_hoc,
    load_suite,
    write_suite,
)

PROG = "python -m eval"
DEFAULT_POLICIES = "pd,ppo,sac"
DEFAULT_SUITE = api.DEFAULT_SUITE
OUTPUT = OutputKind(PROG, "summary.json", ("summary.json", "episodes.csv", "suite.json",
                                           "report.md", "report.html", "figures",
                                           "figures/*.png"))
LOCAL_WORKERS_PER_CPU = api.LOCAL_WORKERS_PER_CPU  # evaluate()'s limit: one rule for both
MAX_TRAJECTORIES = 50  # each is a figure of the report


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Evaluate policies on a frozen scenario suite with common random numbers "
                    "(every policy flies exactly the same episodes) and write episodes.csv, "
                    "summary.json, report.md and a self-contained report.html.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Example (make report): python -m eval --policies pd,pid,est,zem,mpc,ppo,sac "
               "--suite train-heldout --episodes 1000 --workers 2 --out reports/eval. The "
               "oracle row comes from eval/oracle_results/ (python -m eval.oracle). Wall time "
               "and episodes/s are in summary.json's 'timing'.")
    add_policies(parser, DEFAULT_POLICIES, note=policy_help() + "; or a path to a training "
                 "run folder (python -m train --out DIR), or module:attribute (your object with "
                 "SB3's predict, its class (instantiated with no arguments) or a zero-argument "
                 "factory of one; its env_kwargs attribute may "
                 "set control_rate_hz, observe_wind and observe_propellant: the rest is the "
                 "suite's task); the reference (--reference) is added when missing")
    add_suite(parser, DEFAULT_SUITE)
    add_episodes(parser, None)
    add_seed(parser, note="also the seed of the bootstrap resampling")
    add_workers(parser, LOCAL_WORKERS_PER_CPU)
    add_backend(parser)
    parser.add_argument(
        "--reference", default=api.DEFAULT_REFERENCE,
        help=f"policy the paired differences are taken against. Default: {api.DEFAULT_REFERENCE}")
    parser.add_argument(
        "--trajectories", type=whole_number, default=3,
        help="representative episodes to plot (spread over the reference's miss distances), "
             f"besides the worst episode of each policy; at most {MAX_TRAJECTORIES}. Default: 3")
    add_powered_descent(parser)
    add_policy_timeout(parser)
    add_out(parser, Path("reports/eval"), "episodes.csv, summary.json, report.md, report.html")
    parser.add_argument("--no-report", action="store_true",
                        help="write episodes.csv, summary.json and suite.json only (no figures)")
    add_progress(parser)
    return parser


def main(argv: list[str] | None = None) -> dict:
    """Run the evaluation; returns the summary dict (tests call this directly)."""
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: f"nothing was written ({args.out} is as it was)")


def validate(args: argparse.Namespace) -> tuple:
    """The suite, the specs flown (``eval.api.policy_specs``) and the reference's;
    :class:`UsageError` for anything refused (everything is checked before anything runs or is
    written)."""
    try:  # an ad-hoc suite's maximum of episodes: eval.suites.load_suite
        api.check_arguments(args.suite, args.episodes, args.seed, args.workers, args.backend,
                            {n: f"--{n}".replace("_", "-") for n in (
                                "suite", "episodes", "seed", "workers", "backend",
                                "ray_address")},
                            ray_address=args.ray_address, workers_per_cpu=LOCAL_WORKERS_PER_CPU)
    except ValueError as error:  # the workers' rule is evaluate()'s: eval.commandline.check_workers
        raise UsageError(str(error)) from None
    check_range("--trajectories", args.trajectories, 0, MAX_TRAJECTORIES)
    check_output(args.out, OUTPUT)
    try:
        suite = load_suite(args.suite, args.episodes, args.seed)
    except SuiteError as error:
        raise UsageError(f"--suite {args.suite}: {error}") from None
    if is_ad_hoc(suite) and args.seed < FIRST_SUITE_SEED:
        print(f"python -m eval: note: {args.suite} is drawn from base seed {args.seed:,}; seeds "
              f"below {FIRST_SUITE_SEED:,} may coincide with training (0, 1, ...) or "
              f"training-evaluation (1,000,000 + i) episodes; validation episodes start at "
              f"--seed {VALIDATION_SEED}", file=sys.stderr)
    tokens = [t for t in args.policies.split(",") if t.strip()]
    if not tokens:
        raise UsageError("--policies is empty: give policy names, e.g. pd,ppo")
    limit_s = check_policy_timeout(args)
    reference = _resolve("--reference", [args.reference], limit_s)[0]
    specs, _ = api.policy_specs(_resolve("--policies", tokens, limit_s), reference, suite)
    descent = powered_descent_option(args.powered_descent)
    claim_output(args.out)
    return suite, specs, reference, descent


def _resolve(option: str, tokens: list[str], predict_limit_s: float) -> list:
    try:
        return resolve_policies(tokens, predict_limit_s)
    except ValueError as error:
        raise UsageError(f"{option}: {error}") from None


def run(suite, specs, reference, descent, args: argparse.Namespace, command: str) -> dict:
    """Fly and summarise (``eval.api.evaluate``), then write the output folder; the summary."""
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=len(suite.episodes) * len(specs), unit="episode", desc="evaluating",
                   file=sys.stderr)
    try:
        result = api.evaluate(specs, suite, reference=reference, seed=args.seed,
                              workers=args.workers, backend=args.backend,
                              ray_address=args.ray_address,
                              progress=bar.update if bar else None, command=command,
                              descent=descent)
    finally:
        if bar is not None:
            bar.close()
    summary = result.summary
    with staged_output(args.out, OUTPUT) as staging:
        write_suite(result.suite, staging / "suite.json")
        write_episodes(staging / "episodes.csv", result.specs, result.rows)
        (staging / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if not args.no_report:
            write_report(staging, result, args.trajectories)
    t = result.timing
    print(f"{len(suite.episodes)} episodes x {len(result.specs)} policies in {t['wall_s']:.1f} s "
          f"({t['episodes_per_s']:.3g} episodes/s, {t['workers']} worker(s)); "
          f"report in {args.out}", file=sys.stderr)
    for name, entry in summary["policies"].items():
        print(f"  {name:>10}: success {entry['success_rate']:.1%}  mission "
              f"{entry['mission_success_rate']:.1%}  miss p50 {fmt(entry['miss_p50_m'])} m  "
              f"p95 {fmt(entry['miss_p95_m'])} m  fuel p50 {fmt(entry['fuel_p50_kg'], 2)} kg  "
              f"total propellant mean {fmt(entry['total_propellant_mean_kg'], 2)} kg  landed "
              f"mass {fmt(entry['landed_mass_mean_kg'], 1)} kg{_pays(entry)}"
              f"{_failures(entry)}{_bar_verdict(entry)}"
              f"{'  (privileged)' if entry['privileged'] else ''}", file=sys.stderr)
    return summary


def _pays(entry: dict) -> str:
    versus = entry.get("versus_unguided")
    return "" if versus is None else f"  vs zero: {'pays' if versus['pays'] else 'does not pay'}"


def _failures(entry: dict) -> str:
    k = entry["numerical_failures"]
    return f"  numerical failures: {k}" if k else ""


def _bar_verdict(entry: dict) -> str:
    bar = entry.get("benchmark_bar")
    return "" if bar is None else f"  benchmark bar: {metrics.BAR_VERDICT[bar['all_met']]}"


EPISODE_COLUMNS = ("policy", "episode", "label", "miss_distance_m", "final_offset_m",
                   "lateral_speed_m_s", "fuel_kg", "impulse_n_s",
                   "peak_attitude_parachute_deg", "peak_attitude_backshell_deg",
                   "peak_attitude_payload_deg", "rms_attitude_parachute_deg",
                   "rms_attitude_backshell_deg", "rms_attitude_payload_deg", "saturated_time_s",
                   "handover_attitude_payload_deg", "handover_rate_payload_deg_s",
                   "touchdown_miss_m", "divert_dv_m_s", "divert_feasible", "separation_safe",
                   "total_propellant_kg", "landed_mass_kg", "success", "mission_success",
                   "numerical_failure", "timed_out", "descent_time_s", "steps")


def write_episodes(path: Path, specs, by_name: dict) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(EPISODE_COLUMNS)
        for spec in specs:
            for row in by_name[spec.name]:
                writer.writerow([spec.name if c == "policy" else _cell(row[c])
                                 for c in EPISODE_COLUMNS])


def _cell(value):
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        return repr(value)
    return value
