"""eval.mission (the divert after the hand-over) and the mission and oracle figures of metrics."""

from __future__ import annotations

import csv
import json
import math
import re

import gymnasium as gym
import numpy as np
import pytest
from scipy.optimize import linprog

import chute_env  # noqa: F401  (registers MarsParachute-v0)
from chute_env import mission as lander
from chute_env.conditions import PRESETS, Conditions, Delivery, Randomization, draw_conditions
from chute_env.envs.mars_parachute import BODY_NAMES
from chute_env.mission import PoweredDescent, least_miss_m, powered_descent, touchdown
from eval import crossover, metrics, mission
from eval.cli import main

DESCENT = PoweredDescent()
A = DESCENT.lateral_acceleration_m_s2
T = DESCENT.divert_time_s


def divert_dv_m_s(y0, v0, t=T, a=A):
    return lander.divert_dv_m_s(y0, v0, t, a)


def minimum_time_s(y0, v0, a=A):
    return lander.minimum_time_s(y0, v0, a)


def divert_propellant_kg(dv):
    return DESCENT.propellant_kg(dv)


# --- the divert ---------------------------------------------------------------------------------
def test_parameters_from_their_sources():
    # InSight: 12 x 68 lbf, 41 s separation to touchdown, ~60 m/s; tilt-limited authority
    thrust_n = DESCENT.engine_count * DESCENT.engine_thrust_n
    assert thrust_n == pytest.approx(12 * 68 * 4.448, rel=2e-3)
    assert DESCENT.separation_to_touchdown_s == 41.0 and T == 36.0
    vertical = 3.7114 + 60.0 / 41.0
    assert A == pytest.approx(vertical * math.tan(math.radians(20.0)))
    assert A == pytest.approx(1.88, abs=0.01) and DESCENT.lander_mass_kg == 287.8
    # the engines' thrust would allow more: the tilt is the limit
    thrust = 12 * 302.0 / 287.8
    assert A < math.sqrt(thrust ** 2 - vertical ** 2)
    # vertical need: 60 m/s + g 41 s at 215 s Isp
    dv = 60.0 + 3.7114 * 41.0
    assert DESCENT.vertical_propellant_kg == pytest.approx(
        287.8 * (1 - math.exp(-dv / (215.0 * 9.80665))))
    assert 25.0 < DESCENT.vertical_propellant_kg < DESCENT.propellant_budget_kg
    assert PoweredDescent(divert_acceleration_m_s2=2.5).lateral_acceleration_m_s2 == 2.5
    # the backshell system of Trovarelli & Mooij: 20 kg with 8 kg of propellant
    assert lander.BACKSHELL_HARDWARE_KG + mission.IDEAL_TANK_KG == 20.0


@pytest.mark.parametrize("changes, field", [
    ({"lander_mass_kg": 0.0}, "lander_mass_kg"),
    ({"engine_count": 2.5}, "engine_count"),
    ({"engine_count": True}, "engine_count"),
    ({"engine_isp_s": float("nan")}, "engine_isp_s"),
    ({"max_tilt_deg": 95.0}, "max_tilt_deg"),
    ({"divert_acceleration_m_s2": -1.0}, "divert_acceleration_m_s2"),
    ({"pinpoint_radius_m": "100"}, "pinpoint_radius_m"),
    ({"avoidance_time_s": 41.0}, "avoidance_time_s"),
    ({"propellant_budget_kg": 10.0}, "propellant_budget_kg"),
    ({"engine_count": float("inf")}, "engine_count"),
    ({"engine_count": float("nan")}, "engine_count"),
    ({"lander_mass_kg": 10 ** 400}, "lander_mass_kg"),
    ({"lander_mass_kg": 30.0}, "lander_mass_kg must exceed"),
    ({"backshell_hardware_kg": 9000.0}, "lander_mass_kg must exceed"),
    ({"engine_thrust_n": 5.0}, "engine_thrust_n: 12 x 5 N .* cannot hold Mars gravity"),
])
def test_powered_descent_refuses_bad_values(changes, field):
    with pytest.raises(ValueError, match=f"powered_descent.{field}"):
        PoweredDescent(**changes)


def test_powered_descent_takes_numpy_numbers():
    d = PoweredDescent(engine_count=np.int64(12), max_tilt_deg=np.float32(20.0))
    assert d.engine_count == 12 and type(d.engine_count) is int and d.max_tilt_deg == 20.0


def test_powered_descent_from_a_dict():
    assert powered_descent(None) == DESCENT
    assert powered_descent({"max_tilt_deg": 10.0}).max_tilt_deg == 10.0
    with pytest.raises(ValueError, match=r"unknown powered_descent key\(s\) \['tilt'\]"):
        powered_descent({"tilt": 10.0})
    with pytest.raises(ValueError, match="powered_descent must be"):
        powered_descent(3.0)
    json.dumps(DESCENT.to_dict(), allow_nan=False)


