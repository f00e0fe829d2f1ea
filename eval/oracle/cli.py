"""``python -m eval.oracle``: solve the clairvoyant optimum of each episode of a suite and store
its metrics (``eval.oracle.results``); a second run resumes where the first stopped."""



from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from chute_env.conditions import Conditions
from eval.commandline import (
    PROJECT_ROOT,
    UsageError,
    check_backend,
    check_range,
    claim_output,
    command_main,
    record_results_file,
    results_folder,
    results_kept,
    write_atomic,
)
from eval.options import (
    add_backend,
    add_episodes,
    add_progress,
    add_suite,
    add_workers,
    whole_number,
)
from eval.oracle.results import (
    DEFAULT_EPISODES,
    DEFINITIONS,
    FULL_SAMPLE,
    PROG,
    RESULTS_DIR,
    _key,
    _read,
    _whole,
    full_sample,
    method,
    results_path,
)
from eval.oracle.solver import solve_episode

LOCAL_WORKERS_PER_CPU = 1  # one solve is one core's work
DEFAULT_OUT = PROJECT_ROOT / "reports" / "oracle_results"  # --shipped: eval/oracle_results



def _task(job: tuple) -> tuple[int, dict]:
    """Worker entry point: (index, condition dict, full, env settings) -> (index, record)."""
    index, conditions, full, env = job
    return index, solve_episode(Conditions.from_dict(conditions), full, env)


# --- the command line --------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Solve the clairvoyant optimum of each episode of a suite (least miss, then "
                    "least propellant within 100 m and within max(miss, 1 m)) and store its "
                    "metrics in a results file keyed by the suite's sha256 and the env version; "
                    "a second run resumes where the first stopped.",
        epilog="Example: python -m eval.oracle --suite train-heldout --workers 2")
    add_suite(parser, None, ad_hoc=False)
    add_episodes(parser, DEFAULT_EPISODES, note="capped at the suite's size")
    parser.add_argument("--full-sample", type=whole_number, default=FULL_SAMPLE,
                        help="episodes of a fixed random sample of the first "
                             f"{DEFAULT_EPISODES} also solved with one command per control "
                             "step (the check of the 1-s parametrisation); 0: none. Default: "
                             f"{FULL_SAMPLE}")
    add_workers(parser, LOCAL_WORKERS_PER_CPU, default=1, note="one episode per worker at a "
                "time")
    add_backend(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="folder of the results files (SUITE.json); a file there is "
                             "extended only when it is this command's own. Default: "
                             f"{DEFAULT_OUT.relative_to(PROJECT_ROOT)}")
    parser.add_argument("--shipped", action="store_true",
                        help="write the shipped results, eval/oracle_results/SUITE.json, the "
                             "folder python -m eval reads the oracle's row from (the only way "
                             "to write there)")
    add_progress(parser)
    return parser


def validate(args: argparse.Namespace):
    """The suite, its results path and the existing results; :class:`UsageError` otherwise."""
    from eval.suites import AD_HOC_PREFIXES, SuiteError, load_suite

    if args.suite.startswith(AD_HOC_PREFIXES):
        raise UsageError("--suite must be a named suite or a suite JSON file (a preset:NAME or "
                         f"draw:NAME suite has no frozen identity), got {args.suite!r}")
    check_range("--episodes", args.episodes, 1)
    check_range("--full-sample", args.full_sample, 0, DEFAULT_EPISODES)  # of the first 300
    check_backend(args, LOCAL_WORKERS_PER_CPU)
    try:
        suite = load_suite(args.suite)
    except SuiteError as error:
        raise UsageError(f"--suite {args.suite}: {error}") from None
    out = results_folder(args.shipped, args.out, RESULTS_DIR, DEFAULT_OUT)
    path = results_path(suite.name, out)
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise UsageError(f"{path} is not a regular file; it is left as it is")
    data = _read(path)
    if data is not None and data["key"] != _key(suite):
        print(f"{PROG}: {path} was computed for another suite version or env version "
              f"({data['key']}); it is replaced", file=sys.stderr)
        data = None
    claim_output(path)
    record_results_file(args, path)
    return suite, path, data


def main(argv: list[str] | None = None) -> dict:
    """Solve and store; returns the results file's content (tests call this directly)."""
    return command_main(PROG, build_parser(), argv, validate, run, lambda args: results_kept(
        args, "the episodes solved so far are kept in the results file"))


def run(suite, path: Path, data: dict | None, args, command: str) -> dict:
    count = min(args.episodes, len(suite.episodes))
    sampled = set(full_sample(len(suite.episodes), args.full_sample)) if args.full_sample else set()
    if data is None:
        data = {"command": command, "key": _key(suite), "method": method(suite.env),
                "definitions": DEFINITIONS, "episodes": {}}
    data["command"] = command
    episodes = data["episodes"]

    def needed(i: int) -> bool:
        record = episodes.get(str(i))
        return not _whole(record) or (i in sampled and not _whole(record, "full_dimensional"))

    jobs = [(i, suite.episodes[i].to_dict(), i in sampled, suite.env) for i in range(count)
            if needed(i)]
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=count, initial=count - len(jobs), unit="episode", desc="oracle",
                   file=sys.stderr)

    def collect(index: int, record: dict) -> None:
        record["label"] = suite.labels[index]
        episodes[str(index)] = record
        data["episodes"] = dict(sorted(episodes.items(), key=lambda kv: int(kv[0])))
        path.parent.mkdir(parents=True, exist_ok=True)  # at the first solve: no empty folder
        write_atomic(path, json.dumps(data, indent=1) + "\n")
        if bar is not None:
            bar.update(1)

    from eval.workers import run_tasks

    try:
        run_tasks(_task, jobs, args.workers, collect, args.backend, args.ray_address)
    finally:
        if bar is not None:
            bar.close()
    if not jobs and not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, json.dumps(data, indent=1) + "\n")
    print(f"{PROG}: {len(episodes)} episodes of {suite.name} in {path}", file=sys.stderr)
    return data



if __name__ == "__main__":
    main()
