"""Per-policy statistics of the episode metrics and paired differences against a reference.

Every interval comes from ``scipy.stats``: the success rate's Wilson score interval
(``binomtest(k, n).proportion_ci(method="wilson")``) and bootstrap intervals of the mean paired
difference (``scipy.stats.bootstrap``, BCa, seeded).  Definitions:

* ``miss_pXX_m``: ``numpy.percentile`` (linear interpolation) of the miss distance;
* ``miss_cvar10_m``: conditional value at risk at 10 %: the mean of the worst ceil(0.1 n) miss
  distances (the expected miss in the worst decile);
* paired difference of a metric: ``policy - reference`` on the same episode, averaged over the
  episodes (negative miss difference: the policy lands closer than the reference);
* the benchmark bar (:func:`benchmark_bar`): what a learned agent must show against the PD on
  held-out seeds of the ``train`` preset.

Numerical failures and cut-off episodes: an episode whose ``numerical_failure`` flag is set, or
one the time limit cut off before the hand-over (``timed_out``), has no physical result (its miss
distance may be NaN, or measured kilometres up).  It counts as a failure in every success rate
(:func:`column` of ``success``), is left out of every miss, propellant, speed and attitude figure
(:func:`flown`) and of the paired differences of those metrics, and is counted on its own
(``numerical_failures``, ``timed_out``).  A statistic with no episode left is None.
"""

from __future__ import annotations

import math

import numpy as np

from agents.catalogue import comparators
from chute_env.envs.mars_parachute import BODY_NAMES
from eval.mission import has_handover
from eval.stats import cvar, mean_interval, percentile, statistic, wilson_interval

SUCCESS_RADIUS_M = 100.0  # the env's default success_radius_m (pinpoint landing)
# metric -> (episode column, unit) for the paired differences against the reference
PAIRED_METRICS = {
    "miss_distance_m": ("miss_distance_m", "m"),
    "success": ("success", "probability"),
    "fuel_kg": ("fuel_kg", "kg"),
    "payload_excursion_deg": ("peak_attitude_payload_deg", "deg"),
    "abs_lateral_speed_m_s": ("abs_lateral_speed_m_s", "m/s"),
}


def flown(rows: list[dict]) -> list[dict]:
    """The episodes with a physical result: they reached the hand-over, with no numerical
    failure and not cut off by the time limit (``eval.mission.has_handover``)."""
    return [r for r in rows if has_handover(r)]


def column(rows: list[dict], key: str) -> np.ndarray:
    """One metric of the rows as floats; ``success`` is 0 for a numerical failure."""
    if key == "success":
        return np.array([bool(r["success"]) and has_handover(r) for r in rows],
                        dtype=float)
    if key == "abs_lateral_speed_m_s":
        return np.abs(np.array([r["lateral_speed_m_s"] for r in rows], dtype=float))
    return np.array([r[key] for r in rows], dtype=float)


def summarize(rows: list[dict]) -> dict:
    """Statistics of one policy's episodes (see the module docstring)."""
    n = len(rows)
    if n == 0:
        raise ValueError("no episodes to summarize")
    ok = flown(rows)
    miss = column(ok, "miss_distance_m")
    fuel = column(ok, "fuel_kg")
    successes = int(column(rows, "success").sum())
    low, high = wilson_interval(successes, n)
    out = {
        "episodes": n,
        "successes": successes,
        "success_rate": successes / n,
        "success_ci95": [low, high],
        "miss_mean_m": statistic(np.mean, miss),
        "miss_p50_m": statistic(percentile(50), miss),
        "miss_p95_m": statistic(percentile(95), miss),
        "miss_max_m": statistic(np.max, miss),
        "miss_cvar10_m": statistic(cvar, miss),
        "fuel_p50_kg": statistic(percentile(50), fuel),
        "fuel_mean_kg": statistic(np.mean, fuel),
        "impulse_mean_n_s": statistic(np.mean, column(ok, "impulse_n_s")),
        "lateral_speed_abs_p50_m_s": statistic(percentile(50), column(ok, "abs_lateral_speed_m_s")),
        "saturated_time_mean_s": statistic(np.mean, column(ok, "saturated_time_s")),
        "numerical_failures": n - len(ok),
        "timed_out": int(sum(bool(r["timed_out"]) for r in rows)),
    }
    for body in BODY_NAMES:
        peak = column(ok, f"peak_attitude_{body}_deg")
        out[f"{body}_excursion_p50_deg"] = statistic(percentile(50), peak)
        out[f"{body}_excursion_p95_deg"] = statistic(percentile(95), peak)
        rms = column(ok, f"rms_attitude_{body}_deg")
        out[f"{body}_rms_p50_deg"] = statistic(percentile(50), rms)
    return out


