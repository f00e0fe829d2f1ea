"""``python -m eval.sweep``: the value of information and of hardware in the flight setting, one
factor at a time.

Example (docs/sweep/sweep.md, the README's flight figure)::

    python -m eval.sweep --episodes 100 --out docs/sweep

The trade study an EDL team runs: what does starting terrain-relative navigation at 6 km buy,
or a better map tie, or a larger tank?  Each factor is swept over its values on the same
episodes (the first ``--episodes`` of ``--suite``, common random numbers), every other condition
as drawn; the bold value is the setting's nominal one (the tank: the flight-v2 suites draw
12-18 kg, and ``flight_law`` plans on 12 kg).  Factors (:data:`FACTORS`):

* ``first_fix_altitude_m``: where the fixes begin (the env's ``navigation_sensors``
  ``fix_below_altitude_m``; a law that knows it is told, ``agents.catalogue.baseline_for``);
* ``fix_sigma_m``: the terrain-relative fix error's 1 sigma (``navigation.trn_sigma_m``);
* ``map_tie_sigma_m``: the map-tie bias's 1 sigma (each episode's drawn bias scaled);
* ``prior_sigma_m``: the inertial prior's 1 sigma (each episode's drawn prior error e scaled by
  k, and its true offset x - e moved to x - k e: the vehicle still aims with its estimate);
* ``max_thrust_n``: the backshell thrusters' thrust (the env's ``vehicle`` override);
* ``propellant_kg``: the backshell tank (each episode's usable propellant).

Per factor value and policy: success within 100 m at the hand-over, mission success and the
mean landed mass (``eval.mission``), and the references of the truth by continuity
(``eval.reachable``): the share reachable from the start and from the first fix with no thrust
before it.  Learned agents fly only where asked (``--policies``), and every shipped agent was
trained outside flight-v2, so the default flies the classical laws alone.

Written to ``--out``: ``sweep.json``, ``sweep.csv`` (one row per factor, value and policy),
``sweep.md`` (the tables) and ``sweep.png`` (mission success and landed mass against each
factor).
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
from chute_env.hardware import FLIGHT_NAVIGATION, NavigationConditions, NavigationSensors
from eval import api, reachable
from eval.commandline import (
    OutputKind,
    UsageError,
    check_backend,
    check_output,
    check_range,
    claim_output,
    command_main,
    description,
    staged_output,
)
from eval.ladder import figures
from eval.options import (
    add_backend,
    add_episodes,
    add_out,
    add_policies,
    add_policy_timeout,
    add_progress,
    add_seed,
    add_suite,
    add_workers,
    parse_policies,
)
from eval.reports.render import markdown_table
from eval.suites import Suite, SuiteError, check_suite, command_suite

PROG = "python -m eval.sweep"
OUTPUT = OutputKind(PROG, "sweep.json", ("sweep.json", "sweep.csv", "sweep.md", "sweep.png"))
DEFAULT_SUITE = "flight-heldout-v2"
DEFAULT_POLICIES = "zero,pid,zem_gated,flight_law"
DEFAULT_EPISODES = 100
LOCAL_WORKERS_PER_CPU = 4
# the flight-v2 preset's spreads (chute_env.distributions): the map tie and the prior
NOMINAL_MAP_TIE_SIGMA_M = 15.0
NOMINAL_PRIOR_SIGMA_M = NavigationSensors().prior_position_m


@dataclass(frozen=True)
class Factor:
    """One swept quantity: its values and how a suite flies at one of them."""

    name: str
    unit: str
    description: str
    values: tuple[float, ...]
    nominal: float
    apply: Callable[[Suite, float], Suite]


def _navigation(c, **changes):
    return replace(c, navigation=replace(c.navigation or NavigationConditions(), **changes))


def _episodes(suite: Suite, change: Callable) -> Suite:
    return replace(suite, episodes=[change(c) for c in suite.episodes])


def _env(suite: Suite, key: str, **changes) -> Suite:
    merged = dict(suite.env.get(key) or {})
    for name, value in changes.items():
        if isinstance(value, dict):
            value = {**(merged.get(name) or {}), **value}
        merged[name] = value
    return replace(suite, env={**suite.env, key: merged})


def _first_fix(suite: Suite, altitude_m: float) -> Suite:
    return _env(suite, "navigation_sensors", fix_below_altitude_m=altitude_m)


def _fix_sigma(suite: Suite, sigma_m: float) -> Suite:
    return _episodes(suite, lambda c: _navigation(c, trn_sigma_m=sigma_m))


def _map_tie(suite: Suite, sigma_m: float) -> Suite:
    k = sigma_m / NOMINAL_MAP_TIE_SIGMA_M
    return _episodes(suite, lambda c: _navigation(
        c, map_tie_bias_m=k * (c.navigation or NavigationConditions()).map_tie_bias_m))


def _prior(suite: Suite, sigma_m: float) -> Suite:
    k = sigma_m / NOMINAL_PRIOR_SIGMA_M

    def change(c):
        if c.prior_error_m is None:
            raise SuiteError("prior_sigma_m sweeps a suite whose episodes carry their prior "
                             "error (the consistent delivery, e.g. flight-heldout-v2)")
        e = c.prior_error_m
        return replace(c, prior_error_m=k * e, offset_m=c.offset_m + (1.0 - k) * e)

    return _episodes(suite, change)


def _thrust(suite: Suite, thrust_n: float) -> Suite:
    return _env(suite, "vehicle", thrusters={"max_thrust_n": thrust_n})


def _tank(suite: Suite, propellant_kg: float) -> Suite:
    return _episodes(suite, lambda c: replace(c, thrusters=replace(c.thrusters,
                                                                   propellant_kg=propellant_kg)))


FACTORS = (
    Factor("first_fix_altitude_m", "m", "the altitude where terrain-relative fixes begin",
           (3000.0, 4200.0, 5000.0, 6000.0, 6500.0), NavigationSensors().fix_below_altitude_m,
           _first_fix),
    Factor("fix_sigma_m", "m", "the terrain-relative fix error (1 sigma)",
           (4.0, 8.0, 12.0, 20.0, 30.0), NavigationConditions().trn_sigma_m, _fix_sigma),
    Factor("map_tie_sigma_m", "m", "the map-tie bias (1 sigma)",
           (0.0, 7.5, 15.0, 30.0, 45.0), NOMINAL_MAP_TIE_SIGMA_M, _map_tie),
    Factor("prior_sigma_m", "m", "the inertial prior before the first fix (1 sigma)",
           (0.0, 250.0, 500.0, 1000.0, 1250.0), NOMINAL_PRIOR_SIGMA_M, _prior),
    Factor("max_thrust_n", "N", "the backshell thrusters' thrust",
           (250.0, 375.0, 500.0, 750.0, 1000.0), 500.0, _thrust),
    Factor("propellant_kg", "kg", "the backshell tank (usable propellant)",
           (4.0, 8.0, 12.0, 16.0, 24.0), 16.0, _tank),
)
FACTOR_NAMES = tuple(f.name for f in FACTORS)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=description(__doc__),
                                     epilog=f"Example: {PROG} --episodes 100 --out docs/sweep")
    add_suite(parser, DEFAULT_SUITE)
    add_policies(parser, DEFAULT_POLICIES)
    add_episodes(parser, None, note="the first episodes of the suite",
                 default_text=f"{DEFAULT_EPISODES} (all of a smaller suite)")
    parser.add_argument("--factors", default=",".join(FACTOR_NAMES),
                        help=f"the factors to sweep, comma-separated, of {', '.join(FACTOR_NAMES)}."
                             " Default: all")
    add_seed(parser, note="the bootstrap's, and a preset:NAME suite's base seed")
    add_workers(parser, LOCAL_WORKERS_PER_CPU)
    add_backend(parser)
    add_policy_timeout(parser)
    add_out(parser, Path("reports/sweep"))
    add_progress(parser)
    return parser


def validate(args: argparse.Namespace) -> tuple:
    if args.episodes is not None:
        check_range("--episodes", args.episodes, 1, 100_000)
    check_range("--seed", args.seed, 0)
    check_backend(args, LOCAL_WORKERS_PER_CPU)
    check_output(args.out, OUTPUT)
    chosen = [t.strip() for t in args.factors.split(",") if t.strip()]
    unknown = [t for t in chosen if t not in FACTOR_NAMES]
    if not chosen or unknown:
        raise UsageError(f"--factors must name some of {', '.join(FACTOR_NAMES)}, got "
                         f"{args.factors!r}")
    factors = [f for f in FACTORS if f.name in chosen]
    specs = parse_policies(args)
    try:
        suite = command_suite(args.suite, args.episodes, args.seed, DEFAULT_EPISODES)
        navigation = suite.env.get("navigation")
        if navigation not in FLIGHT_NAVIGATION:
            raise SuiteError(f"the sweep is of the flight setting: it needs a flight suite "
                             f"(navigation {' or '.join(FLIGHT_NAVIGATION)}), this one "
                             f"flies navigation={navigation!r}")
        variants = [[f.apply(renamed(suite, f, v), v) for v in f.values] for f in factors]
        for variant in (v for row in variants for v in row):
            check_suite(variant, "suite")
    except (SuiteError, ValueError) as error:
        raise UsageError(f"--suite {args.suite}: {error}") from None
    claim_output(args.out)
    return specs, suite, factors, variants


def renamed(suite: Suite, factor: Factor, value: float) -> Suite:
    """The suite under its own name at one factor value (not the frozen suite's name)."""
    return replace(suite, name=f"{suite.name}.{factor.name}-{value:g}", source="sweep")


def main(argv: list[str] | None = None) -> dict:
    """Fly every factor value, write; returns sweep.json's content."""
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: f"nothing was written ({args.out} is as it was)")


