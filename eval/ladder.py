"""``python -m eval.ladder``: the flight setting from v1 to v2, one factor at a time.

Example (docs/flight-v2-ladder/ladder.md)::

    python -m eval.ladder --episodes 200 --out docs/flight-v2-ladder

Each rung changes one part of the flight setting and keeps the ones before it; every rung draws
the same seeds, and v2's fields come from their own stream, so a rung's episodes differ from
the previous rung's only in what that rung changes:

1. ``v1``: the `flight` preset, flown with `FLIGHT_SETTINGS`;
2. ``navigation``: `navigation="flight-v2"` (correlated fixes with a map-tie bias, the first
   fix's delay, the radar, the canopy not observed), every fix valid;
3. ``fix validity``: fixes only while the payload's camera is within the LVS's limits;
4. ``thrusters``: the 50-100 ms minimum on-time and Isp 215-220 s;
5. ``winds``: v2's horizontal winds and the vertical wind;
6. ``generator``: the consistent delivery: the `flight-v2` preset, whose first episodes from
   flight-heldout-v2's base seed are that suite's.

Written to ``--out``: ``ladder.json``, ``ladder.csv`` (one row per rung and policy) and
``ladder.md`` (success within 100 m and mission success per rung, with the change against the
rung before in points).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from agents.catalogue import UNGUIDED
from chute_env.conditions import (
    FLIGHT_SETTINGS,
    FLIGHT_V2_SETTINGS,
    PRESETS,
    Conditions,
    Delivery,
    Randomization,
    draw_conditions,
)
from eval import api
from eval.commandline import (
    OutputKind,
    check_backend,
    check_output,
    check_range,
    claim_output,
    command_main,
    description,
    staged_output,
)
from eval.options import (
    add_backend,
    add_episodes,
    add_out,
    add_policies,
    add_policy_timeout,
    add_progress,
    add_seed,
    add_workers,
    parse_policies,
    whole_number,
)
from eval.reports.render import markdown_table
from eval.suites import DRAWN_SUITES, Suite

PROG = "python -m eval.ladder"
OUTPUT = OutputKind(PROG, "ladder.json", ("ladder.json", "ladder.csv", "ladder.md"))
DEFAULT_POLICIES = "headline"
DEFAULT_EPISODES = 200
LOCAL_WORKERS_PER_CPU = 4
V2_SUITE = "flight-heldout-v2"


@dataclass(frozen=True)
class Rung:
    """One step of the ladder: its randomization, its env settings and an optional change of
    each drawn record."""

    name: str
    change: str
    randomization: Randomization
    env: dict
    adjust: Callable[[Conditions], Conditions] | None = None


def _every_fix_valid(c: Conditions) -> Conditions:
    assert c.navigation is not None
    return replace(c, navigation=replace(c.navigation, fix_max_off_nadir_rad=3.15,
                                         fix_max_rate_rad_s=100.0))


def rungs() -> tuple[Rung, ...]:
    v1, v2 = PRESETS["flight"], PRESETS["flight-v2"]
    v1_env = {k: v for k, v in FLIGHT_SETTINGS.items() if k != "randomization"}
    v2_env = {k: v for k, v in FLIGHT_V2_SETTINGS.items() if k != "randomization"}
    navigation_env = {**v1_env, "navigation": "flight-v2"}
    navigation = replace(v1, navigation=v2.navigation)
    thrusters = replace(navigation, hardware=v2.hardware, dispersion=v2.dispersion)
    winds = replace(thrusters, wind_m_s=v2.wind_m_s, shear_m_s_per_km=v2.shear_m_s_per_km,
                    vertical_wind=v2.vertical_wind)
    generator = replace(winds, offset_m=(0.0, 0.0), delivery=Delivery())
    assert generator == v2, "the last rung is the flight-v2 preset"
    return (Rung("v1", "the flight setting v1", v1, v1_env),
            Rung("navigation", "TRN, radar, canopy not observed (every fix valid)", navigation,
                 navigation_env, _every_fix_valid),
            Rung("fix validity", "fixes only within the camera's attitude and rate limits",
                 navigation, navigation_env),
            Rung("thrusters", "minimum on-time 50-100 ms, Isp 215-220 s", thrusters, v2_env),
            Rung("winds", "v2's horizontal winds, vertical wind", winds, v2_env),
            Rung("generator", "the consistent delivery (flight-v2)", generator, v2_env))


def rung_suite(rung: Rung, count: int, base_seed: int) -> Suite:
    episodes = []
    for i in range(count):
        c = draw_conditions(np.random.default_rng(base_seed + i), rung.randomization)
        episodes.append(rung.adjust(c) if rung.adjust else c)
    return Suite(f"ladder-{rung.name.replace(' ', '-')}", episodes,
                 [f"{rung.name}: episode {i}" for i in range(count)], 1,
                 f"{rung.change}; {count} episodes from base seed {base_seed}",
                 {"kind": "eval.ladder", "rung": rung.name, "base_seed": base_seed,
                  "count": count}, "ladder", dict(rung.env))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__),
                                     epilog=f"Example: {PROG} --episodes 200 --out "
                                            "docs/flight-v2-ladder")
    add_policies(parser, DEFAULT_POLICIES)
    add_episodes(parser, DEFAULT_EPISODES, note="per rung, from the base seed")
    parser.add_argument("--base-seed", type=whole_number, default=DRAWN_SUITES[V2_SUITE].base_seed,
                        help="episode i of every rung is drawn from default_rng(base seed + i). "
                             f"Default: {DRAWN_SUITES[V2_SUITE].base_seed} ({V2_SUITE}'s)")
    add_seed(parser, note="the bootstrap's")
    add_workers(parser, LOCAL_WORKERS_PER_CPU)
    add_backend(parser)
    add_policy_timeout(parser)
    add_out(parser, Path("reports/ladder"))
    add_progress(parser)
    return parser


def validate(args: argparse.Namespace) -> tuple:
    check_range("--episodes", args.episodes, 1, 100_000)
    check_range("--base-seed", args.base_seed, 0, 2**63 - 100_001)
    check_range("--seed", args.seed, 0)
    check_backend(args, LOCAL_WORKERS_PER_CPU)
    check_output(args.out, OUTPUT)
    specs = parse_policies(args)
    claim_output(args.out)
    return (specs,)


def main(argv: list[str] | None = None) -> dict:
    """Fly every rung, write; returns ladder.json's content."""
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: f"nothing was written ({args.out} is as it was)")