def test_least_miss_is_zero_exactly_where_the_divert_is_feasible():
    rng = np.random.default_rng(7)
    for _ in range(400):
        y0, v0 = rng.normal() * 800.0, rng.normal() * 20.0
        a, t = rng.choice([0.5, 1.0, A, 4.0]), rng.choice([10.0, T])
        miss = least_miss_m(y0, v0, t, a)
        feasible = lander.divert_dv_m_s(y0, v0, t, a)[1]
        if abs(v0) > a * t:
            assert miss is None
        else:
            assert (miss == 0.0) == feasible or miss == pytest.approx(0.0, abs=1e-6)
    # from rest, the reach is a T^2 / 4 either way
    assert least_miss_m(1000.0, 0.0, 20.0, 1.0) == pytest.approx(1000.0 - 100.0)
    assert least_miss_m(-1000.0, 0.0, 20.0, 1.0) == pytest.approx(1000.0 - 100.0)
    assert least_miss_m(0.0, 30.0, 20.0, 1.0) is None  # 30 m/s cannot be nulled in 20 s


def test_touchdown_outcome():
    # the avoidance coasts 5 s at the hand-over speed before the divert starts
    got = touchdown(100.0, 2.0, 3.0, 3.0, DESCENT)
    dv, feasible = divert_dv_m_s(110.0, 2.0)
    assert got.divert_dv_m_s == dv and feasible and got.divert_feasible
    assert got.touchdown_miss_m == 0.0 and got.mission_success and got.separation_safe
    assert got.lander_propellant_kg == pytest.approx(
        DESCENT.propellant_kg(DESCENT.vertical_dv_m_s + 10.0 + dv))
    # out of reach: the least-miss divert, a mission where it still ends within 100 m
    reach = A * T * T / 4
    near = touchdown(reach + 50.0, 0.0, 0.0, 0.0, DESCENT)
    assert not near.divert_feasible and near.touchdown_miss_m == pytest.approx(50.0)
    assert near.mission_success and near.divert_dv_m_s == pytest.approx(A * T)
    far = touchdown(reach + 150.0, 0.0, 0.0, 0.0, DESCENT)
    assert far.touchdown_miss_m == pytest.approx(150.0) and not far.mission_success
    # separation limits
    assert not touchdown(0.0, 0.0, 15.5, 0.0, DESCENT).mission_success
    assert not touchdown(0.0, 0.0, 0.0, -15.5, DESCENT).mission_success
    assert touchdown(0.0, 0.0, -15.0, 15.0, DESCENT).mission_success
    # a propellant budget that only holds the vertical need: no divert at all fits
    tight = PoweredDescent(propellant_budget_kg=DESCENT.vertical_propellant_kg + 0.1)
    assert not touchdown(100.0, 2.0, 0.0, 0.0, tight).mission_success


def test_landed_mass():
    t = touchdown(0.0, 0.0, 0.0, 0.0, DESCENT)
    unguided = lander.landed_mass_kg(t.lander_propellant_kg, False, 8.0, DESCENT)
    guided = lander.landed_mass_kg(t.lander_propellant_kg, True, 8.0, DESCENT)
    assert unguided == pytest.approx(287.8 - t.lander_propellant_kg)
    assert unguided - guided == pytest.approx(12.0 + 8.0)


def test_zero_state_needs_nothing():
    assert divert_dv_m_s(0.0, 0.0) == (0.0, True)
    assert minimum_time_s(0.0, 0.0) == 0.0


def test_pure_position_by_hand():
    # v0 = 0: burn -a for tau, coast, +a for tau; y0 = a tau (T - tau), so
    # tau = (T - sqrt(T^2 - 4 y0 / a)) / 2 and dv = 2 a tau (-> 2 y0 / T for a large a)
    y0, t, a = 100.0, 40.0, 1.0
    tau = 0.5 * (t - math.sqrt(t * t - 4.0 * y0 / a))
    for sign in (1.0, -1.0):
        dv, feasible = divert_dv_m_s(sign * y0, 0.0, t, a)
        assert feasible and dv == pytest.approx(2.0 * a * tau, rel=1e-12)
    assert divert_dv_m_s(100.0, 0.0, 40.0, 1e6)[0] == pytest.approx(2 * 100.0 / 40.0, rel=1e-5)
    # the reach of a bang-bang in T is a T^2 / 4: just inside is feasible, just outside is not
    assert divert_dv_m_s(0.999 * a * t * t / 4, 0.0, t, a)[1]
    assert not divert_dv_m_s(1.001 * a * t * t / 4, 0.0, t, a)[1]


def test_pure_velocity_by_hand():
    # y0 = 0, v0 = 4 m/s, a = 1 m/s^2: brake -a for tau1 = 4 + tau2, coast, +a for tau2 to come
    # back the 8 m the braking overshot: y(T) = 0 gives tau2^2 - 36 tau2 + 8 = 0
    dv, feasible = divert_dv_m_s(0.0, 4.0, 40.0, 1.0)
    tau2 = 18.0 - math.sqrt(316.0)
    assert feasible and dv == pytest.approx(4.0 + 2.0 * tau2, rel=1e-12)
    assert divert_dv_m_s(0.0, 4.0, 40.0, 1e6)[0] == pytest.approx(4.0, rel=1e-5)  # impulsive
    # moving toward the target from 80 m at 4 m/s: braking once, when it arrives, is enough
    assert divert_dv_m_s(-80.0, 4.0, 40.0, 1.0)[0] == pytest.approx(4.0, rel=1e-12)
    # moving away: impulsive bound max(|v0|, |v0 + 2 y0 / T|) = 4 + 2 * 80 / 40 = 8 m/s
    dv, _ = divert_dv_m_s(80.0, 4.0, 40.0, 1e4)
    assert dv == pytest.approx(8.0, rel=1e-3) and dv > 8.0