def paired_differences(reference: list[dict], other: list[dict], seed: int = 0) -> dict:
    """``other - reference`` per episode, for each metric of :data:`PAIRED_METRICS`: the mean
    difference, its bootstrap 95 % interval, and how often ``other`` is lower / higher, over
    ``episodes`` pairs: every episode for ``success``, the episodes both policies flew without a
    numerical failure for the others (None everywhere when there is none)."""
    ref_index = [r["episode"] for r in reference]
    if ref_index != [r["episode"] for r in other]:
        raise ValueError("paired differences need the same episodes for both policies")
    both = [k for k, (a, b) in enumerate(zip(reference, other))
            if has_handover(a) and has_handover(b)]
    out = {}
    for k, (name, (key, unit)) in enumerate(PAIRED_METRICS.items()):
        pairs = range(len(other)) if key == "success" else both
        d = (column(other, key) - column(reference, key))[list(pairs)]
        entry = {"episodes": int(d.size), "unit": unit, "mean": None, "ci95": [None, None],
                 "median": None, "lower_fraction": None, "higher_fraction": None}
        if d.size:
            entry.update({"mean": float(d.mean()), "ci95": list(mean_interval(d, seed + k)),
                          "median": float(np.median(d)),
                          "lower_fraction": float(np.mean(d < 0)),
                          "higher_fraction": float(np.mean(d > 0))})
        out[name] = entry
    return out


# The benchmark bar for a learned agent against the reference (the PD), on the same episodes:
# success rates on the episodes with |wind| up to 15 and up to 8 m/s, median miss under half the
# reference's, median payload excursion no higher, and at most 10 % more propellant (mean) on
# the episodes the reference lands.
BAR_SUCCESS = ((15.0, 0.90), (8.0, 0.98))  # (largest |wind| [m/s], least success rate)
BAR_MISS_P50_RATIO = 0.5
BAR_FUEL_INCREASE = 0.10
BAR_VERDICT = {True: "met", False: "not met", None: "n/a"}  # all_met -> words


def bar_description(reference: str) -> str:
    """The bar in words, for the summary's definitions and the report."""
    (wide, wide_rate), (calm, calm_rate) = BAR_SUCCESS
    return (f"success of at least {100 * wide_rate:g} % on the episodes with winds up to "
            f"{wide:g} m/s and {100 * calm_rate:g} % on those with winds up to {calm:g} m/s, a "
            f"median miss under {BAR_MISS_P50_RATIO:g} times {reference}'s, a median payload "
            f"excursion no higher, and at most {100 * BAR_FUEL_INCREASE:g} % more propellant "
            f"(mean) on the episodes {reference} lands")


