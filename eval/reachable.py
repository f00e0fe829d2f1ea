"""``python -m eval.reachable``: which episodes of a suite a policy could land knowing the truth.

Example (the references of the flight setting and of its delivery preset)::

    python -m eval.reachable --suite flight-heldout --episodes 300
    python -m eval.reachable --suite preset:flight-delivery --seed 10000000 --episodes 300

Reachability by continuity: each episode is flown with the truth at full thrust toward +y and
toward -y, from the start, and from the first navigation fix (no thrust before it: with
``navigation="flight-v2"`` the episode's first fix as its navigation takes it, after its
first-fix delay and once the payload's attitude lets the camera match; otherwise the payload
passing ``navigation_sensors.fix_below_altitude_m``).  The hand-over offset depends continuously on
a constant thrust level, so an episode whose target lies between the two full-thrust offsets
(within the radius) is reachable by some level in between: a lower bound of what a policy with
the truth could land from that moment (the clairvoyant oracle of ``eval.oracle``, which shapes
the whole thrust history, lands more).  Printed per start: the reachable fraction with
its Wilson 95 % interval.  The command writes nothing.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from eval import causal
from eval.commandline import UsageError, check_range, command_main, description
from eval.metrics import SUCCESS_RADIUS_M
from eval.options import add_episodes, add_seed, add_suite, decimal_option
from eval.stats import wilson_interval
from eval.suites import Suite, SuiteError, command_suite

PROG = "python -m eval.reachable"
DEFAULT_EPISODES = 300
STARTS = ("start", "first fix")


def snapshots(suite: Suite, start: str) -> list:
    """Each episode of the suite at ``start`` (``"start"`` or ``"first fix"``, no thrust before
    it; None where it ends before a fix): ``eval.causal``'s branch points."""
    settings = causal.settings_of(suite)
    if start == "start":
        return causal.start_snapshots(settings, suite.episodes)
    return causal.open_loop_fix_snapshots(settings, suite.episodes, causal.constant(0.0))


def hand_over_offsets(suite: Suite, start: str, direction: float) -> np.ndarray:
    """The hand-over offsets [m] of the suite's episodes flown at full thrust ``direction``
    (+1 or -1) from ``start`` (``"start"`` or ``"first fix"``); NaN for an episode with no
    hand-over (cut off or failed)."""
    return causal.hand_over_states(snapshots(suite, start), causal.constant(direction))[:, 0]


def reachable(suite: Suite, radius_m: float = SUCCESS_RADIUS_M) -> dict:
    """Per start of :data:`STARTS`: the episodes reachable by continuity (the module docstring)
    and their fraction with its Wilson 95 % interval."""
    out: dict = {"episodes": len(suite.episodes), "radius_m": radius_m}
    for start in STARTS:
        hit = causal.continuity(snapshots(suite, start), radius_m)
        count = int(hit.sum())
        out[start] = {"reachable": count, "rate": count / len(hit),
                      "ci95": list(wilson_interval(count, len(hit))),
                      "episodes": [int(i) for i in np.flatnonzero(hit)]}
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__))
    add_suite(parser, "flight-heldout")
    add_episodes(parser, None, default_text=f"the first {DEFAULT_EPISODES} (all of a smaller "
                 "suite)")
    add_seed(parser)
    parser.add_argument("--radius", type=decimal_option, default=SUCCESS_RADIUS_M,
                        help=f"the landing radius [m], in (0, 10000]. Default: "
                             f"{SUCCESS_RADIUS_M:g}")
    return parser


def validate(args: argparse.Namespace) -> tuple:
    if args.episodes is not None:
        check_range("--episodes", args.episodes, 1)
    check_range("--seed", args.seed, 0)
    check_range("--radius", args.radius, 0.0, 10000.0, low_open=True)
    try:
        return (command_suite(args.suite, args.episodes, args.seed, DEFAULT_EPISODES),)
    except SuiteError as error:
        raise UsageError(f"--suite {args.suite}: {error}") from None


def run(suite: Suite, args: argparse.Namespace, command: str) -> dict:
    out = reachable(suite, args.radius)
    print(f"{command}\n{suite.name}, {out['episodes']} episodes, radius {args.radius:g} m: "
          "reachable by continuity with the truth")
    for start in STARTS:
        r = out[start]
        print(f"  from the {start:<9}: {100 * r['rate']:.1f} % "
              f"[{100 * r['ci95'][0]:.1f}, {100 * r['ci95'][1]:.1f}] ({r['reachable']})")
    sys.stdout.flush()
    return out


def main(argv: list[str] | None = None) -> dict:
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: "nothing was written")


if __name__ == "__main__":
    main()