def test_infeasible_gets_the_full_authority_penalty():
    # 1 m/s^2, 10 s: from rest, 100 m takes 2 sqrt(100 / 1) = 20 s > 10 s
    dv, feasible = divert_dv_m_s(100.0, 0.0, 10.0, 1.0)
    assert not feasible and dv == pytest.approx(1.0 * 10.0)
    assert minimum_time_s(100.0, 0.0, 1.0) == pytest.approx(20.0)
    # moving away at 10 m/s from 0 m: brake 10 s (50 m out), then 2 sqrt(50) s back
    assert minimum_time_s(0.0, 10.0, 1.0) == pytest.approx(10.0 + 2.0 * math.sqrt(50.0))
    # the penalty meets the feasible value on the isochrone
    edge = 1.0 * 10.0 ** 2 / 4
    assert divert_dv_m_s(edge * (1 - 1e-9), 0.0, 10.0, 1.0)[0] == pytest.approx(
        divert_dv_m_s(edge * (1 + 1e-9), 0.0, 10.0, 1.0)[0], rel=1e-4)


def _lp_divert(y0: float, v0: float, t: float, a: float, n: int = 600) -> float | None:
    """The same problem discretised: n zero-order-hold commands in [-a, a], least sum |u| dt."""
    dt = t / n
    w = dt * (t - (np.arange(n) + 0.5) * dt)  # each command's effect on y(T)
    a_eq = np.vstack([np.r_[np.full(n, dt), -np.full(n, dt)], np.r_[w, -w]])
    result = linprog(np.full(2 * n, dt), A_eq=a_eq, b_eq=[-v0, -y0 - v0 * t],
                     bounds=[(0.0, a)] * (2 * n), method="highs")
    return result.fun if result.status == 0 else None


def test_closed_form_matches_a_discretised_lp():
    rng = np.random.default_rng(4)
    for _ in range(40):
        a, t = rng.choice([0.3, 1.0, A]), rng.choice([10.0, T])
        y0, v0 = rng.normal() * rng.choice([10.0, 300.0]), rng.normal() * rng.choice([1.0, 8.0])
        dv, feasible = divert_dv_m_s(y0, v0, t, a)
        reference = _lp_divert(y0, v0, t, a)
        assert feasible == (reference is not None), (y0, v0, t, a)
        if feasible:
            assert dv == pytest.approx(reference, rel=2e-3, abs=1e-6), (y0, v0, t, a)


def _figures(row, guided=True, loaded=8.0):
    return mission.mission_figures(row, DESCENT, guided, loaded)


def test_divert_propellant_and_total():
    row = _row(offset=100.0, speed=0.0, fuel=2.0)
    got = _figures(row)
    dv, _ = divert_dv_m_s(100.0, 0.0)
    assert got["divert_dv_m_s"] == dv and got["divert_feasible"]
    lateral = DESCENT.propellant_kg(DESCENT.vertical_dv_m_s + 10.0 + dv) \
        - DESCENT.vertical_propellant_kg
    assert got["total_propellant_kg"] == pytest.approx(2.0 + lateral)
    lander_kg = DESCENT.propellant_kg(DESCENT.vertical_dv_m_s + 10.0 + dv)
    assert got["landed_mass_kg"] == pytest.approx(287.8 - lander_kg - 12.0 - 8.0)
    assert _figures(row, loaded=1.0)["landed_mass_kg"] == pytest.approx(
        287.8 - lander_kg - 12.0 - 2.0)  # the tank held at least what was burned
    assert _figures(row, guided=False)["landed_mass_kg"] == pytest.approx(287.8 - lander_kg)


def _row(offset=10.0, speed=0.5, fuel=1.0, attitude=2.0, rate=1.0, episode=0, failed=False):
    row = {"episode": episode, "final_offset_m": offset, "miss_distance_m": abs(offset),
           "lateral_speed_m_s": speed, "fuel_kg": fuel, "impulse_n_s": 2200.0 * fuel,
           "handover_attitude_payload_deg": attitude, "handover_rate_payload_deg_s": rate,
           "success": abs(offset) <= 100.0, "numerical_failure": failed, "timed_out": False,
           "saturated_time_s": 0.0}
    for body in BODY_NAMES:
        row[f"peak_attitude_{body}_deg"] = 20.0
        row[f"rms_attitude_{body}_deg"] = 2.0
    return row


@pytest.mark.parametrize("change, success", [
    ({}, True),
    ({"offset": 101.0}, True),  # the hand-over miss is the divert's to fix
    ({"offset": 900.0}, False),  # beyond the divert's reach and the radius
    ({"speed": -20.0}, True),  # the lateral speed is priced by the divert, not a limit
    ({"attitude": -15.5}, False),  # payload attitude beyond the separation limit
    ({"rate": 16.0}, False),  # payload swing rate beyond it
    ({"attitude": -15.0, "rate": -15.0}, True),  # on the limits
])
def test_mission_success_rule(change, success):
    assert _figures(_row(**change))["mission_success"] is success


@pytest.mark.parametrize("flags", [{"failed": True}, {"timed_out": True}])
def test_no_handover_has_no_mission_figures(flags):
    row = _row(offset=math.nan if flags.get("failed") else 10.0, failed=flags.get("failed", False))
    row["timed_out"] = flags.get("timed_out", False)
    got = _figures(row)
    assert got == mission.NO_HANDOVER and got["mission_success"] is False
    json.dumps(got, allow_nan=False)