def figures(result: api.EvaluationResult) -> dict[str, dict]:
    """Per policy: success within 100 m, mission success and the mean parachute propellant."""
    out = {}
    for name, rows in result.rows.items():
        out[name] = {"success_rate": float(np.mean([r["success"] for r in rows])),
                     "mission_success_rate": float(np.mean([r["mission_success"]
                                                            for r in rows])),
                     "fuel_mean_kg": float(np.mean([r["fuel_kg"] for r in rows]))}
    return out


def run(specs, args: argparse.Namespace, command: str) -> dict:
    ladder = rungs()
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=len(ladder) * args.episodes * (len(specs) + 1), unit="episode",
                   desc="ladder", file=sys.stderr)
    table = []
    try:
        for rung in ladder:
            suite = rung_suite(rung, args.episodes, args.base_seed)
            reference = next((s for s in specs if s.name != UNGUIDED), specs[0])
            result = api.evaluate(specs, suite, reference=reference, seed=args.seed,
                                  workers=args.workers, backend=args.backend,
                                  ray_address=args.ray_address,
                                  progress=bar.update if bar else None)
            table.append({"rung": rung.name, "change": rung.change, "sha256": suite.sha256,
                          "env": rung.env, "policies": figures(result)})
    finally:
        if bar is not None:
            bar.close()
    out = {"command": command, "episodes": args.episodes, "base_seed": args.base_seed,
           "rungs": table}
    with staged_output(args.out, OUTPUT) as staging:
        (staging / "ladder.json").write_text(json.dumps(out, indent=2) + "\n")
        write_csv(staging / "ladder.csv", out)
        (staging / "ladder.md").write_text(markdown(out))
    print(markdown(out), file=sys.stderr)
    return out


def write_csv(path: Path, out: dict) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["rung", "policy", "success_rate", "mission_success_rate",
                         "fuel_mean_kg"])
        for entry in out["rungs"]:
            for name, f in entry["policies"].items():
                writer.writerow([entry["rung"], name, f["success_rate"],
                                 f["mission_success_rate"], f["fuel_mean_kg"]])


def markdown(out: dict) -> str:
    names = list(out["rungs"][0]["policies"])
    lines = ["# The flight setting from v1 to v2, one factor at a time", "",
             f"{out['episodes']} episodes per rung from base seed {out['base_seed']} "
             f"(`{out['command']}`). Each rung keeps the changes above it; the same seeds "
             "throughout. Per policy: success within 100 m at the hand-over / mission success "
             "(a touchdown within the pinpoint radius through the lander's divert, "
             "docs/mission.md), in %, and in brackets the change from the rung above in "
             "points.", ""]
    for key, title in (("success_rate", "Success within 100 m at the hand-over"),
                       ("mission_success_rate", "Mission success")):
        rows = []
        previous = None
        for entry in out["rungs"]:
            cells = []
            for name in names:
                value = 100 * entry["policies"][name][key]
                delta = "" if previous is None else (
                    f" ({value - 100 * previous['policies'][name][key]:+.1f})")
                cells.append(f"{value:.1f}{delta}")
            rows.append([entry["rung"], entry["change"], *cells])
            previous = entry
        lines += [f"## {title}", "", *markdown_table(["rung", "change", *names], rows), ""]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
