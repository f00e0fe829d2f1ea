"""``python -m eval.crossover``: where guided parachute descent starts to pay, against the divert.

Example (what ``make benchmark`` runs)::

    python -m eval.crossover --policies pd,pid,flight_law,flight_law_mission,flight_agent \\
        --suite flight-heldout-v2 --episodes 300 --workers 2 --out reports/crossover

Every policy and ``zero`` (no thrust on the parachute, then the lander's divert: the row to
beat) fly the same episodes once (``eval.api.evaluate``); their hand-over states are then scored
through ``chute_env.mission`` at each divert authority of ``--authorities`` [m/s^2] and each
pinpoint radius of ``--radii`` [m] (the lander's other numbers stay the defaults of
``PoweredDescent``).  Per (authority, radius) and policy: the mission success rate and the mean
landed mass.  Beside the policies, ``hindsight``: per episode the best flown outcome of any
policy, ``zero`` included (a mission if any policy lands one, then the most landed mass), an
upper envelope of what choosing among them with perfect foresight would give, not a bound of
every policy (the oracle of ``eval.oracle`` optimises the hand-over miss and stores no hand-over
velocity, so it has no divert).

The crossover of a radius: the largest authority up to which the best guided policy (the
highest mission success among those flown with thrust) lands more missions than ``zero`` at
every authority swept; above it diverting later is as good (None: not even at the smallest).
Writes ``crossover.json`` (everything), ``crossover.csv`` (one row per radius, authority and
policy), ``crossover.md`` (the tables) and ``crossover.png`` (mission success and landed mass
against the authority) to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from agents.catalogue import UNGUIDED
from chute_env.mission import PoweredDescent
from eval import api
from eval.commandline import (
    OutputKind,
    UsageError,
    check_backend,
    check_output,
    check_range,
    claim_output,
    command_main,
    description,
    parse_json,
    powered_descent_option,
    staged_output,
)
from eval.mission import is_guided, loaded_propellant_kg, outcome_of, row_landed_mass_kg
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
    decimal_number,
    parse_policies,
)
from eval.policies import HINDSIGHT_ROW
from eval.reports.evaluation import fmt
from eval.reports.render import markdown_table
from eval.suites import SuiteError, command_suite

PROG = "python -m eval.crossover"
OUTPUT = OutputKind(PROG, "crossover.json",
                    ("crossover.json", "crossover.csv", "crossover.md", "crossover.png"))
DEFAULT_POLICIES = "flight_law,flight_law_mission,flight_agent"
DEFAULT_SUITE = "flight-heldout-v2"
DEFAULT_EPISODES = 300
DEFAULT_AUTHORITIES = "0.25,0.5,1,1.5,2,3,4,5,6,8,12"
DEFAULT_RADII = "50,100,200"
LOCAL_WORKERS_PER_CPU = 4


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=description(__doc__),
        epilog=f"Example: {PROG} --policies pd,pid,{DEFAULT_POLICIES} --suite {DEFAULT_SUITE} "
               f"--episodes {DEFAULT_EPISODES}")
    add_policies(parser, DEFAULT_POLICIES)
    add_suite(parser, DEFAULT_SUITE)
    add_episodes(parser, None, default_text=f"the first {DEFAULT_EPISODES} (all of a smaller "
                 "suite)")
    parser.add_argument("--authorities", default=DEFAULT_AUTHORITIES,
                        help="comma-separated lateral divert accelerations [m/s^2], each in "
                             f"(0, 100]. Default: {DEFAULT_AUTHORITIES}")
    parser.add_argument("--radii", default=DEFAULT_RADII,
                        help="comma-separated pinpoint radii [m], each in (0, 10000]. Default: "
                             f"{DEFAULT_RADII}")
    add_seed(parser)
    add_powered_descent(parser, note="but divert_acceleration_m_s2 and pinpoint_radius_m, "
                        "which the sweep sets")
    add_workers(parser, LOCAL_WORKERS_PER_CPU)
    add_backend(parser)
    add_policy_timeout(parser)
    add_out(parser, Path("reports/crossover"))
    add_progress(parser)
    return parser


def _numbers(option: str, text: str, high: float) -> list[float]:
    """A comma-separated list of numbers in (0, high], sorted, without repeats."""
    tokens = [t.strip() for t in text.split(",") if t.strip()]
    if not tokens:
        raise UsageError(f"{option} is empty: give comma-separated numbers in (0, {high:g}]")
    values = []
    for token in tokens:
        try:
            value = decimal_number(token)
        except ValueError:
            raise UsageError(f"{option} must be comma-separated numbers in (0, {high:g}], got "
                             f"{token!r}") from None
        check_range(option, value, 0.0, high, low_open=True)
        values.append(value)
    return sorted(set(values))


SWEPT = ("divert_acceleration_m_s2", "pinpoint_radius_m")  # the PoweredDescent fields swept


def validate(args: argparse.Namespace) -> tuple:
    if args.episodes is not None:
        check_range("--episodes", args.episodes, 1)
    check_range("--seed", args.seed, 0)
    check_backend(args, LOCAL_WORKERS_PER_CPU)
    authorities = _numbers("--authorities", args.authorities, 100.0)
    radii = _numbers("--radii", args.radii, 10000.0)
    descent = powered_descent_option(args.powered_descent)
    swept = [key for key in SWEPT if key in parse_json(args.powered_descent or "{}")]
    if swept:
        raise UsageError(f"--powered-descent must not set {', '.join(swept)}: the sweep sets "
                         "them (--authorities, --radii)")
    check_output(args.out, OUTPUT)
    try:
        suite = command_suite(args.suite, args.episodes, args.seed, DEFAULT_EPISODES)
    except SuiteError as error:
        raise UsageError(f"--suite {args.suite}: {error}") from None
    specs = parse_policies(args)
    if all(spec.name == UNGUIDED for spec in specs):
        raise UsageError(f"--policies must name a guided policy besides {UNGUIDED}: the "
                         f"crossover compares the best guided one with {UNGUIDED}")
    claim_output(args.out)
    return suite, specs, authorities, radii, descent


def main(argv: list[str] | None = None) -> dict:
    """Fly, score at every authority and radius, write; returns crossover.json's content."""
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: f"nothing was written ({args.out} is as it was)")