def test_versus_unguided_by_hand():
    n = 100
    zero = _rows([10.0] * 50 + [900.0] * 50)
    for row in zero:
        row.update(_figures(row, guided=False))
    guided = _rows([10.0] * n)
    pays = metrics.versus_unguided(zero, guided, seed=1)
    assert pays["mission_success"]["mean"] == pytest.approx(0.5) and pays["pays"]
    assert pays["landed_mass_kg"]["mean"] < 0  # the hardware and the tank
    same = _rows([10.0] * 50 + [900.0] * 50)
    assert not metrics.versus_unguided(zero, same, seed=1)["pays"]  # same missions, less mass
    with pytest.raises(ValueError, match="same episodes"):
        metrics.versus_unguided(zero, guided[:3])


# --- mission and oracle statistics --------------------------------------------------------------
def _rows(offsets, fuel=None, **fields):
    rows = []
    for i, offset in enumerate(offsets):
        row = _row(offset=offset, fuel=1.0 if fuel is None else fuel[i], episode=i)
        row.update({k: v[i] for k, v in fields.items()})
        row.update(_figures(row))
        rows.append(row)
    return rows


def test_mission_summary_by_hand():
    rows = _rows([10.0, -50.0, 900.0, 20.0],
                 handover_attitude_payload_deg=[0.0, 1.0, 0.0, 16.0])
    s = metrics.mission_summary(rows)
    assert s["mission_successes"] == 2 and s["mission_success_rate"] == 0.5  # 900 m; 16 deg
    dv = [divert_dv_m_s(r["final_offset_m"] + 5 * r["lateral_speed_m_s"],
                        r["lateral_speed_m_s"])[0] for r in rows]
    assert s["divert_dv_p50_m_s"] == pytest.approx(np.median(dv))
    assert s["divert_infeasible"] == 1 and s["separation_unsafe"] == 1
    assert s["touchdowns"] == 4 and s["handovers"] == 4
    assert s["touchdown_miss_p50_m"] == 0.0
    assert s["landed_mass_mean_kg"] == pytest.approx(np.mean([r["landed_mass_kg"] for r in rows]))
    json.dumps(s, allow_nan=False)


def _record(miss, fuel_100m, fuel_floor, floor_m=None):
    return {"oracle_miss_m": miss, "oracle_fuel_kg_100m": fuel_100m, "radius_100m_m": 100.0,
            "oracle_fuel_kg_floor": fuel_floor, "radius_floor_m": floor_m or max(miss, 1.0)}


def test_oracle_relative_on_hand_made_rows():
    records = {0: _record(0.5, 0.2, 0.9), 1: _record(2.0, 0.0, 1.5),
               2: _record(300.0, None, 4.0)}  # episode 2 is unreachable; 3 has no record
    rows = _rows([0.8, 60.0, 320.0, 5.0], fuel=[1.0, 0.5, 5.0, 1.0])
    r = metrics.oracle_relative(rows, records)
    assert r["episodes"] == 3 and r["reachable"] == 2 and r["reachable_success_rate"] == 1.0
    # regret: 0.3, 58, 20 m
    assert r["miss_regret_p50_m"] == pytest.approx(20.0)
    assert r["miss_regret_p95_m"] == pytest.approx(20.0 + 0.9 * 38.0)
    # at 100 m: episodes 0 and 1 (excess 0.8 and 0.5), ratio 1.5 / 0.2
    assert r["fuel_over_oracle_100m_episodes"] == 2
    assert r["fuel_over_oracle_100m_mean_kg"] == pytest.approx(0.65)
    assert r["fuel_ratio_oracle_100m"] == pytest.approx(7.5)
    # own miss: episode 0 within the floor (1 m): 1.0 - 0.9; episode 1 within 100 m: 0.5 - 0.0;
    # episode 2 beyond every stored radius
    assert r["fuel_over_oracle_own_miss_episodes"] == 2
    assert r["fuel_over_oracle_own_miss_mean_kg"] == pytest.approx(0.3)
    assert metrics.oracle_bound_kg(records[0], 0.8) == 0.9
    assert r["bound_violations"] == []
    beaten = metrics.oracle_relative(_rows([0.8], fuel=[0.85]), records)  # 0.85 < 0.9 kg
    assert beaten["bound_violations"] == ["episode 0: within 1.000 m on 0.8500 kg < oracle "
                                          "0.9000 kg"]
    # the same propellant up to rounding (ood episode 189: SAC at full thrust, 1.2e-13 kg under
    # the oracle's full-thrust history) is no violation; a milligram and a half under is one
    for under_kg, listed in ((1.2e-13, False), (9e-7, False), (1.5e-6, True)):
        rows = _rows([0.8], fuel=[0.9 - under_kg])
        assert bool(metrics.oracle_relative(rows, records)["bound_violations"]) is listed
    assert metrics.oracle_bound_kg(records[2], 320.0) is None
    o = metrics.oracle_summary(records)
    assert o["reachable"] == 2 and o["reachable_rate"] == pytest.approx(2 / 3)
    assert o["miss_p50_m"] == 2.0 and o["fuel_100m_mean_kg"] == pytest.approx(0.1)
    json.dumps([r, o], allow_nan=False)


