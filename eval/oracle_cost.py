"""``python -m eval.oracle_cost``: what regenerating every shipped oracle result costs on this
machine, measured now.

    python -m eval.oracle_cost [--episodes 2] [--full 1] [--workers 2]

Prints figures; asserts nothing.  Each shipped results file (``eval/oracle_results``) stores,
per solve, the descents it flew (``flights``) and its wall time; the wall times depend on what
else ran on the machine then.  This command solves a few episodes of each suite again, side by
side in ``--workers`` processes as ``python -m eval.oracle`` does (the first ``--episodes`` of
the suite's full-dimensional sample with the 1-s blocks, the first ``--full`` of them also with
one command per control step), measures the wall time per descent of each kind, and prices the
stored descents with it: the projected wall time of ``python -m eval.oracle`` for every shipped
suite on ``--workers`` workers.  A suite measured without a full-dimensional solve (``--full
0``) prices its full-dimensional descents at the 1-s blocks' rate.  Each suite's rate is also
given against ``nominal``'s, measured in the same run.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass

from eval.commandline import UsageError, check_range, command_main, description
from eval.options import add_workers, whole_number
from eval.oracle.cli import LOCAL_WORKERS_PER_CPU, _task
from eval.oracle.results import RESULTS_DIR, _key, _whole, full_sample, read_results, results_path

PROG = "python -m eval.oracle_cost"
PARTS = ("production", "full_dimensional")
BASELINE = "nominal"
MAX_FLIGHTS = 10**9  # descents of one solve: about 3,000 (1-s blocks), 15,000 (full-dimensional)


@dataclass
class SuiteCost:
    name: str
    stored_flights: dict[str, int]  # part -> descents the shipped records flew
    stored_wall_s: float  # the shipped records' wall time, summed over solves
    measured_s_per_flight: dict[str, float]  # part -> wall time per descent measured now

    def projected_s(self, workers: int) -> float:
        rate = self.measured_s_per_flight
        return sum(self.stored_flights[p] * rate.get(p, rate["production"]) for p in PARTS
                   ) / workers


def stored_costs(data: dict) -> tuple[dict[str, int], float]:
    """Descents flown and wall time summed over a results file's solves (a record that holds no
    whole solve is skipped, as the oracle solves it again); ValueError naming a solve whose
    count or time is not one."""
    flights, wall_s = dict.fromkeys(PARTS, 0), 0.0
    for episode, record in data["episodes"].items():
        for part in PARTS:
            if not _whole(record, part):
                continue
            n, s = record[part].get("flights"), record[part].get("wall_s")
            if type(n) is not int or not 0 <= n <= MAX_FLIGHTS:
                raise ValueError(f"episode {episode}: {part}.flights is {n!r}, expected a whole "
                                 f"number in [0, {MAX_FLIGHTS}]")
            if type(s) not in (int, float) or not (math.isfinite(s) and s >= 0):
                raise ValueError(f"episode {episode}: {part}.wall_s is {s!r}, expected a "
                                 "finite number of seconds >= 0")
            flights[part] += n
            wall_s += s
    return flights, wall_s


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__))
    parser.add_argument("--episodes", type=whole_number, default=2,
                        help="episodes of each suite solved with the 1-s blocks. Default: 2")
    parser.add_argument("--full", type=whole_number, default=1,
                        help="of those, episodes also solved full-dimensionally (about 5 times "
                             "the blocks' cost). Default: 1")
    add_workers(parser, LOCAL_WORKERS_PER_CPU, default=2)
    return parser


def validate(args: argparse.Namespace):
    """The named suites whose shipped results file matches them, with their stored costs, and
    the names of those left out (each said on stderr)."""
    from eval.suites import SUITE_NAMES, load_suite

    check_range("--episodes", args.episodes, 1, 20)
    check_range("--full (at most --episodes)", args.full, 0, args.episodes)
    check_range("--workers", args.workers, 1, LOCAL_WORKERS_PER_CPU * (os.cpu_count() or 1))
    shipped, left_out = [], []
    for name in sorted(SUITE_NAMES):
        path = results_path(name, RESULTS_DIR)
        if not (path.exists() or path.is_symlink()):
            continue
        suite = load_suite(name)
        try:
            data = read_results(path)
            if data["key"] != _key(suite):
                raise ValueError("computed for another suite version, env version or file "
                                 f"format; python -m eval.oracle --suite {name} solves it again")
            shipped.append((suite, stored_costs(data)))
        except ValueError as error:
            print(f"{PROG}: {path}: {error}: not counted", file=sys.stderr)
            left_out.append(name)
    if not any(suite.name == BASELINE for suite, _ in shipped):
        raise UsageError(f"no usable results file {results_path(BASELINE, RESULTS_DIR)}: "
                         f"{BASELINE!r} is the baseline of the rates")
    return shipped, left_out


def run(shipped: list, left_out: list[str], args: argparse.Namespace,
        command: str) -> list[SuiteCost]:
    from eval.workers import run_tasks

    jobs: list[tuple] = []
    owner: dict[int, str] = {}  # job -> its suite
    for suite, _ in shipped:
        for n, i in enumerate(full_sample(len(suite.episodes))[:args.episodes]):
            owner[len(jobs)] = suite.name
            jobs.append((len(jobs), suite.episodes[i].to_dict(), n < args.full, suite.env))
    spent = {suite.name: {p: [0.0, 0] for p in PARTS} for suite, _ in shipped}

    def collect(job: int, record: dict) -> None:
        for part in PARTS:
            if part in record:
                spent[owner[job]][part][0] += record[part]["wall_s"]
                spent[owner[job]][part][1] += record[part]["flights"]

    # the jobs are numbered in place of the episode indices: their records go back by job
    run_tasks(_task, jobs, args.workers, collect, "local", None)
    costs = [SuiteCost(suite.name, flights, wall_s,
                       {p: s / n for p, (s, n) in spent[suite.name].items() if n})
             for suite, (flights, wall_s) in shipped]
    report(costs, left_out, args.workers)
    return costs


def report(costs: list[SuiteCost], left_out: list[str], workers: int) -> None:
    base = next(c for c in costs if c.name == BASELINE).measured_s_per_flight["production"]
    print(f"{'suite':15s} {'stored descents (blocks, full)':>32s} {'ms per descent now':>20s} "
          f"{'vs ' + BASELINE:>11s} {'projected h':>12s} {'recorded h':>11s}")
    for c in costs:
        rate = c.measured_s_per_flight
        full = f"{rate['full_dimensional'] * 1e3:.2f}" if "full_dimensional" in rate else "—"
        print(f"{c.name:15s} {c.stored_flights['production']:>15,d} "
              f"{c.stored_flights['full_dimensional']:>16,d} "
              f"{rate['production'] * 1e3:>10.2f} {full:>9s} {rate['production'] / base:>10.2f}x "
              f"{c.projected_s(workers) / 3600:>12.2f} {c.stored_wall_s / workers / 3600:>11.2f}")
    total = sum(c.projected_s(workers) for c in costs) / 3600
    recorded = sum(c.stored_wall_s for c in costs) / workers / 3600
    counted = "all shipped results" + (f" but {', '.join(left_out)}'s" if left_out else "")
    print(f"{counted} on {workers} worker(s): {total:.2f} h projected at the rates "
          f"measured now ({recorded:.2f} h recorded, under whatever ran beside the solves)")


def main(argv: list[str] | None = None) -> list[SuiteCost]:
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: "nothing was written")


if __name__ == "__main__":
    main()
