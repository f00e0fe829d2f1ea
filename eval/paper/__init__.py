"""One-command reproduction of Trovarelli & Mooij (AIAA 2019-0665), Sections III-V.

    python -m eval.paper --out DIR

writes ``DIR/report.md`` and ``DIR/report.html`` (every item: the paper's value, ours, the
difference), the figures as PNG and ``DIR/results.json`` (SI units, angles in degrees, bodies
ordered parachute, backshell, payload).  Items:

* Table 3 -- rigid-body MPF descent from 8600 m (gamma0 = theta0 = -25.83 deg, V0 = 402.3 m/s:
  NOTES, the printed 386 m/s contradicts the printed Vz0 = -175.3 m/s), vs the paper's simulation
  and Spencer & Braun;
* Table 4 and Eqs. 14-25 -- linearised rigid body at Eq. 12, the PD gains derived from Table 4's
  omega and zeta, eigenvalues (numerical and analytic), response times (textbook and exact);
  eigenvalues along the descent;
* Fig. 3 -- open-loop response to the 20 m/s gust between 3900 and 4000 m (Table 5 vehicle);
* Figs. 4-5 -- the same gust for riser lengths L_pc-bs = 0, 5, 10 m and L_bs-pl = 5, 10, 20 m;
* Sec. V-A turbulence -- Eq. 10 sinusoid, A = 2.4 m/s, omega in rad/s (NOTES), Table 6 vehicle;
* Fig. 6 -- PD closed loop from offsets of 100-900 m (Table 6 vehicle);
* Fig. 7 -- PD in a 26 m/s constant wind from a 500 m offset, and the largest wind it holds;
* the stronger classical baselines (PID, wind feed-forward PID) on the same cases.

Every multibody run is a nominal MarsParachute-v0 episode (``randomization="nominal"``, flown by
the evaluation's rollout loop ``eval.runner.fly``)
with the agents of ``agents.baselines`` (the PD approximates the paper's continuous control law by
a high control rate, ``--control-rate-hz``, default 50 Hz).

The package, by job: ``published`` (the paper's values, each with its table or figure),
``experiments`` (the runs, typed results, ``results.json``), ``figures`` and ``report`` (through
``eval.reports.render``, the renderer the evaluation report uses); this module is the command line.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from pathlib import Path

from eval.commandline import (
    OutputKind,
    check_output,
    check_range,
    claim_output,
    description,
    run_main,
    staged_output,
)
from eval.options import decimal_option
from eval.paper import published
from eval.paper.experiments import DEFAULT_CONTROL_RATE_HZ, reproduce
from eval.paper.figures import write_figures
from eval.paper.report import write_report

__all__ = ["main", "reproduce", "published"]

PROG = "python -m eval.paper"
OUTPUT = OutputKind(PROG, "results.json", ("results.json", "report.md", "report.html", "*.png"))
# the PD's zero-order hold approximates the paper's continuous law only at a high rate
CONTROL_RATE_RANGE_HZ = (10.0, 1000.0)


def main(argv: list[str] | None = None) -> dict:
    """Run the reproduction; returns the results dict written to results.json."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder: report.md, report.html, results.json, figures; "
                             "created, or replaced when it holds an earlier output of this "
                             "command (results.json) and nothing else; any other folder is "
                             "refused")
    low, high = CONTROL_RATE_RANGE_HZ
    parser.add_argument("--control-rate-hz", type=decimal_option, default=DEFAULT_CONTROL_RATE_HZ,
                        help="env control rate of every multibody run, in "
                             f"[{low:g}, {high:g}]; the PD approximates the paper's continuous "
                             "law (default %(default)s)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = parser.parse_args(argv)
    return run_main(PROG, lambda: _run(args, argv),
                    f"nothing was written ({args.out} is as it was)")


def _run(args: argparse.Namespace, argv: list[str]) -> dict:
    check_range("--control-rate-hz", args.control_rate_hz, *CONTROL_RATE_RANGE_HZ)
    check_output(args.out, OUTPUT)
    claim_output(args.out)
    start = time.perf_counter()
    reproduction = reproduce(args.control_rate_hz)
    with staged_output(args.out, OUTPUT) as staging:
        figures = [] if args.no_figures else write_figures(staging, reproduction)
        runtime = time.perf_counter() - start
        results = reproduction.results()
        results["runtime_s"] = runtime
        results["command"] = f"{PROG} {shlex.join(argv)}"
        results = _jsonable(results)
        (staging / "results.json").write_text(json.dumps(results, indent=1))
        write_report(staging, results, figures, runtime, argv)
    print(f"wrote {args.out / 'report.md'}, {args.out / 'report.html'}, "
          f"{args.out / 'results.json'} and {len(figures)} figures in {runtime:.1f} s")
    return results


def _jsonable(value):
    """Numpy scalars and arrays as Python numbers and lists, non-finite floats as None (JSON has
    no NaN)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _jsonable(value.tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value