def _entry(success, propellant, privileged=(), mission_rate=None):
    return {"success_rate": success, "total_propellant_mean_kg": propellant,
            "landed_mass_mean_kg": 250.0 - propellant, "privileged": list(privileged),
            "mission_success_rate": success if mission_rate is None else mission_rate}


def test_best_classical_and_privileged_ranking():
    entries = {"pd": _entry(0.6, 5.0), "pid": _entry(0.95, 8.0), "zem": _entry(0.95, 6.0),
               "mpc_wind": _entry(0.99, 4.0, ["wind observation"]),
               "ff_pid": _entry(0.97, 7.0, ["wind observation"]), "ppo": _entry(0.96, 9.0)}
    assert metrics.best_classical(entries) == "zem"  # tie on success: less propellant
    assert metrics.best_classical({"ppo": _entry(0.9, 1.0)}) is None
    # on the mission: the most missions (pd, privileged laws and agents aside), then success
    missions = {**entries, "pd": _entry(0.6, 5.0, mission_rate=0.97),
                "pid": _entry(0.95, 8.0, mission_rate=0.97)}
    assert metrics.best_classical(missions, on="mission") == "pid"
    assert metrics.best_classical(entries, on="mission") == "zem"
    with pytest.raises(ValueError, match="on must be"):
        metrics.best_classical(entries, on="miss")
    ranks = metrics.ranking(entries)
    assert ranks == {"ppo": "1", "zem": "2", "pid": "3", "pd": "4", "mpc_wind": "P1",
                     "ff_pid": "P2"}


def test_classical_bar_on_hand_made_rows():
    n = 200
    best = _rows([10.0] * n, fuel=[2.0] * n)
    frugal = _rows([10.0] * n, fuel=[1.0] * n)  # the same landings on half the propellant
    for row in frugal:
        row["peak_attitude_payload_deg"] = 15.0
    bar = metrics.classical_bar(best, frugal, seed=1)
    assert bar["classical_success_noninferior"] == {"value": 0.0, "mean": 0.0,
                                                    "target": ">= -0.01", "met": True}
    assert bar["classical_total_propellant_lower"]["value"] == pytest.approx(-1.0)
    assert bar["classical_payload_excursion_lower"] == {"value": -5.0, "target": "< 0",
                                                        "met": True}
    assert bar["classical_met"] is True
    # 3 landings lost of 200: the mean is -1.5 points, its interval's lower bound below -1
    worse = _rows([200.0] * 3 + [10.0] * (n - 3), fuel=[1.0] * n)
    lost = metrics.classical_bar(best, worse)["classical_success_noninferior"]
    assert lost["mean"] == pytest.approx(-0.015) and lost["value"] < -0.01 and not lost["met"]
    assert metrics.classical_bar(best, best)["classical_met"] is False  # not lower than itself
    full = metrics.full_bar(best, frugal, [0.0] * n, best)
    assert full["all_met"] is (full["reference_met"] and full["classical_met"])
    assert metrics.full_bar(best, best, [0.0] * n, best, yardstick=True)["all_met"] is None
    assert "classical_met" not in metrics.full_bar(best, frugal, [0.0] * n, None)
    with pytest.raises(ValueError, match="same episodes"):
        metrics.classical_bar(best, frugal[:3])


# --- end to end ---------------------------------------------------------------------------------
def _tables(md: str) -> list[str]:
    tables = re.findall(r"(?:^\|.*\|\n)+", md, flags=re.MULTILINE)
    for table in tables:
        widths = {len(re.split(r"(?<!\\)\|", line)) for line in table.splitlines()}
        assert len(widths) == 1, table
    return tables