def benchmark_bar(reference: list[dict], other: list[dict], winds_m_s) -> dict:
    """Each criterion of the bar for ``other`` against ``reference`` (same episodes, in order;
    ``winds_m_s[episode]`` the episode's constant wind): its value, its target, and ``met``
    (None where no episode qualifies, e.g. no wind inside the band)."""
    if [r["episode"] for r in reference] != [r["episode"] for r in other]:
        raise ValueError("the benchmark bar needs the same episodes for both policies")
    wind = np.abs(np.asarray(winds_m_s, dtype=float)[[r["episode"] for r in other]])
    success = column(other, "success").astype(bool)
    out = {}
    for limit, least in BAR_SUCCESS:
        band = wind <= limit
        rate = float(success[band].mean()) if band.any() else None
        out[f"success_wind_le_{limit:g}_m_s"] = {
            "value": rate, "episodes": int(band.sum()), "target": f">= {least:g}",
            "met": None if rate is None else rate >= least}
    miss = [statistic(np.median, column(flown(rows), "miss_distance_m"))
            for rows in (other, reference)]
    ratio = None if None in miss else miss[0] / miss[1]
    out["miss_p50_ratio"] = {"value": ratio, "target": f"< {BAR_MISS_P50_RATIO:g}",
                             "met": None if ratio is None else bool(ratio < BAR_MISS_P50_RATIO)}
    key = "peak_attitude_payload_deg"
    peak = [statistic(np.median, column(flown(rows), key)) for rows in (other, reference)]
    excursion = None if None in peak else peak[0] - peak[1]
    out["payload_excursion_p50_increase_deg"] = {
        "value": excursion, "target": "<= 0", "met": None if excursion is None else excursion <= 0}
    # the episodes the reference lands and the policy flies to the hand-over
    landed = column(reference, "success").astype(bool) & np.array(
        [has_handover(r) for r in other])
    reference_fuel_kg = float(column(reference, "fuel_kg")[landed].mean()) if landed.any() else 0.0
    # undefined (None) where the reference burned nothing on those episodes (e.g. zero)
    increase = (float(column(other, "fuel_kg")[landed].mean() / reference_fuel_kg - 1.0)
                if reference_fuel_kg > 0.0 else None)
    out["fuel_increase_on_reference_landed"] = {
        "value": increase, "episodes": int(landed.sum()), "target": f"<= {BAR_FUEL_INCREASE:g}",
        "met": None if increase is None else increase <= BAR_FUEL_INCREASE}
    verdicts = [c["met"] for c in out.values()]
    out["all_met"] = all(verdicts) if None not in verdicts else None
    return out


# --- mission figures (eval.mission), the oracle, the classical yardstick -----------------------
def mission_summary(rows: list[dict]) -> dict:
    """Statistics of the mission figures of ``eval.mission`` (rows carrying them): mission
    success (an episode without a hand-over is a failure), touchdown miss (over the safe
    touchdowns, counted in ``touchdowns``), divert Delta-v (an infeasible divert at its penalty,
    counted in ``divert_infeasible``), system propellant and landed mass over the episodes that
    reached the hand-over."""
    n = len(rows)
    ok = flown(rows)
    successes = int(column(rows, "mission_success").sum())
    dv = column(ok, "divert_dv_m_s")
    landed = [r for r in ok if r["touchdown_miss_m"] is not None]
    touchdown = column(landed, "touchdown_miss_m")
    low, high = wilson_interval(successes, n)
    return {"mission_successes": successes, "mission_success_rate": successes / n,
            "mission_success_ci95": [low, high],
            "handovers": len(ok), "touchdowns": len(landed),
            "touchdown_miss_p50_m": statistic(percentile(50), touchdown),
            "touchdown_miss_p95_m": statistic(percentile(95), touchdown),
            "divert_dv_p50_m_s": statistic(percentile(50), dv),
            "divert_dv_p95_m_s": statistic(percentile(95), dv),
            "divert_infeasible": int(sum(not r["divert_feasible"] for r in ok)),
            "separation_unsafe": int(sum(not r["separation_safe"] for r in ok)),
            "total_propellant_mean_kg": statistic(np.mean, column(ok, "total_propellant_kg")),
            "total_propellant_p50_kg": statistic(percentile(50),
                                                 column(ok, "total_propellant_kg")),
            "landed_mass_mean_kg": statistic(np.mean, column(ok, "landed_mass_kg")),
            "lateral_speed_abs_p95_m_s": statistic(percentile(95),
                                                   column(ok, "abs_lateral_speed_m_s")),
            "handover_attitude_abs_p95_deg": statistic(percentile(95), np.abs(
                column(ok, "handover_attitude_payload_deg"))),
            "handover_rate_abs_p95_deg_s": statistic(percentile(95), np.abs(
                column(ok, "handover_rate_payload_deg_s")))}


