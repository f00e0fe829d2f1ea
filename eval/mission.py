"""Mission figures of an evaluated episode: its hand-over state flown through ``chute_env.mission``.

Per episode row of ``eval.runner`` (:func:`mission_figures`, with the policy-level ``guided``
flag and the episode's loaded backshell propellant):

``touchdown_miss_m``
    where the lander touches down after the avoidance and the divert (0 for a feasible divert;
    the least-miss divert's distance otherwise; None: no safe touchdown or no hand-over).
``divert_dv_m_s``, ``divert_feasible``
    the least lateral Delta-v of the divert and whether it lies within the lander's authority
    and propellant budget (an infeasible one is charged the full-authority divert's Delta-v).
``separation_safe``
    the payload's attitude and swing rate at the hand-over within the separation limits.
``total_propellant_kg``
    the system propellant: the parachute phase's (``fuel_kg``) plus the lander's avoidance and
    divert (its vertical need is the same for every policy and left out).
``landed_mass_kg``
    the mass on the surface at a fixed entry mass (``chute_env.mission.landed_mass_kg``): a
    guided policy pays the backshell thrusters and the propellant loaded for them.
``mission_success``
    a safe separation, the lander's propellant within its budget and a touchdown within the
    pinpoint radius (a divert that falls short of the target may still end inside it).

An episode cut off by the time limit (``timed_out``) or ended by a numerical failure has no
hand-over: its figures are None and it is never a mission success.

A policy is *guided* when it thrusts in any of its flown episodes; ``zero`` (the unguided
descent) is the row to beat: a policy pays where it lands more missions than ``zero``, or the
same missions on more landed mass (:func:`pays`).
"""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np

from chute_env.hardware import ThrusterConditions
from chute_env.mission import (
    PoweredDescent,
    Touchdown,
    landed_mass_kg,
    powered_descent,
    touchdown,
)
from eval.suites import canonical_json

# The propellant an ideal thruster's tank is loaded with: Trovarelli & Mooij Sec. V, "a tank
# containing 8 kg of fuel is assumed" (the pulsed thrusters' episodes carry their own load)
IDEAL_TANK_KG = 8.0
# the separation-safety limits the report's sensitivity table varies (attitude deg, rate deg/s)
SEPARATION_SENSITIVITY = ((5.0, 5.0), (10.0, 10.0), (15.0, 15.0), (20.0, 20.0), (30.0, 30.0),
                          (180.0, 1e4))
NO_HANDOVER = {"touchdown_miss_m": None, "divert_dv_m_s": None, "divert_feasible": None,
               "separation_safe": None, "total_propellant_kg": None, "landed_mass_kg": None,
               "mission_success": False}


def descent_of(suite) -> PoweredDescent:
    """The lander's powered descent a suite's missions are scored with (its env's
    ``powered_descent``, else the defaults)."""
    return powered_descent(suite.env.get("powered_descent"))


def mission_model(descent: PoweredDescent | None = None) -> str:
    """The identity of a mission model (the default ``PoweredDescent`` when None): the sha256
    (16 hex digits) of its parameters, so that results scored under another one are seen as
    stale."""
    descent = PoweredDescent() if descent is None else descent
    return hashlib.sha256(canonical_json(descent.to_dict()).encode()).hexdigest()[:16]


def has_handover(row: dict) -> bool:
    """The episode reached the hand-over (no numerical failure, not cut off by the time limit)."""
    return not (row["numerical_failure"] or row["timed_out"])


def outcome_of(row: dict, descent: PoweredDescent) -> Touchdown | None:
    """The touchdown of an episode row's hand-over state; None without a hand-over."""
    if not has_handover(row):
        return None
    return touchdown(row["final_offset_m"], row["lateral_speed_m_s"],
                     row["handover_attitude_payload_deg"], row["handover_rate_payload_deg_s"],
                     descent)


def row_landed_mass_kg(row: dict, outcome: Touchdown, descent: PoweredDescent, guided: bool,
                       loaded_propellant_kg: float) -> float:
    """The landed mass of an episode (its tank at least what it burned)."""
    return landed_mass_kg(outcome.lander_propellant_kg, guided,
                          max(loaded_propellant_kg, row["fuel_kg"]), descent)


def mission_figures(row: dict, descent: PoweredDescent, guided: bool,
                    loaded_propellant_kg: float) -> dict:
    """The mission figures of one episode row (the module docstring)."""
    outcome = outcome_of(row, descent)
    if outcome is None:
        return dict(NO_HANDOVER)
    lateral_kg = outcome.lander_propellant_kg - descent.vertical_propellant_kg
    return {"touchdown_miss_m": outcome.touchdown_miss_m, "divert_dv_m_s": outcome.divert_dv_m_s,
            "divert_feasible": outcome.divert_feasible,
            "separation_safe": outcome.separation_safe,
            "total_propellant_kg": row["fuel_kg"] + lateral_kg,
            "landed_mass_kg": row_landed_mass_kg(row, outcome, descent, guided,
                                                 loaded_propellant_kg),
            "mission_success": outcome.mission_success}


def is_guided(rows: list[dict]) -> bool:
    """A policy needs the backshell thrusters when it burned propellant in any episode."""
    return any(r["fuel_kg"] > 0.0 for r in rows if not r["numerical_failure"])


def add_mission_figures(rows: list[dict], descent: PoweredDescent,
                        loaded_propellant_kg: list[float]) -> None:
    """Each row of one policy gains its mission figures (``loaded_propellant_kg[episode]``:
    the backshell tank's load of that episode)."""
    guided = is_guided(rows)
    for row in rows:
        row.update(mission_figures(row, descent, guided,
                                   loaded_propellant_kg[row["episode"]]))


def success_at(rows: list[dict], descent: PoweredDescent, **changes) -> float:
    """The mission success rate of the rows under ``descent`` with ``changes`` (fields of
    PoweredDescent): the sensitivity tables and the crossover re-score the flown hand-overs."""
    changed = replace(descent, **changes)
    outcomes = [outcome_of(r, changed) for r in rows]
    wins = [o is not None and o.mission_success for o in outcomes]
    return float(np.mean(wins)) if wins else 0.0


def separation_sensitivity(rows: list[dict], descent: PoweredDescent) -> list[dict]:
    """Mission success of the rows at each separation limit of SEPARATION_SENSITIVITY."""
    return [{"separation_attitude_deg": a, "separation_rate_deg_s": w,
             "mission_success_rate": success_at(rows, descent, separation_attitude_deg=a,
                                                separation_rate_deg_s=w)}
            for a, w in SEPARATION_SENSITIVITY]


def loaded_propellant_kg(spec, suite) -> list[float]:
    """Per episode, the propellant the policy's backshell tank is loaded with: the episode's
    own tank with the pulsed thrusters (a drawn one; the nominal, never-empty tank is taken as
    the paper's), the paper's 8 kg tank with the ideal thruster."""
    unlimited = ThrusterConditions().propellant_kg  # the nominal tank never runs out
    if spec.env_kwargs.get("thrusters") == "pulsed":
        return [IDEAL_TANK_KG if c.thrusters.propellant_kg == unlimited
                else c.thrusters.propellant_kg for c in suite.episodes]
    return [IDEAL_TANK_KG] * len(suite.episodes)