def test_end_to_end_mission_columns_and_oracle_row(monkeypatch, tmp_path):
    import eval.oracle.results

    records = {i: _record(0.5 + i, 0.1 * i, 0.5) for i in range(2)}  # 3 of the 4 flown,
    records[2] = _record(1e6, None, 1e3)  # episode 2's a broken solve: every policy beats it
    monkeypatch.setattr(eval.oracle.results, "oracle_metrics", lambda suite: records)
    out = tmp_path / "report"
    summary = main(["--policies", "pd,zem,mpc_wind", "--suite", "paper", "--episodes", "4",
                    "--workers", "1", "--trajectories", "0", "--out", str(out),
                    "--no-progress"])
    policies = summary["policies"]
    assert policies["mpc_wind"]["privileged"] == ["wind observation"]
    assert policies["mpc_wind"]["rank"] == "P1" and {policies[n]["rank"] for n in
                                                     ("pd", "zem", "zero")} == {"1", "2", "3"}
    # the paper's cases are within the divert's reach: zero lands them all on the most mass
    assert policies["zero"]["rank"] == "1" and not policies["pd"]["versus_unguided"]["pays"]
    assert summary["best_classical"] in ("pd", "zem")
    assert summary["oracle"]["available"] and summary["oracle"]["episodes"] == [0, 1, 2]
    assert summary["powered_descent"] == DESCENT.to_dict()
    assert "zero" in policies and "versus_unguided" in policies["pd"]
    assert "versus_unguided" not in policies["zero"] and not policies["zero"]["guided"]
    for name, entry in policies.items():
        assert entry["oracle_relative"]["episodes"] == 3
        assert any(v.startswith("episode 2: miss ") for v in
                   entry["oracle_relative"]["bound_violations"])
        assert 0.0 <= entry["mission_success_rate"] <= 1.0
        assert entry["total_propellant_mean_kg"] > entry["fuel_mean_kg"]
        if name not in ("pd", "zero"):
            bar = entry["benchmark_bar"]
            assert {"reference_met", "all_met"} <= set(bar)
            assert ("classical_met" in bar) and (
                bar["classical_met"] is None) == (name == summary["best_classical"])
    with open(out / "episodes.csv") as handle:
        rows = list(csv.DictReader(handle))
    for key in ("divert_dv_m_s", "total_propellant_kg", "mission_success", "landed_mass_kg",
                "touchdown_miss_m", "separation_safe",
                "handover_attitude_payload_deg", "handover_rate_payload_deg_s"):
        assert all(r[key] != "" for r in rows), key
    md = (out / "report.md").read_text()
    for fragment in ("## Mission figures", "### Against the oracle", "mpc_wind (privileged)",
                     "oracle (clairvoyant bound on the hand-over miss, privileged)",
                     "divert Δv p50 / p95", "system propellant mean [kg]", "(the row to beat)",
                     "landed mass mean [kg]", "### Separation limits: sensitivity",
                     "success on reachable", "miss regret",
                     "vs best classical", "Oracle results for 3 of the 4 episodes", "not a CEP",
                     "bound violations", "**The oracle is not a bound on "):
        assert fragment in md, fragment
    assert "CEP" not in md.replace("not a CEP", "")
    # privileged policies are labelled in every table that lists them
    for table in _tables(md):
        assert "| mpc_wind |" not in table
    json.loads((out / "summary.json").read_text())


def test_end_to_end_without_oracle_results(monkeypatch, tmp_path):
    import eval.oracle.results

    monkeypatch.setattr(eval.oracle.results, "oracle_metrics", lambda suite: None)
    out = tmp_path / "report"
    summary = main(["--policies", "pd,pid", "--suite", "paper", "--episodes", "2",
                    "--workers", "1", "--trajectories", "0", "--out", str(out),
                    "--no-progress"])
    assert not summary["oracle"]["available"]
    assert "oracle_relative" not in summary["policies"]["pd"]
    md = (out / "report.md").read_text()
    assert "No oracle results exist for this suite (paper" in md
    assert "`python -m eval.oracle --suite paper --shipped`" in md
    assert "### Against the oracle" not in md
    _tables(md)


# --- the env's mission reward -------------------------------------------------------------------
def _fly(reward, thrust=0.3, seed=3, **settings):
    env = gym.make("MarsParachute-v0", reward=reward, **settings)
    env.reset(seed=seed)
    rewards = []
    while True:
        _, r, terminated, truncated, info = env.step(np.array([thrust]))
        rewards.append(r)
        if terminated or truncated:
            return env, np.array(rewards), info, terminated


def test_mission_reward_prices_propellant_and_the_touchdown():
    env, rewards, info, terminated = _fly("mission")
    core = env.unwrapped.core
    outcome = core.touchdown(0)
    assert terminated and outcome is not None
    # every step but the last: minus the propellant burned in it per 10 kg
    steps = rewards[:-1]
    assert np.all(steps <= 0.0) and steps.sum() > -info["fuel_kg"] / 10.0 - 1e-9
    terminal = lander.mission_reward(outcome, DESCENT)
    last_fuel = info["fuel_kg"] + steps.sum() * 10.0  # the last step's propellant
    assert rewards[-1] == pytest.approx(terminal - last_fuel / 10.0, abs=1e-9)
    # the same episode on the paper's reward is bit for bit the same flight
    _, paper, paper_info, _ = _fly("paper")
    assert paper_info["miss_distance_m"] == info["miss_distance_m"] and paper.size == rewards.size
    # a mission success scores its bonus: the nominal episode, hanging straight down
    env, rewards, info, _ = _fly("mission", thrust=0.0, randomization="nominal")
    assert env.unwrapped.core.touchdown(0).mission_success
    assert rewards[-1] == pytest.approx(lander.mission_reward(env.unwrapped.core.touchdown(0),
                                                              DESCENT))
    assert rewards[-1] > lander.MISSION_SUCCESS_REWARD - 1.0


def test_mission_reward_truncation_is_never_a_mission():
    env, rewards, info, terminated = _fly("mission", time_limit_s=5.0)
    assert not terminated and env.unwrapped.core.touchdown(0) is None
    assert rewards[-1] == pytest.approx(lander.MISSION_LOST_REWARD
                                        - (info["fuel_kg"] + 10.0 * rewards[:-1].sum()) / 10.0)


@pytest.mark.parametrize("settings, match", [
    ({"reward": "touchdown"}, "reward must be one of"),
    ({"powered_descent": {"max_tilt_deg": -1.0}}, "powered_descent.max_tilt_deg"),
    ({"powered_descent": {"nope": 1}}, "unknown powered_descent key"),
])
def test_env_refuses_bad_mission_settings(settings, match):
    with pytest.raises(ValueError, match=match):
        gym.make("MarsParachute-v0", **settings)