def value_figures(result: api.EvaluationResult, suite: Suite) -> dict:
    """Per policy: eval.ladder's figures and the mean landed mass; and the references."""
    out = figures(result)
    for name, rows in result.rows.items():
        masses = [r["landed_mass_kg"] for r in rows if r["landed_mass_kg"] is not None]
        out[name]["landed_mass_mean_kg"] = float(np.mean(masses)) if masses else None
    reached = reachable.reachable(suite)
    n = len(suite.episodes)
    return {"policies": out, "reachable_from_start": reached["start"]["reachable"] / n,
            "reachable_from_first_fix": reached["first fix"]["reachable"] / n}


def run(specs, suite: Suite, factors, variants, args: argparse.Namespace,
        command: str) -> dict:
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        total = sum(len(f.values) for f in factors) * len(suite.episodes) * (len(specs) + 1)
        bar = tqdm(total=total, unit="episode", desc="sweep", file=sys.stderr)
    table = []
    reference = next((s for s in specs if s.name != UNGUIDED), specs[0])
    try:
        for factor, suites in zip(factors, variants):
            for value, variant in zip(factor.values, suites):
                result = api.evaluate(specs, variant, reference=reference, seed=args.seed,
                                      workers=args.workers, backend=args.backend,
                                      ray_address=args.ray_address,
                                      progress=bar.update if bar else None)
                table.append({"factor": factor.name, "value": value,
                              "nominal": value == factor.nominal,
                              **value_figures(result, variant)})
    finally:
        if bar is not None:
            bar.close()
    out = {"command": command, "suite": suite.name, "suite_sha256": suite.sha256,
           "episodes": len(suite.episodes),
           "factors": [{"name": f.name, "unit": f.unit, "description": f.description,
                        "values": list(f.values), "nominal": f.nominal} for f in factors],
           "rows": table}
    with staged_output(args.out, OUTPUT) as staging:
        (staging / "sweep.json").write_text(json.dumps(out, indent=2) + "\n")
        write_csv(staging / "sweep.csv", out)
        (staging / "sweep.md").write_text(markdown(out))
        plot(out, staging / "sweep.png")
    print(markdown(out), file=sys.stderr)
    return out