def versus_unguided(unguided: list[dict], other: list[dict], seed: int = 0) -> dict:
    """``other`` against ``zero`` (the unguided descent and divert) on the same episodes: the
    paired mission-success difference (every episode) and landed-mass difference (the
    episodes both handed over), each with its bootstrap 95 % interval, and the verdict
    ``pays``: more missions (the interval above 0), or missions not fewer (the interval
    reaching 0) on more landed mass (its interval above 0)."""
    if [r["episode"] for r in unguided] != [r["episode"] for r in other]:
        raise ValueError("the comparison with zero needs the same episodes for both policies")
    d = column(other, "mission_success") - column(unguided, "mission_success")
    out = {"mission_success": {"mean": float(d.mean()), "ci95": list(mean_interval(d, seed))}}
    both = [k for k, (a, b) in enumerate(zip(unguided, other))
            if has_handover(a) and has_handover(b)]
    mass = (column([other[k] for k in both], "landed_mass_kg")
            - column([unguided[k] for k in both], "landed_mass_kg"))
    out["landed_mass_kg"] = {"episodes": len(both),
                             "mean": float(mass.mean()) if both else None,
                             "ci95": list(mean_interval(mass, seed + 1)) if both
                             else [None, None]}
    low, high = out["mission_success"]["ci95"]
    mass_low = out["landed_mass_kg"]["ci95"][0]
    out["pays"] = bool(low > 0.0 or (high >= 0.0 and mass_low is not None and mass_low > 0.0))
    return out


def reachable(record: dict) -> bool:
    """An episode the oracle lands within the success radius."""
    return record.get("oracle_miss_m") is not None and record["oracle_miss_m"] <= SUCCESS_RADIUS_M


def oracle_bound_kg(record: dict, miss_m: float) -> float | None:
    """The oracle's least propellant at the tightest stored radius that holds ``miss_m``:
    ``oracle_fuel_kg_floor`` within ``radius_floor_m``, else ``oracle_fuel_kg_100m`` within
    100 m, else None (the oracle_fuel_kg(m) curve is known only at those two radii)."""
    for key in ("floor", "100m"):
        bound = record.get(f"oracle_fuel_kg_{key}")
        if bound is not None and miss_m <= record[f"radius_{key}_m"]:
            return float(bound)
    return None


def oracle_summary(records: dict[int, dict]) -> dict:
    """The oracle's own row: on the episodes it was computed for, the fraction it lands within
    the success radius (the reachable episodes), its miss, and its least propellant within 100 m
    (mean over the reachable episodes)."""
    solved = [r for r in records.values() if r.get("oracle_miss_m") is not None]
    miss = np.array([r["oracle_miss_m"] for r in solved], dtype=float)
    fuel = np.array([r["oracle_fuel_kg_100m"] for r in solved
                     if reachable(r) and r.get("oracle_fuel_kg_100m") is not None], dtype=float)
    count = sum(reachable(r) for r in solved)
    return {"episodes": len(records), "solved": len(solved), "reachable": count,
            "reachable_rate": count / len(solved) if solved else None,
            "miss_p50_m": statistic(percentile(50), miss),
            "miss_p95_m": statistic(percentile(95), miss),
            "fuel_100m_mean_kg": statistic(np.mean, fuel)}


def bound_violations(records: dict[int, dict], rows: list[dict],
                     tolerance_m: float = 0.5, tolerance_kg: float = 1e-6) -> list[str]:
    """Where a policy's episodes (``eval`` rows: ``episode``, ``miss_distance_m``,
    ``fuel_kg``, ``numerical_failure``) beat the oracle's records: a miss smaller than
    ``oracle_miss_m`` by more than ``tolerance_m``, or a landing within a radius m on less
    propellant than ``oracle_fuel_kg(m)`` by more than ``tolerance_kg``, a rounding allowance:
    full thrust for the whole descent, flown by a policy and by the oracle, differs by ~1e-13 kg
    (the same history's propellant summed in another order).  Empty: the bound holds on every
    common episode."""
    found = []
    for row in rows:
        record = records.get(int(row["episode"]))
        if record is None or record.get("oracle_miss_m") is None or row["numerical_failure"]:
            continue
        miss, fuel = float(row["miss_distance_m"]), float(row["fuel_kg"])
        where = f"episode {row['episode']}"
        if miss < record["oracle_miss_m"] - tolerance_m:
            found.append(f"{where}: miss {miss:.3f} m < oracle {record['oracle_miss_m']:.3f} m")
        for key in ("100m", "floor"):
            bound = record.get(f"oracle_fuel_kg_{key}")
            if (bound is not None and miss <= record[f"radius_{key}_m"]
                    and fuel < bound - tolerance_kg):
                found.append(f"{where}: within {record[f'radius_{key}_m']:.3f} m on {fuel:.4f} "
                             f"kg < oracle {bound:.4f} kg")
    return found