def _label(value: float) -> str:
    """A swept number as text, distinct for distinct values (the shortest text that reads back
    as the same float, without a trailing ".0")."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def episode_outcomes(rows: list[dict], guided: bool, loaded: list[float],
                     descent: PoweredDescent) -> list[tuple[bool, float | None]]:
    """(mission success, landed mass [kg] or None without a hand-over) per episode."""
    out: list[tuple[bool, float | None]] = []
    for row in rows:
        t = outcome_of(row, descent)
        out.append((False, None) if t is None else (t.mission_success, row_landed_mass_kg(
            row, t, descent, guided, loaded[row["episode"]])))
    return out


def _figures(outcomes: list[tuple[bool, float | None]]) -> dict:
    masses = [m for _, m in outcomes if m is not None]
    return {"mission_success_rate": float(np.mean([s for s, _ in outcomes])),
            "landed_mass_mean_kg": float(np.mean(masses)) if masses else None}


def _hindsight(per_policy: list[list[tuple[bool, float | None]]]) -> list[tuple]:
    """Per episode the best outcome of any policy: a mission first, then the most mass."""
    return [max(choices, key=lambda o: (o[0], -np.inf if o[1] is None else o[1]))
            for choices in zip(*per_policy)]


def score(rows: dict[str, list[dict]], loaded: dict[str, list[float]],
          authorities: list[float], radii: list[float],
          base: PoweredDescent | None = None) -> dict:
    """The table of the module docstring from the flown rows (``loaded[policy][episode]``: the
    backshell tank's load), each authority and radius set on ``base`` (default: the
    defaults)."""
    guided = {name: is_guided(r) for name, r in rows.items()}
    table: list[dict] = []
    crossover: dict[str, float | None] = {}
    for radius in radii:
        last_paying, paying_so_far = None, True
        for a in sorted(authorities):
            descent = replace(base or PoweredDescent(), divert_acceleration_m_s2=a,
                              pinpoint_radius_m=radius)
            outcomes = {n: episode_outcomes(r, guided[n], loaded[n], descent)
                        for n, r in rows.items()}
            figures = {n: _figures(o) for n, o in outcomes.items()}
            figures[HINDSIGHT_ROW] = _figures(_hindsight(list(outcomes.values())))
            rates = {n: f["mission_success_rate"] for n, f in figures.items()
                     if n != HINDSIGHT_ROW and guided[n]}
            best = max(rates, key=lambda n: rates[n]) if rates else None
            pays = bool(best is not None
                        and rates[best] > figures[UNGUIDED]["mission_success_rate"])
            paying_so_far = paying_so_far and pays
            if paying_so_far:
                last_paying = a
            entry = {"radius_m": radius, "authority_m_s2": a, "policies": figures,
                     "best_guided": best, "best_guided_pays": pays}
            table.append(entry)
        crossover[_label(radius)] = last_paying
    return {"table": table, "crossover_authority_m_s2": crossover, "guided": guided}


def run(suite, specs, authorities: list[float], radii: list[float], descent: PoweredDescent,
        args: argparse.Namespace, command: str) -> dict:
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=len(suite.episodes) * (len(specs) + 1), unit="episode",
                   desc="crossover", file=sys.stderr)
    try:
        result = api.evaluate(specs, suite, reference=specs[0], workers=args.workers,
                              backend=args.backend, ray_address=args.ray_address,
                              progress=bar.update if bar else None,
                              descent=descent)
    finally:
        if bar is not None:
            bar.close()
    loaded = {s.name: loaded_propellant_kg(s, suite) for s in result.specs}
    out = score(result.rows, loaded, authorities, radii, descent)
    own = replace(descent, divert_acceleration_m_s2=None).lateral_acceleration_m_s2
    out.update(command=command, suite={"name": suite.name, "sha256": suite.sha256,
                                       "episodes": len(suite.episodes)},
               powered_descent=descent.to_dict(), own_authority_m_s2=own,
               swept=list(SWEPT))
    with staged_output(args.out, OUTPUT) as staging:
        (staging / "crossover.json").write_text(json.dumps(out, indent=2) + "\n")
        write_csv(staging / "crossover.csv", out)
        (staging / "crossover.md").write_text(markdown(out))
        plot(staging / "crossover.png", out)
    print(markdown(out), file=sys.stderr)
    return out


def write_csv(path: Path, out: dict) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["radius_m", "authority_m_s2", "policy", "mission_success_rate",
                         "landed_mass_mean_kg"])
        for entry in out["table"]:
            for name, f in entry["policies"].items():
                writer.writerow([entry["radius_m"], entry["authority_m_s2"], name,
                                 f["mission_success_rate"], f["landed_mass_mean_kg"]])


def markdown(out: dict) -> str:
    names = list(out["table"][0]["policies"])
    suite = out["suite"]
    lines = [f"# Crossover on {suite['name']} ({suite['episodes']} episodes)", "",
             "Mission success (mean landed mass, kg) against the lander's lateral divert "
             "authority, per pinpoint radius (`python -m eval.crossover`). `zero`: no thrust on "
             "the parachute, then the divert; `hindsight`: per episode the best flown outcome "
             "of any policy (an envelope of the flown policies, not a bound). The lander's own "
             f"authority (tilt-limited, `chute_env.mission`) is "
             f"{out['own_authority_m_s2']:.2f} m/s²; the sweep sets the authority and the "
             "radius.", ""]
    swept = sorted({e["authority_m_s2"] for e in out["table"]})
    for radius, authority in out["crossover_authority_m_s2"].items():
        if authority is None:
            verdict = f"not even at the smallest authority swept ({_label(swept[0])} m/s²)"
        elif authority == swept[-1]:
            verdict = (f"at every authority swept ({_label(swept[0])}–{_label(swept[-1])} "
                       "m/s²)")
        else:
            verdict = (f"at every authority swept up to {_label(authority)} m/s², not at "
                       f"{_label(swept[swept.index(authority) + 1])} m/s²")
        lines.append(f"- radius {radius} m: the best guided policy lands more missions than "
                     f"`zero` {verdict}.")
    lines += ["", "Point estimates on these episodes; the mission table of `python -m eval` "
              "gives the paired intervals at one authority."]
    lines.append("")
    for radius in out["crossover_authority_m_s2"]:
        rows = [[_label(entry["authority_m_s2"]), *(
                    f"{100 * f['mission_success_rate']:.1f} % ({fmt(f['landed_mass_mean_kg'], 1)})"
                    for f in entry["policies"].values()),
                 "yes" if entry["best_guided_pays"] else "no"]
                for entry in out["table"] if _label(entry["radius_m"]) == radius]
        lines += [f"## Pinpoint radius {radius} m", "",
                  *markdown_table(["authority [m/s²]", *names, "best guided pays"], rows), ""]
    return "\n".join(lines)


def plot(path: Path, out: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    radii = list(out["crossover_authority_m_s2"])
    fig, axes = plt.subplots(2, len(radii), figsize=(4.2 * len(radii), 6.4), squeeze=False,
                             sharex=True)
    names = list(out["table"][0]["policies"])
    for column, radius in enumerate(radii):
        entries = [e for e in out["table"] if _label(e['radius_m']) == radius]
        x = [e["authority_m_s2"] for e in entries]
        for name in names:
            style = {"linestyle": ":" if name == HINDSIGHT_ROW else "-",
                     "linewidth": 2.4 if name == UNGUIDED else 1.4, "marker": "o",
                     "markersize": 3}
            axes[0, column].plot(x, [100 * e["policies"][name]["mission_success_rate"]
                                     for e in entries], label=name, **style)
            mass = [e["policies"][name]["landed_mass_mean_kg"] for e in entries]
            axes[1, column].plot(x, [np.nan if m is None else m for m in mass], **style)
        axes[0, column].set_title(f"pinpoint radius {radius} m")
        axes[0, column].set_ylabel("mission success [%]")
        axes[1, column].set_ylabel("landed mass, mean [kg]")
        axes[1, column].set_xlabel("lateral divert authority [m/s²]")
        axes[1, column].set_xscale("log")
        for ax in axes[:, column]:
            ax.grid(alpha=0.3)
            ax.axvline(out["own_authority_m_s2"], color="0.5",
                       linewidth=0.8, linestyle="--")
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].annotate("the lander's own authority (chute_env.mission)",
                        xy=(out["own_authority_m_s2"], 0.02),
                        xycoords=("data", "axes fraction"), fontsize=7, color="0.4",
                        rotation=90, ha="right", va="bottom")
    fig.suptitle(f"Guided parachute descent against the divert: {out['suite']['name']}, "
                 f"{out['suite']['episodes']} episodes")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
