"""eval.mission (the divert after the hand-over) and the mission and oracle figures of metrics."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest
from scipy.optimize import linprog

from chute_env.envs.mars_parachute import BODY_NAMES
from eval import metrics, mission
from eval.cli import main
from eval.mission import divert_dv_m_s, divert_propellant_kg, minimum_time_s

A = mission.LATERAL_ACCELERATION_M_S2
T = mission.POWERED_DESCENT_TIME_S


# --- the divert ---------------------------------------------------------------------------------
def test_parameters_from_their_sources():
    # Acikmese & Ploen 2007: 0.8 x 6 x 3.1 kN x cos 27 deg over 1905 kg, less Mars gravity
    assert math.sqrt((13258.0 / 1905.0) ** 2 - 3.7114 ** 2) == pytest.approx(A, rel=1e-3)
    assert A == pytest.approx(5.89, abs=0.01) and T == 43.0
    assert mission.LANDING_ISP_S == 225.0 and mission.LANDER_MASS_KG == 287.8
    # alpha of Blackmore et al. 2010 is 1 / (Isp g0)
    assert 1.0 / (mission.LANDING_ISP_S * 9.80665) == pytest.approx(4.53e-4, rel=1e-3)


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


def test_infeasible_gets_the_minimum_time_penalty():
    # 1 m/s^2, 10 s: from rest, 100 m takes 2 sqrt(100 / 1) = 20 s > 10 s
    dv, feasible = divert_dv_m_s(100.0, 0.0, 10.0, 1.0)
    assert not feasible and dv == pytest.approx(20.0) and dv > 1.0 * 10.0
    assert minimum_time_s(100.0, 0.0, 1.0) == pytest.approx(20.0)
    # moving away at 10 m/s from 0 m: brake 10 s (50 m out), then 2 sqrt(50) s back
    assert minimum_time_s(0.0, 10.0, 1.0) == pytest.approx(10.0 + 2.0 * math.sqrt(50.0))
    # the penalty grows with the state and meets the feasible value on the isochrone
    assert divert_dv_m_s(200.0, 0.0, 10.0, 1.0)[0] > dv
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


def test_divert_propellant_and_total():
    c = mission.LANDING_ISP_S * 9.80665
    assert divert_propellant_kg(0.0) == 0.0
    assert divert_propellant_kg(10.0) == pytest.approx(287.8 * (1 - math.exp(-10.0 / c)))
    row = _row(offset=100.0, speed=0.0, fuel=2.0)
    got = mission.mission_figures(row)
    dv, _ = divert_dv_m_s(100.0, 0.0)
    assert got["divert_dv_m_s"] == dv and got["divert_feasible"]
    assert got["total_propellant_kg"] == pytest.approx(2.0 + divert_propellant_kg(dv))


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
    ({"offset": 101.0}, False),  # the paper's success fails
    ({"speed": -5.5}, False),  # |lateral speed| > 5 m/s
    ({"attitude": -10.5}, False),  # payload attitude > 10 deg
    ({"rate": 11.0}, False),  # payload swing rate > 10 deg/s
    ({"speed": 5.0, "attitude": -10.0, "rate": -10.0}, True),  # on the limits
])
def test_mission_success_rule(change, success):
    assert mission.mission_figures(_row(**change))["mission_success"] is success


def test_numerical_failure_has_no_mission_figures():
    got = mission.mission_figures(_row(offset=math.nan, failed=True))
    assert got == {"divert_dv_m_s": None, "divert_feasible": None, "total_propellant_kg": None,
                   "mission_success": False}
    json.dumps(got, allow_nan=False)


# --- mission and oracle statistics --------------------------------------------------------------
def _rows(offsets, fuel=None, **fields):
    rows = []
    for i, offset in enumerate(offsets):
        row = _row(offset=offset, fuel=1.0 if fuel is None else fuel[i], episode=i)
        row.update({k: v[i] for k, v in fields.items()})
        row.update(mission.mission_figures(row))
        rows.append(row)
    return rows


def test_mission_summary_by_hand():
    rows = _rows([10.0, -50.0, 150.0, 20.0], lateral_speed_m_s=[0.0, 1.0, 0.0, 6.0])
    s = metrics.mission_summary(rows)
    assert s["mission_successes"] == 2 and s["mission_success_rate"] == 0.5  # 150 m; 6 m/s
    dv = [divert_dv_m_s(r["final_offset_m"], r["lateral_speed_m_s"])[0] for r in rows]
    assert s["divert_dv_p50_m_s"] == pytest.approx(np.median(dv))
    total = [1.0 + divert_propellant_kg(v) for v in dv]
    assert s["total_propellant_mean_kg"] == pytest.approx(np.mean(total))
    assert s["divert_infeasible"] == 0
    far = _rows([1e5])  # beyond a T^2 / 4 = 2.7 km: infeasible, at its penalty
    assert metrics.mission_summary(far)["divert_infeasible"] == 1
    assert far[0]["divert_dv_m_s"] == pytest.approx(A * minimum_time_s(1e5, 0.5))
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
            "privileged": list(privileged),
            "mission_success_rate": success if mission_rate is None else mission_rate}


def test_best_classical_and_privileged_ranking():
    entries = {"pd": _entry(0.6, 5.0), "pid": _entry(0.95, 8.0), "zem": _entry(0.95, 6.0),
               "mpc_wind": _entry(0.99, 4.0, ["wind observation"]),
               "ff_pid": _entry(0.97, 7.0, ["wind observation"]), "ppo": _entry(0.96, 9.0)}
    assert metrics.best_classical(entries) == "zem"  # tie on success: less propellant
    assert metrics.best_classical({"ppo": _entry(0.9, 1.0)}) is None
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
    import eval.oracle

    records = {i: _record(0.5 + i, 0.1 * i, 0.5) for i in range(2)}  # 3 of the 4 flown,
    records[2] = _record(1e6, None, 1e3)  # episode 2's a broken solve: every policy beats it
    monkeypatch.setattr(eval.oracle, "oracle_metrics", lambda suite: records)
    out = tmp_path / "report"
    summary = main(["--policies", "pd,zem,mpc_wind", "--suite", "paper", "--episodes", "4",
                    "--workers", "1", "--trajectories", "0", "--out", str(out),
                    "--no-progress"])
    policies = summary["policies"]
    assert policies["mpc_wind"]["privileged"] == ["wind observation"]
    assert policies["mpc_wind"]["rank"] == "P1" and {policies[n]["rank"] for n in
                                                     ("pd", "zem")} == {"1", "2"}
    assert summary["best_classical"] in ("pd", "zem")
    assert summary["oracle"]["available"] and summary["oracle"]["episodes"] == [0, 1, 2]
    assert summary["powered_descent"] == mission.parameters()
    for name, entry in policies.items():
        assert entry["oracle_relative"]["episodes"] == 3
        assert any(v.startswith("episode 2: miss ") for v in
                   entry["oracle_relative"]["bound_violations"])
        assert 0.0 <= entry["mission_success_rate"] <= entry["success_rate"]
        assert entry["total_propellant_mean_kg"] > entry["fuel_mean_kg"]
        if name != "pd":
            bar = entry["benchmark_bar"]
            assert {"reference_met", "all_met"} <= set(bar)
            assert ("classical_met" in bar) and (
                bar["classical_met"] is None) == (name == summary["best_classical"])
    with open(out / "episodes.csv") as handle:
        rows = list(csv.DictReader(handle))
    for key in ("divert_dv_m_s", "total_propellant_kg", "mission_success",
                "handover_attitude_payload_deg", "handover_rate_payload_deg_s"):
        assert all(r[key] != "" for r in rows), key
    md = (out / "report.md").read_text()
    for fragment in ("## Mission figures", "### Against the oracle", "mpc_wind (privileged)",
                     "oracle (clairvoyant bound, privileged)", "divert Δv p50 / p95",
                     "total propellant mean [kg]", "success on reachable", "miss regret",
                     "vs best classical", "Oracle results for 3 of the 4 episodes", "not a CEP",
                     "bound violations", "**The oracle is not a bound on "):
        assert fragment in md, fragment
    assert "CEP" not in md.replace("not a CEP", "")
    # privileged policies are labelled in every table that lists them
    for table in _tables(md):
        assert "| mpc_wind |" not in table
    json.loads((out / "summary.json").read_text())


def test_end_to_end_without_oracle_results(monkeypatch, tmp_path):
    import eval.oracle

    monkeypatch.setattr(eval.oracle, "oracle_metrics", lambda suite: None)
    out = tmp_path / "report"
    summary = main(["--policies", "pd,pid", "--suite", "paper", "--episodes", "2",
                    "--workers", "1", "--trajectories", "0", "--out", str(out),
                    "--no-progress"])
    assert not summary["oracle"]["available"]
    assert "oracle_relative" not in summary["policies"]["pd"]
    md = (out / "report.md").read_text()
    assert "No oracle results exist for this suite (paper" in md
    assert "`python -m eval.oracle --suite paper`" in md
    assert "### Against the oracle" not in md
    _tables(md)