# --- the delivery generator ---------------------------------------------------------------------
def test_delivery_draws_a_consistent_offset_and_prior():
    r = PRESETS["flight-delivery"]
    rng = np.random.default_rng(0)
    drawn = [draw_conditions(rng, r) for _ in range(4000)]
    y = np.array([c.offset_m for c in drawn])
    e = np.array([c.prior_error_m for c in drawn])
    # the estimate (truth + prior error) is the execution error: 300 m; the truth ~1044 m
    assert np.std(y + e) == pytest.approx(300.0, rel=0.05)
    assert np.std(y) == pytest.approx(math.hypot(1000.0, 300.0), rel=0.05)
    assert np.std(y) >= np.std(e)  # never tighter than the knowledge
    assert all(r.outside(c) == () for c in drawn[:200])
    assert PRESETS["flight"].outside(drawn[0]) == ("prior_error_m",)
    # the other presets' draws are unchanged by the feature
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    assert draw_conditions(a, PRESETS["flight"]).to_dict() == draw_conditions(
        b, PRESETS["flight"]).to_dict()
    assert "prior_error_m" not in draw_conditions(a, PRESETS["flight"]).to_dict()


def test_delivery_seeds_the_navigation_prior():
    env = gym.make("MarsParachute-v0", **{**chute_env.FLIGHT_SETTINGS,
                                          "randomization": "flight-delivery"})
    _, info = env.reset(seed=5)
    c = env.unwrapped.conditions
    assert env.unwrapped.core.nav[0, 0] == pytest.approx(c.prior_error_m)
    assert info["conditions"]["prior_error_m"] == c.prior_error_m
    again = gym.make("MarsParachute-v0", **{**chute_env.FLIGHT_SETTINGS,
                                            "randomization": "flight-delivery"})
    again.reset(seed=5)
    assert np.array_equal(again.unwrapped.core.nav, env.unwrapped.core.nav)


@pytest.mark.parametrize("build, match", [
    (lambda: Delivery(knowledge_sigma_m=-1.0), "delivery.knowledge_sigma_m"),
    (lambda: Delivery(knowledge_sigma_m=1500.0, execution_sigma_m=1500.0), "at most 5000"),
    (lambda: Randomization(offset_m=(0.0, 10.0), delivery=Delivery()), "offset_m must be"),
    (lambda: Randomization(delivery=3), "delivery must be a Delivery"),
    (lambda: Conditions(prior_error_m=6000.0), "prior_error_m"),
    (lambda: Conditions.from_dict({"prior_error_m": "x"}), "prior_error_m"),
])
def test_delivery_refuses_bad_values(build, match):
    with pytest.raises(ValueError, match=match):
        build()


# --- the crossover ------------------------------------------------------------------------------
def test_crossover_scores_by_hand():
    far = A * T * T / 4 + 500.0  # out of the default divert's reach
    rows = {"zero": _rows([far, 10.0]), "pd": _rows([10.0, 10.0], fuel=[1.0, 1.0])}
    for row in rows["zero"]:
        row["fuel_kg"] = 0.0
    out = crossover.score(rows, {"zero": [0.0, 0.0], "pd": [8.0, 8.0]}, [A, 100.0], [100.0])
    low, high = out["table"]
    assert low["policies"]["zero"]["mission_success_rate"] == 0.5 and low["best_guided_pays"]
    assert high["policies"]["zero"]["mission_success_rate"] == 1.0
    assert not high["best_guided_pays"]
    assert out["crossover_authority_m_s2"] == {"100": A}
    assert high["policies"]["hindsight"]["mission_success_rate"] == 1.0
    # hindsight takes zero's landed mass where both land
    assert high["policies"]["hindsight"]["landed_mass_mean_kg"] == pytest.approx(
        high["policies"]["zero"]["landed_mass_mean_kg"])


def test_crossover_command(tmp_path):
    out = tmp_path / "x"
    result = crossover.main(["--policies", "pd", "--suite", "paper", "--episodes", "2",
                             "--authorities", "0.5,6", "--radii", "100", "--workers", "1",
                             "--out", str(out), "--no-progress"])
    assert {p.name for p in out.iterdir()} >= {"crossover.json", "crossover.csv",
                                              "crossover.md", "crossover.png"}
    with open(out / "crossover.csv") as handle:
        assert len(list(csv.DictReader(handle))) == 2 * 3  # 2 authorities x (pd, zero, hindsight)
    assert set(result["table"][0]["policies"]) == {"pd", "zero", "hindsight"}


@pytest.mark.parametrize("option, value", [("--authorities", "0,1"), ("--authorities", "x"),
                                           ("--authorities", ""), ("--radii", "-5"),
                                           ("--radii", "inf"), ("--episodes", "0")])
def test_crossover_refuses_bad_input(option, value, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        crossover.main(["--policies", "pd", "--suite", "paper", option, value,
                        "--out", str(tmp_path / "x"), "--no-progress"])
    assert exit_.value.code == 2
    assert option in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv, named", [
    (["--policies", "zero"], "must name a guided policy besides zero"),
    (["--policies", "zero,ZERO"], "must name a guided policy besides zero"),
    (["--policies", "pd", "--powered-descent", '{"divert_acceleration_m_s2": 2.0}'],
     "must not set divert_acceleration_m_s2: the sweep sets them"),
    (["--policies", "pd", "--powered-descent", '{"pinpoint_radius_m": 50}'],
     "must not set pinpoint_radius_m"),
])
def test_crossover_refuses_what_it_cannot_honour(argv, named, tmp_path, refused):
    err = refused(crossover.main, [*argv, "--suite", "paper", "--out", str(tmp_path / "x"),
                                   "--no-progress"])
    assert named in err and not (tmp_path / "x").exists()


