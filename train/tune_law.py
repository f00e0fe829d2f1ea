"""python -m train.tune_law: the tuning of ``flight_law`` (``agents.flight.FlightLaw``), on
validation episodes only.

Every configuration of a grid flies the same validation episodes of the two flight settings:
``preset:flight-v2`` from base seed 10,000,000 and ``preset:flight`` from base seed 11,000,000
(``eval.suites.VALIDATION_SEED`` and above; no frozen suite), each flown with its own env
(``eval.suites.PRESET_ENV``).  It prints, per configuration and setting, the success within
100 m at the hand-over, the mission success and the mean parachute propellant, and ranks the
configurations by the sum over both settings of mission success plus success (the two figures
``flight_law`` must beat the PID on).  The grid, the episodes and the count of configurations
are the tuning budget ``agents/catalogue.json`` states.

    python -m train.tune_law --episodes 200
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time

import numpy as np

from agents.flight import FlightLaw
from chute_env.envs.vector import MarsParachuteVectorEnv
from chute_env.mission import powered_descent
from eval import mission
from eval.policies import BATCH_WIDTH
from eval.runner import fly
from eval.suites import PRESET_ENV, VALIDATION_SEED, load_suite

SETTINGS = (("flight-v2", VALIDATION_SEED), ("flight", VALIDATION_SEED + 1_000_000))
# the grid: FlightLaw arguments and their values (every combination is one configuration)
GRID = {
    "prefix_thrust_n": (250.0, 500.0),
    "coast_s": (3.0, 6.0),
    "taper_s": (5.0, 10.0),
    "slew_n_s": (125.0, 250.0),
}
MAX_EPISODES = 10_000


def configurations(grid: dict[str, tuple]) -> list[dict]:
    """Every combination of the grid's values, in a fixed order."""
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*grid.values())]


def score(law: FlightLaw, setting: str, base_seed: int, episodes: int) -> dict:
    """Success, mission success and mean propellant of ``law`` on ``episodes`` validation
    episodes of the preset ``setting`` (drawn from ``base_seed``)."""
    suite = load_suite(f"preset:{setting}", episodes, base_seed)
    env = MarsParachuteVectorEnv(num_envs=BATCH_WIDTH, randomization="nominal",
                                 **PRESET_ENV[setting])
    obs, _ = env.reset(seed=0)
    rows, _ = fly(law, env, obs, list(enumerate(suite.episodes)))
    env.close()
    loaded = [c.thrusters.propellant_kg for c in suite.episodes]
    mission.add_mission_figures(rows, powered_descent(suite.env.get("powered_descent")), loaded)
    return {"success": float(np.mean([r["success"] for r in rows])),
            "mission_success": float(np.mean([bool(r["mission_success"]) for r in rows])),
            "propellant_kg": float(np.mean([r["fuel_kg"] for r in rows]))}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m train.tune_law",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=200,
                        help=f"validation episodes per setting (1 to {MAX_EPISODES:,}). "
                             "Default: 200")
    args = parser.parse_args(argv)
    if not 1 <= args.episodes <= MAX_EPISODES:
        parser.error(f"--episodes must be a whole number from 1 to {MAX_EPISODES:,}, "
                     f"got {args.episodes}")
    grid = configurations(GRID)
    print(f"{len(grid)} configurations x {len(SETTINGS)} settings x {args.episodes} validation "
          f"episodes", flush=True)
    results = []
    for k, config in enumerate(grid):
        start = time.perf_counter()
        figures = {setting: score(FlightLaw(**config), setting, seed, args.episodes)
                   for setting, seed in SETTINGS}
        total = sum(f["success"] + f["mission_success"] for f in figures.values())
        results.append((total, k, config, figures))
        cells = "  ".join(f"{s}: success {f['success']:.3f} mission {f['mission_success']:.3f} "
                          f"propellant {f['propellant_kg']:.2f} kg" for s, f in figures.items())
        print(f"[{k}] {config}  {cells}  ({time.perf_counter() - start:.0f} s)", flush=True)
    best = max(results, key=lambda r: (r[0], -r[1]))
    print(f"best: [{best[1]}] {best[2]} (sum of success and mission success {best[0]:.3f})")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