def write_csv(path: Path, out: dict) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["factor", "value", "policy", "success_rate", "mission_success_rate",
                         "landed_mass_mean_kg", "fuel_mean_kg", "reachable_from_start",
                         "reachable_from_first_fix"])
        for row in out["rows"]:
            for name, f in row["policies"].items():
                writer.writerow([row["factor"], row["value"], name, f["success_rate"],
                                 f["mission_success_rate"], f["landed_mass_mean_kg"],
                                 f["fuel_mean_kg"], row["reachable_from_start"],
                                 row["reachable_from_first_fix"]])


def markdown(out: dict) -> str:
    lines = ["# The value of information and hardware in the flight setting", "",
             f"The first {out['episodes']} episodes of `{out['suite']}`, the same episodes at "
             f"every value (`{out['command']}`).  Per policy: mission success in % / mean "
             "landed mass in kg; the references are the truth's, by continuity "
             "(`eval.reachable`): the share within 100 m reachable from the start and from "
             "the first fix with no thrust before it.  The nominal value is in bold.", ""]
    for factor in out["factors"]:
        rows = [r for r in out["rows"] if r["factor"] == factor["name"]]
        names = list(rows[0]["policies"])
        body = []
        for r in rows:
            value = f"{r['value']:g}"
            cells = []
            for name in names:
                f = r["policies"][name]
                mass = "—" if f["landed_mass_mean_kg"] is None else (
                    f"{f['landed_mass_mean_kg']:.1f}")
                cells.append(f"{100 * f['mission_success_rate']:.0f} / {mass}")
            body.append([f"**{value}**" if r["nominal"] else value, *cells,
                         f"{100 * r['reachable_from_start']:.0f}",
                         f"{100 * r['reachable_from_first_fix']:.0f}"])
        lines += [f"## {factor['description']} (`{factor['name']}`, {factor['unit']})", "",
                  *markdown_table([factor["unit"], *(f"`{n}`" for n in names),
                                   "reachable from the start %",
                                   "reachable from the first fix %"], body), ""]
    return "\n".join(lines)