@pytest.mark.parametrize("value, match", [
    ("{", "must be a JSON object"), ("[1]", "must be a JSON object"),
    ('{"max_tilt_deg": 100}', "powered_descent.max_tilt_deg"),
    ('{"tilt": 1}', "unknown powered_descent key"),
    ('{"engine_count": "twelve"}', "powered_descent.engine_count")])
def test_powered_descent_option_refuses_bad_input(value, match, tmp_path, capsys):
    for command in (main, crossover.main):
        with pytest.raises(SystemExit) as exit_:
            command(["--policies", "pd", "--suite", "paper", "--episodes", "1",
                     "--powered-descent", value, "--out", str(tmp_path / "x"), "--no-progress"])
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert "--powered-descent" in err and re.search(match, err) and "Traceback" not in err
        assert not (tmp_path / "x").exists()


def test_powered_descent_option_changes_the_scoring(tmp_path):
    summary = main(["--policies", "pd", "--suite", "paper", "--episodes", "2", "--workers", "1",
                    "--trajectories", "0", "--no-report", "--out", str(tmp_path / "x"),
                    "--no-progress", "--powered-descent", '{"divert_acceleration_m_s2": 0.01}'])
    assert summary["powered_descent"]["lateral_acceleration_m_s2"] == 0.01
    # with almost no divert, zero's offsets of the paper's cases are out of reach
    assert summary["policies"]["zero"]["mission_success_rate"] < 1.0


def test_prior_error_needs_the_flight_navigation():
    env = gym.make("MarsParachute-v0")
    with pytest.raises(ValueError, match="prior_error_m .* needs navigation='flight'"):
        env.reset(seed=0, options={"prior_error_m": 100.0})
    with pytest.raises(gym.error.ResetNeeded):  # a refused reset leaves nothing to step
        env.step(np.zeros(1, np.float32))
    flight = gym.make("MarsParachute-v0", **{**chute_env.FLIGHT_SETTINGS,
                                             "navigation_sensors": {"prior_position_m": 0.0}})
    with pytest.raises(ValueError, match="prior_position_m > 0"):
        flight.reset(seed=0, options={"prior_error_m": 100.0})


def test_a_pulsed_policy_on_a_suite_without_a_drawn_tank_loads_the_papers():
    from eval.policies import resolve_policy
    from eval.suites import load_suite

    spec = resolve_policy("pd").flown_on({"thrusters": "pulsed"})
    assert mission.loaded_propellant_kg(spec, load_suite("paper")) == [8.0] * 11
    flight = load_suite("flight-heldout", 3)
    assert mission.loaded_propellant_kg(spec.flown_on(flight.env), flight) == [
        c.thrusters.propellant_kg for c in flight.episodes]


def test_crossover_radii_that_differ_stay_apart_and_the_crossover_is_contiguous():
    rows = {"zero": _rows([10.0, 10.0]), "pd": _rows([10.0, 10.0])}
    for row in rows["zero"]:
        row["fuel_kg"] = 0.0
    loaded = {"zero": [0.0, 0.0], "pd": [8.0, 8.0]}
    out = crossover.score(rows, loaded, [1.0], [100.0, 100.0000000000001])
    assert set(out["crossover_authority_m_s2"]) == {"100", "100.0000000000001"}
    # zero lands what pd does: pd never pays, at no authority
    assert set(out["crossover_authority_m_s2"].values()) == {None}
    far = A * T * T / 4 + 300.0
    rows = {"zero": _rows([far, 10.0]), "pd": _rows([10.0, 10.0])}
    for row in rows["zero"]:
        row["fuel_kg"] = 0.0
    # pays at 1 m/s^2 and at the default, not at 50 (zero reaches far then)
    out = crossover.score(rows, loaded, [50.0, 1.0, A], [100.0])
    assert out["crossover_authority_m_s2"] == {"100": A}


def test_a_suites_own_lander_scores_its_missions(tmp_path):
    from eval import api

    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": "mine", "env": {"powered_descent": {"max_tilt_deg": 5}},
                                "episodes": [{"offset_m": 300.0}]}))
    result = api.evaluate(["pd"], str(path), workers=1)
    assert result.summary["powered_descent"]["max_tilt_deg"] == 5.0
    forced = api.evaluate(["pd"], str(path), workers=1, descent={"max_tilt_deg": 10})
    assert forced.summary["powered_descent"]["max_tilt_deg"] == 10.0


def test_a_delivery_needs_the_flight_navigation(tmp_path):
    from eval.suites import SuiteError, load_suite

    with pytest.raises(ValueError, match="needs navigation in \\['flight', 'flight-v2'\\]"):
        gym.make("MarsParachute-v0", randomization="flight-delivery")
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": "mine", "episodes": [{"prior_error_m": 100.0}]}))
    with pytest.raises(SuiteError, match="episode 0: key 'prior_error_m'"):
        load_suite(str(path))
    path.write_text(json.dumps({"name": "mine", "env": {"navigation": "flight"},
                                "episodes": [{"prior_error_m": 100.0}]}))
    assert load_suite(str(path)).episodes[0].prior_error_m == 100.0
