"""``python -m eval.benchmark``: every training seed of each configuration on every frozen suite
(the module docstring of ``eval.benchmark`` says how)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from agents.catalogue import UNGUIDED
from eval import api, metrics
from eval.benchmark import CACHE_NAME, MARKER, PRETRAINED_DIR, PROG
from eval.benchmark.cache import (
    cache_entry,
    cache_key,
    flies_as_cached,
    read_cache,
    remarked,
    shipped_entries,
    still_ours,
    write_cache,
)
from eval.benchmark.manifest import DEFAULT_MANIFEST, ManifestError, load_manifest
from eval.benchmark.tables import Plan, build_tables
from eval.commandline import (
    PROJECT_ROOT,
    UsageError,
    check_range,
    claim_output,
    command_main,
    description,
    record_results_file,
    results_kept,
    write_atomic,
)
from eval.options import add_episodes, add_workers
from eval.policies import PolicySpec, law_token, resolve_policy
from eval.reports.benchmark import markdown
from eval.suites import SUITE_NAMES, Suite, SuiteError, load_suite

SHIPPED_OUT = PRETRAINED_DIR / "BENCHMARK.md"  # written only with --shipped
DEFAULT_OUT = PROJECT_ROOT / "reports" / "BENCHMARK.md"
# the classical laws and zero (the unguided descent and divert: the mission's row to beat)
DEFAULT_CLASSICAL = (*metrics.CLASSICAL_LAWS, UNGUIDED)
LOCAL_WORKERS_PER_CPU = 4


# --- the command --------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=description(__doc__),
        epilog=f"Example (the shipped table): {PROG} --workers 1 --shipped. Quick look: {PROG} "
               "--suites paper,nominal --classical pd --episodes 50")
    parser.add_argument("--manifest", type=Path, default=DEFAULT_MANIFEST,
                        help="the runs per configuration (JSON; run folders relative to its "
                             "folder). Default: agents/catalogue.json")
    parser.add_argument("--suites", default=",".join(SUITE_NAMES),
                        help=f"comma-separated frozen suites of {list(SUITE_NAMES)}. Default: "
                             "all of them")
    parser.add_argument("--classical", default=",".join(DEFAULT_CLASSICAL),
                        help="comma-separated classical laws flown once per suite as the "
                             "comparators (agents.baselines names; '' for none). Default: "
                             f"{','.join(DEFAULT_CLASSICAL)}")
    add_episodes(parser, None, note="of each suite")
    add_workers(parser, LOCAL_WORKERS_PER_CPU, note="per evaluation")
    parser.add_argument("--out", type=Path, default=None,
                        help="the table (Markdown): created, or replaced when its first line is "
                             "this command's marker. Default: reports/BENCHMARK.md (the "
                             "shipped cache's results are read, never written)")
    parser.add_argument("--shipped", action="store_true",
                        help="write the shipped table and cache, agents/pretrained/BENCHMARK.md "
                             "and benchmark.json (the only way to write them)")
    parser.add_argument("--cache", type=Path, default=None,
                        help=f"the results cache (JSON), replaced only when it is this "
                             f"command's. Default: {CACHE_NAME} beside --out")
    return parser


def _check_file(path: Path, option: str, owned: Callable[[Path], bool]) -> None:
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise UsageError(f"{option} {path} is not a regular file; give a file path")
    parent = path.absolute().parent
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: its folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {path}: its folder {parent} is not writable")
    if path.exists() and not owned(path):
        raise UsageError(f"{option} {path} exists and was not written by {PROG}; it is left as "
                         "it is: move it or choose another path")


def _holds_marker(path: Path) -> bool:
    try:
        with open(path) as handle:
            return handle.readline().startswith(MARKER)
    except (OSError, UnicodeDecodeError):
        return False


def _names(option: str, text: str, allowed: Sequence[str] | None) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise UsageError(f"{option} names {duplicates[0]!r} twice")
    if allowed is not None:
        unknown = [n for n in names if n not in allowed]
        if unknown:
            raise UsageError(f"{option}: unknown suite {unknown[0]!r}; frozen suites: "
                             f"{list(allowed)}")
    return names


def validate(args: argparse.Namespace) -> Plan:
    """Everything checked before anything flies; :class:`UsageError` for what is refused."""
    if args.episodes is not None:
        check_range("--episodes", args.episodes, 1)
    check_range("--workers", args.workers, 1, LOCAL_WORKERS_PER_CPU * (os.cpu_count() or 1))
    suite_names = _names("--suites", args.suites, SUITE_NAMES)
    if not suite_names:
        raise UsageError(f"--suites is empty: give frozen suites of {list(SUITE_NAMES)}")
    if args.shipped and args.out is not None:
        raise UsageError("--shipped writes agents/pretrained/BENCHMARK.md: give it or --out, "
                         "not both")
    out = SHIPPED_OUT if args.shipped else Path(args.out or DEFAULT_OUT)
    for option, path in (("--out", out), ("--cache", args.cache)):
        if path is not None and not Path(path).name:
            raise UsageError(f"{option} {str(path)!r} is not a file path")
    cache = Path(args.cache) if args.cache is not None else out.with_name(CACHE_NAME)
    shipped = {SHIPPED_OUT.resolve(), SHIPPED_OUT.with_name(CACHE_NAME).resolve()}
    if not args.shipped and {out.resolve(), cache.resolve()} & shipped:
        raise UsageError(f"--out/--cache name the shipped files in {PRETRAINED_DIR}: write them "
                         "with --shipped")
    if out.absolute() == cache.absolute():
        raise UsageError(f"--out and --cache are the same file ({out})")
    if args.out is None and not args.shipped:  # the default's folder, reports/, is ours
        DEFAULT_OUT.parent.mkdir(exist_ok=True)
    _check_file(out, "--out", _holds_marker)
    _check_file(cache, "--cache", lambda p: True)  # its content is checked by read_cache
    read_cache(cache)
    claim_output(out)
    claim_output(cache, "--cache")
    record_results_file(args, cache)
    try:
        configurations = load_manifest(args.manifest)
    except ManifestError as error:
        raise UsageError(f"--manifest {error}") from None
    classical: list[PolicySpec] = []
    from agents.catalogue import classical_laws

    given: dict[str, str] = {}
    for name in _names("--classical", args.classical, None):
        try:
            spec = resolve_policy(name)
        except ValueError as error:
            raise UsageError(f"--classical: {error}") from None
        if spec.kind != "baseline":
            raise UsageError(f"--classical {name!r} is not a classical law: use names of "
                             f"{sorted(classical_laws())}")
        if spec.name in given:
            raise UsageError(f"--classical names {spec.name!r} twice ({given[spec.name]!r} and "
                             f"{name!r})")
        given[spec.name] = name
        classical.append(spec)
    specs = {}
    for configuration in configurations:
        for run in configuration.runs:
            try:
                specs[str(run.path.resolve())] = resolve_policy(str(run.path))
            except ValueError as error:
                raise UsageError(f"--manifest {args.manifest}: configuration "
                                 f"{configuration.name!r}: run {run.folder!r}: {error}") from None
    suites, sizes = [], {}
    for name in suite_names:
        try:
            whole = load_suite(name)
        except SuiteError as error:
            raise UsageError(f"--suites {name}: {error}") from None
        sizes[name] = len(whole.episodes)
        suites.append(whole.head(args.episodes))
    return Plan(configurations, suites, sizes, classical, specs, out, cache,
                Path(args.manifest))


def main(argv: list[str] | None = None) -> dict:
    """Fly what the cache lacks, write benchmark.json and BENCHMARK.md; returns the tables'
    content (tests call this directly)."""
    return command_main(PROG, build_parser(), argv, lambda args: (validate(args),), run,
                        lambda args: results_kept(args, "the results finished so far are "
                                                        "kept in the cache; rerun the same "
                                                        "command to resume"))


def run(plan: Plan, args: argparse.Namespace, command: str) -> dict:
    """Fly each (run or law, suite) the cache lacks, rewriting the cache after each, then write
    the table; the tables' content."""
    command = command.strip()
    entries = read_cache(plan.cache)
    shipped_cache = SHIPPED_OUT.with_name(CACHE_NAME)
    # the shipped results, read only: an entry this table uses is copied into its own cache
    borrowed = (shipped_entries(shipped_cache)
                if plan.cache.absolute() != shipped_cache.absolute() else {})
    jobs: list[tuple[str, PolicySpec, Suite]] = []
    for suite in plan.suites:
        for configuration in plan.configurations:
            for r in configuration.runs:
                jobs.append((f"model:{r.model_sha256}", plan.specs[str(r.path.resolve())], suite))
        jobs += [(law_token(spec, suite.env), spec, suite) for spec in plan.classical]
    flown = 0
    start = time.perf_counter()
    for k, (policy, spec, suite) in enumerate(jobs, 1):
        n = len(suite.episodes)
        key = cache_key(policy, suite, n)
        where = f"[{k}/{len(jobs)}] {spec.name} on {suite.name} ({n} episodes)"
        if key in entries and flies_as_cached(entries[key], spec, suite):
            entries[key] = remarked(entries[key], spec, suite)
            print(f"{where}: cached", file=sys.stderr)
            continue
        if key in borrowed and flies_as_cached(borrowed[key], spec, suite):
            entries[key] = remarked(borrowed[key], spec, suite)
            print(f"{where}: from the shipped cache", file=sys.stderr)
            continue
        result = api.evaluate([spec], suite, reference=spec, workers=args.workers,
                              command=f"{PROG} ({spec.name} on {suite.name})", unguided=False)
        entries[key] = cache_entry(policy, spec, suite, result)
        write_cache(plan.cache, entries, command)
        flown += 1
        figures = entries[key]["figures"]
        print(f"{where}: {result.timing['wall_s']:.1f} s, success "
              f"{figures['success_rate']:.1%}, mission {figures['mission_success_rate']:.1%}",
              file=sys.stderr)
    if not flown:  # nothing flown; the cache is still rewritten with this command's marker
        write_cache(plan.cache, entries, command)
    tables = build_tables(plan, entries)
    tables.update(command=command, flown=flown, wall_s=time.perf_counter() - start)
    still_ours(plan.out, "--out", _holds_marker)
    write_atomic(plan.out, markdown(tables))
    print(f"{flown} new (policy, suite) results of {len(jobs)} in "
          f"{tables['wall_s']:.0f} s; {plan.out} and {plan.cache} written", file=sys.stderr)
    return tables



if __name__ == "__main__":
    main()
