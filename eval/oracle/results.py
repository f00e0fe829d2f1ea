"""The oracle's results files: ``eval/oracle_results/SUITE.json``, one per suite.

Per episode the metrics of :func:`eval.oracle.solver.solve_episode` (no thrust histories) and
each stage's solver status, under a key of the suite's sha256 and ``chute_env.__version__``
(:func:`oracle_metrics` returns a suite's stored metrics, or None when the key does not match);
the file also says how it was solved (:func:`method`) and what each figure means
(:data:`DEFINITIONS`).
"""



from __future__ import annotations

from pathlib import Path

import numpy as np

import chute_env
from eval.commandline import (
    UsageError,
    parse_json,
)
from eval.oracle.solver import (
    BLOCK_S,
    DECREASE_TOLERANCE,
    FD_STEP,
    MAX_ITERATIONS,
    POLISH_ROUNDS,
    RADIUS_MARGIN_M,
    TARGET_TOLERANCE_M,
)

PROG = "python -m eval.oracle"
RESULTS_DIR = Path(__file__).resolve().parent.parent / "oracle_results"
FORMAT = 1  # version of the results file's layout
DEFAULT_EPISODES = 300
FULL_SAMPLE = 50
FULL_SAMPLE_SEED = 13  # the sample of episodes of the full-dimensional check



# --- the results files -----------------------------------------------------------------------
def results_path(suite_name: str, folder: Path = RESULTS_DIR) -> Path:
    return Path(folder) / f"{suite_name}.json"


def _key(suite) -> dict:
    return {"suite": suite.name, "suite_version": suite.version, "suite_sha256": suite.sha256,
            "chute_env_version": chute_env.__version__, "format": FORMAT}


def read_results(path: Path) -> dict:
    """A results file of ours; ValueError saying what else it is."""
    if not path.is_file():  # a pipe would hang the read, a device never end it
        raise ValueError("not a regular file")
    try:
        data = parse_json(path.read_text())
    except (OSError, ValueError) as error:  # UnicodeDecodeError is a ValueError
        raise ValueError(str(error)) from None
    if not (isinstance(data, dict) and str(data.get("command", "")).startswith(PROG)
            and isinstance(data.get("key"), dict) and isinstance(data.get("episodes"), dict)):
        raise ValueError("its command, key or episodes are not those it writes")
    return data


def _read(path: Path) -> dict | None:
    """A results file of ours (None: no file); :class:`UsageError` for anything else."""
    if not path.exists():
        return None
    try:
        return read_results(path)
    except ValueError as error:
        raise UsageError(f"{path} is not a results file of {PROG} ({error}); it is left as "
                         "it is: move it or choose another --out") from None


def oracle_metrics(suite, folder: Path = RESULTS_DIR) -> dict[int, dict] | None:
    """The shipped oracle metrics of a suite (a :class:`eval.suites.Suite`): episode index ->
    the production record (``oracle_miss_m``, ``oracle_fuel_kg_100m``, ``oracle_fuel_kg_floor``,
    statuses ...), for the episodes computed; None when there is no results file of ours or its
    key (suite sha256, ``chute_env.__version__``, file format) does not match."""
    try:
        data = read_results(results_path(suite.name, folder))
    except ValueError:
        return None
    if data["key"] != _key(suite):
        return None
    return {int(i): record["production"] for i, record in data["episodes"].items()
            if _whole(record)}


def flown_records(suite, token: str | None = None) -> dict[int, dict] | None:
    """The oracle metrics of the suite's episodes: its own results, or those of the whole named
    suite or suite file it is the first episodes of (``token``: how ``--suite`` names it;
    default its name or file); None for an ad-hoc suite (no frozen identity) or no results."""
    from eval.suites import is_ad_hoc, load_suite

    if is_ad_hoc(suite):
        return None
    records = oracle_metrics(suite)
    token = token or (suite.name if suite.source == "named" else suite.source)
    if records is None and (suite.source == "named" or Path(suite.source).is_file()):
        whole = load_suite(token)
        if len(whole.episodes) > len(suite.episodes):
            records = oracle_metrics(whole)
    if records is None:
        return None
    return {i: r for i, r in records.items() if i < len(suite.episodes)}


def _whole(record, part: str = "production") -> bool:
    """Whether an episode's record holds a solve (``part``: its production one or its
    full-dimensional one) as :func:`solve_episode` writes it; anything else is solved again."""
    return (isinstance(record, dict) and isinstance(record.get(part), dict)
            and "oracle_miss_m" in record[part] and "status_miss" in record[part])


def full_sample(count: int, size: int = FULL_SAMPLE) -> list[int]:
    """The episodes of the full-dimensional check: a fixed random sample of the first
    :data:`DEFAULT_EPISODES` (all of them when fewer than ``size``)."""
    pool = min(count, DEFAULT_EPISODES)
    if pool <= size:
        return list(range(pool))
    rng = np.random.default_rng(FULL_SAMPLE_SEED)
    return sorted(int(i) for i in rng.choice(pool, size, replace=False))


def method(env: dict) -> dict:
    """How a suite flown with the env settings ``env`` was solved (stored in its file)."""
    flown = ("MarsParachute-v0 defaults (10 Hz control), randomization='nominal', reset with "
             "the episode's conditions" + (f", flown with the suite's settings {env}" if env
                                          else ""))
    out: dict[str, object] = {
           "solver": "sequential linear programming (HiGHS), trust region, chord steps, "
                     "second-order correction; multi-start",
           "production_block_s": BLOCK_S, "fd_step": FD_STEP,
           "radius_margin_m": RADIUS_MARGIN_M, "target_tolerance_m": TARGET_TOLERANCE_M,
           "decrease_tolerance": DECREASE_TOLERANCE, "max_iterations": MAX_ITERATIONS,
           "full_sample_seed": FULL_SAMPLE_SEED, "env": flown}
    if env:
        if env.get("thrusters") == "pulsed":
            out["fd_step"] = ("max(fd_step, the episode's minimum on-time / control period), "
                              "pointing into [-1, 1]")
            out["stage1_polish"] = (f"up to {POLISH_ROUNDS} rounds of one-block moves that "
                                    "cancel the offset on the block's sensitivity, flown side "
                                    "by side; the SLP's own end is also a start of stage 2")
    return out


DEFINITIONS = {
    "oracle_miss_m": "stage 1: least |payload y| at the hand-over altitude over open-loop "
                     "histories within +-T_max (each figure from the best history any stage "
                     "found: taken_from_other_stage lists those another stage gave)",
    "oracle_fuel_kg_100m": "stage 2: least propellant with miss <= 100 m (None: unreachable)",
    "oracle_fuel_kg_floor": "stage 2: least propellant with miss <= radius_floor_m = "
                            "max(stage 1's miss, 1 m)",
    "status_*": "optimal (the LP predicts no further decrease on a fresh sensitivity), "
                "iteration_limit, trust_region (no accepted step down to the smallest trust "
                "region), infeasible (no history found within the radius)",
    "full_dimensional": "the same solve with one free command per control step",
    "gap": "production - full_dimensional (> 0: the 1-s blocks lose that much)",
}


