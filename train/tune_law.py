"""python -m train.tune_law: the tuning of ``flight_law`` (``agents.flight.FlightLaw``), on
validation episodes only.

Every configuration of a grid flies the same validation episodes of the two flight settings:
``preset:flight-v2`` from base seed 10,000,000 and ``preset:flight`` from base seed 11,000,000
(``eval.suites.VALIDATION_SEED`` and above; no frozen suite), each flown with its own env
(``eval.suites.PRESET_ENV``).  It prints, per configuration and setting, the success within
100 m at the hand-over, the mission success and the mean parachute propellant, and the four
paired differences from the PID flown on the same episodes (success and mission success, on
each setting: the figures ``flight_law`` must beat the PID on) with their 95 % bootstrap
intervals (``eval.stats.mean_interval`` of the per-episode differences).  It ranks the
configurations by the smallest lower bound of the four intervals, ties by the sum of the four
differences.  ``--candidates`` flies a JSON list of configurations in place of the grid (the
selection among a few finalists on more episodes).  The grid or the candidates, the episodes
and the count of configurations are the tuning budget ``agents/catalogue.json`` states.

    python -m train.tune_law --episodes 200
    python -m train.tune_law --episodes 1000 --candidates '[{}, {"coast_miss_m": 100.0}]'
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import numpy as np

from agents.catalogue import make_baseline
from agents.flight import FlightLaw
from chute_env.envs.vector import MarsParachuteVectorEnv
from eval import mission
from eval.commandline import UsageError, check_range, command_main
from eval.options import whole_number
from eval.runner import fly
from eval.stats import mean_interval
from eval.suites import PRESET_ENV, VALIDATION_SEED, load_suite

SETTINGS = (("flight-v2", VALIDATION_SEED), ("flight", VALIDATION_SEED + 1_000_000))
# the grid: FlightLaw arguments and their values (every combination is one configuration)
GRID = {
    "prefix_thrust_n": (250.0, 500.0),
    "prefix_propellant_kg": (2.0, 4.0),
    "coast_s": (3.0, 6.0),
    "taper_s": (5.0, 10.0),
    "slew_n_s": (125.0, 250.0),
}
MAX_EPISODES = 10_000
TUNING_WIDTH = 200  # vehicles flown side by side
KEYS = ("success", "mission_success")  # the figures flight_law must beat the PID on


def configurations(grid: dict[str, tuple]) -> list[dict]:
    """Every combination of the grid's values, in a fixed order."""
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*grid.values())]


def score(law, setting: str, base_seed: int, episodes: int) -> dict:
    """Success, mission success and mean propellant of ``law`` (a classical law's object) on
    ``episodes`` validation episodes of the preset ``setting`` (drawn from ``base_seed``)."""
    figures = episode_figures(law, setting, base_seed, episodes)
    return {key: float(np.mean(values)) for key, values in figures.items()}


def episode_figures(law, setting: str, base_seed: int, episodes: int) -> dict:
    """:func:`score`'s figures per episode: arrays of success and mission success (0/1) and of
    the propellant [kg], in the order of the episodes."""
    suite = load_suite(f"preset:{setting}", episodes, base_seed)
    # one slot per episode (up to TUNING_WIDTH): the law's rows are independent, so the figures
    # are the evaluation's, and the per-step cost of its predictor is shared by the whole batch
    env = MarsParachuteVectorEnv(num_envs=min(episodes, TUNING_WIDTH), randomization="nominal",
                                 **PRESET_ENV[setting])
    obs, _ = env.reset(seed=0)
    rows, _ = fly(law, env, obs, list(enumerate(suite.episodes)))
    env.close()
    loaded = [c.thrusters.propellant_kg for c in suite.episodes]
    mission.add_mission_figures(rows, mission.descent_of(suite), loaded)
    return {"success": np.array([float(bool(r["success"])) for r in rows]),
            "mission_success": np.array([float(bool(r["mission_success"])) for r in rows]),
            "propellant_kg": np.array([float(r["fuel_kg"]) for r in rows])}