def oracle_relative(rows: list[dict], records: dict[int, dict]) -> dict:
    """A policy against the oracle, on the episodes with an oracle record:

    * success on the reachable episodes (Wilson interval; a numerical failure is a failure);
    * miss regret, policy miss - oracle miss, median and p95 (flown episodes);
    * propellant over the oracle's: at 100 m, ``fuel_kg - oracle_fuel_kg_100m`` on the episodes
      the policy lands within 100 m (mean, median, and the ratio of the sums); at the policy's
      own miss, ``fuel_kg - oracle_bound_kg(miss)`` (:func:`oracle_bound_kg`).  Either excess is
      >= 0 when the bound holds;
    * the rows that beat the bound (:func:`bound_violations`): a policy beating the
      clairvoyant optimum is a bug in the optimum, so every evaluation checks it."""
    common = [r for r in rows if r["episode"] in records]
    on_reachable = [r for r in common if reachable(records[r["episode"]])]
    successes = int(column(on_reachable, "success").sum()) if on_reachable else 0
    ci = wilson_interval(successes, len(on_reachable)) if on_reachable else (None, None)
    solved = [r for r in flown(common) if records[r["episode"]].get("oracle_miss_m") is not None]
    regret = np.array([r["miss_distance_m"] - records[r["episode"]]["oracle_miss_m"]
                       for r in solved], dtype=float)
    landed = [r for r in solved if r["miss_distance_m"] <= SUCCESS_RADIUS_M
              and records[r["episode"]].get("oracle_fuel_kg_100m") is not None]
    fuel = column(landed, "fuel_kg") if landed else np.zeros(0)
    bound = np.array([records[r["episode"]]["oracle_fuel_kg_100m"] for r in landed], dtype=float)
    own = [(r["fuel_kg"], oracle_bound_kg(records[r["episode"]], r["miss_distance_m"]))
           for r in solved]
    own_excess = np.array([f - b for f, b in own if b is not None], dtype=float)
    return {"episodes": len(common), "reachable": len(on_reachable),
            "reachable_successes": successes,
            "reachable_success_rate": successes / len(on_reachable) if on_reachable else None,
            "reachable_success_ci95": list(ci),
            "miss_regret_p50_m": statistic(percentile(50), regret),
            "miss_regret_p95_m": statistic(percentile(95), regret),
            "fuel_over_oracle_100m_episodes": len(landed),
            "fuel_over_oracle_100m_mean_kg": statistic(np.mean, fuel - bound),
            "fuel_over_oracle_100m_p50_kg": statistic(percentile(50), fuel - bound),
            "fuel_ratio_oracle_100m": (float(fuel.sum() / bound.sum())
                                       if landed and bound.sum() > 0 else None),
            "fuel_over_oracle_own_miss_episodes": int(own_excess.size),
            "fuel_over_oracle_own_miss_mean_kg": statistic(np.mean, own_excess),
            "fuel_over_oracle_own_miss_p50_kg": statistic(percentile(50), own_excess),
            "bound_violations": bound_violations(records, common)}


# The classical laws a learned agent is measured against (agents.baselines, agents.guidance);
# the best of those flown without privileged information is the yardstick of the bar's second
# part: the highest success rate, ties broken by the lower mean total propellant.
CLASSICAL_LAWS = comparators()  # agents.catalogue: the non-privileged laws but zero
BAR_NONINFERIORITY = -0.01  # least lower bound of the paired success difference (1 point)