def plot(out: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    factors = out["factors"]
    fig, axes = plt.subplots(2, len(factors), figsize=(3.2 * len(factors), 5.6),
                             squeeze=False)
    for column, factor in enumerate(factors):
        rows = [r for r in out["rows"] if r["factor"] == factor["name"]]
        values = [r["value"] for r in rows]
        for name in rows[0]["policies"]:
            success = [100 * r["policies"][name]["mission_success_rate"] for r in rows]
            mass = [r["policies"][name]["landed_mass_mean_kg"] for r in rows]
            axes[0, column].plot(values, success, marker="o", label=name)
            axes[1, column].plot(values, [np.nan if m is None else m for m in mass],
                                 marker="o", label=name)
        axes[0, column].plot(values, [100 * r["reachable_from_first_fix"] for r in rows],
                             "k--", label="reachable from the first fix (truth)")
        for row in (0, 1):
            axes[row, column].axvline(factor["nominal"], color="0.8", zorder=0)
        axes[0, column].set_title(factor["name"], fontsize=9)
        axes[1, column].set_xlabel(f"{factor['name']} [{factor['unit']}]", fontsize=8)
    axes[0, 0].set_ylabel("mission success [%]")
    axes[1, 0].set_ylabel("landed mass [kg]")
    axes[0, -1].legend(fontsize=7, loc="best")
    fig.suptitle(f"One factor at a time on the first {out['episodes']} episodes of "
                 f"{out['suite']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