def margins(figures: dict, pid: dict) -> list[tuple[str, float, float, float]]:
    """The four paired differences from the PID: (name, mean, 95 % low, 95 % high), success and
    mission success on each setting (``figures`` and ``pid``: :func:`episode_figures` per
    setting, flown on the same episodes)."""
    out = []
    for k, setting in enumerate(figures):
        for j, key in enumerate(KEYS):
            d = figures[setting][key] - pid[setting][key]
            low, high = mean_interval(d, k * len(KEYS) + j)
            out.append((f"{setting} {key}", float(d.mean()), low, high))
    return out


def candidates(text: str) -> list[dict]:
    """``--candidates``: a JSON list of FlightLaw keyword dicts (each built once to check it)."""
    try:
        configs = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"--candidates must be a JSON list of objects: {error}") from None
    if not isinstance(configs, list) or not configs or not all(
            isinstance(c, dict) for c in configs):
        raise ValueError(f"--candidates must be a non-empty JSON list of objects, got {text!r}"
                         [:300])
    for config in configs:
        try:
            make_baseline("flight_law", **config)  # an unknown key is named with the accepted
        except ValueError as error:
            raise ValueError(f"--candidates: {error}") from None
    return configs


PROG = "python -m train.tune_law"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=whole_number, default=200,
                        help=f"validation episodes per setting (1 to {MAX_EPISODES:,}). "
                             "Default: 200")
    parser.add_argument("--candidates", default=None, metavar="JSON",
                        help="a JSON list of FlightLaw keyword dicts to fly in place of the "
                             "grid, e.g. '[{}, {\"coast_miss_m\": 100.0}]'")
    return parser


def validate(args: argparse.Namespace) -> tuple[list[dict]]:
    check_range("--episodes", args.episodes, 1, MAX_EPISODES)
    try:
        return (configurations(GRID) if args.candidates is None else candidates(args.candidates),)
    except ValueError as error:
        raise UsageError(str(error)) from None


def run(grid: list[dict], args: argparse.Namespace, command: str) -> None:
    print(f"{len(grid)} configurations x {len(SETTINGS)} settings x {args.episodes} validation "
          f"episodes", flush=True)
    pid = {setting: episode_figures(make_baseline("pid"), setting, seed, args.episodes)
           for setting, seed in SETTINGS}
    print(f"[pid] {cells(pid)}", flush=True)
    results = []
    for k, config in enumerate(grid):
        start = time.perf_counter()
        figures = {setting: episode_figures(FlightLaw(**config), setting, seed, args.episodes)
                   for setting, seed in SETTINGS}
        paired = margins(figures, pid)
        lows = [low for _, _, low, _ in paired]
        results.append((min(lows), sum(m for _, m, _, _ in paired), -k, config))
        print(f"[{k}] {config}  {cells(figures)}  over pid: " + ", ".join(
            f"{name} {100 * m:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}]"
            for name, m, low, high in paired) + f"; smallest low {100 * min(lows):+.1f} points "
            f"({time.perf_counter() - start:.0f} s)", flush=True)
    best = max(results)
    print(f"best: [{-best[2]}] {best[3]} (smallest lower bound over pid {100 * best[0]:+.1f} "
          f"points, sum of the differences {100 * best[1]:+.1f})")


def main(argv: list[str] | None = None) -> None:
    """Fly the grid (or the candidates) and rank it; it writes nothing, so an interruption
    loses only the printed lines not yet flown."""
    command_main(PROG, build_parser(), argv, validate, run,
                 lambda args: "it writes nothing; the configurations printed are flown")


def cells(figures: dict) -> str:
    return "  ".join(f"{s}: success {np.mean(f['success']):.3f} mission "
                     f"{np.mean(f['mission_success']):.3f} propellant "
                     f"{np.mean(f['propellant_kg']):.2f} kg" for s, f in figures.items())


if __name__ == "__main__":
    main()