def best_classical(entries: dict[str, dict], on: str = "success") -> str | None:
    """The best non-privileged classical law among ``entries`` (summary entries with
    ``success_rate``, ``mission_success_rate``, ``total_propellant_mean_kg`` and
    ``privileged``); None when none flew.  ``on="success"``: the highest success rate within
    100 m at the hand-over (the benchmark bar's yardstick); ``on="mission"``: the highest
    mission success rate, then success.  Ties: the lower mean total propellant."""
    if on not in ("success", "mission"):
        raise ValueError(f"on must be 'success' or 'mission', got {on!r}")
    laws = [n for n in entries if n in CLASSICAL_LAWS and not entries[n]["privileged"]]
    if not laws:
        return None

    def key(name: str) -> tuple:
        e = entries[name]
        propellant = e["total_propellant_mean_kg"]
        rates = ((-e["mission_success_rate"],) if on == "mission" else ()) + (
            -e["success_rate"],)
        return *rates, math.inf if propellant is None else propellant

    return min(laws, key=key)


def classical_bar_description(best: str) -> str:
    return (f"success non-inferior to {best}'s, the best classical law flown without "
            f"privileged information (lower bound of the paired difference's 95 % interval "
            f">= {100 * BAR_NONINFERIORITY:g} point), with a lower mean total propellant and a "
            f"lower median payload excursion than {best}")


def classical_bar(best: list[dict], other: list[dict], seed: int = 0) -> dict:
    """The bar's second part for ``other`` against ``best`` (the best classical law's rows, the
    same episodes in order): each criterion's value, target and ``met``."""
    if [r["episode"] for r in best] != [r["episode"] for r in other]:
        raise ValueError("the classical bar needs the same episodes for both policies")
    d = column(other, "success") - column(best, "success")
    low, _ = mean_interval(d, seed)
    out = {"classical_success_noninferior": {
        "value": low, "mean": float(d.mean()), "target": f">= {BAR_NONINFERIORITY:g}",
        "met": bool(low >= BAR_NONINFERIORITY)}}
    both = [k for k, (a, b) in enumerate(zip(best, other))
            if has_handover(a) and has_handover(b)]
    if both:
        total = (column([other[k] for k in both], "total_propellant_kg")
                 - column([best[k] for k in both], "total_propellant_kg"))
        value = float(total.mean())
    else:
        value = None
    out["classical_total_propellant_lower"] = {
        "value": value, "episodes": len(both), "target": "< 0",
        "met": None if value is None else value < 0}
    key = "peak_attitude_payload_deg"
    peak = [statistic(np.median, column(flown(rows), key)) for rows in (other, best)]
    excursion = None if None in peak else peak[0] - peak[1]
    out["classical_payload_excursion_lower"] = {
        "value": excursion, "target": "< 0", "met": None if excursion is None else excursion < 0}
    verdicts = [c["met"] for c in out.values()]
    out["classical_met"] = all(verdicts) if None not in verdicts else None
    return out


def ranking(entries: dict[str, dict]) -> dict[str, str]:
    """Rank labels: the policies without privileged information 1, 2, ... by mission success
    rate (then higher mean landed mass), the privileged ones apart as P1, P2, ..."""
    def key(name: str) -> tuple:
        e = entries[name]
        mass = e["landed_mass_mean_kg"]
        return -e["mission_success_rate"], math.inf if mass is None else -mass

    out = {}
    for prefix, group in (("", False), ("P", True)):
        names = sorted((n for n in entries if bool(entries[n]["privileged"]) == group), key=key)
        out.update({n: f"{prefix}{k + 1}" for k, n in enumerate(names)})
    return out


def full_bar(reference: list[dict], other: list[dict], winds_m_s, best: list[dict] | None,
             yardstick: bool = False, seed: int = 0) -> dict:
    """The whole benchmark bar of ``other``: :func:`benchmark_bar`'s lines against the reference
    (their verdict ``reference_met``) and, when the best classical law's rows ``best`` are given,
    :func:`classical_bar`'s (``classical_met``; None for the yardstick itself).  ``all_met``:
    both parts met (None when a part is None)."""
    bar = benchmark_bar(reference, other, winds_m_s)
    bar["reference_met"] = bar.pop("all_met")
    parts = [bar["reference_met"]]
    if best is not None:
        if yardstick:
            bar["classical_met"] = None
        else:
            bar.update(classical_bar(best, other, seed))
        parts.append(bar["classical_met"])
    bar["all_met"] = all(parts) if None not in parts else None
    return bar
