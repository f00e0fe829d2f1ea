"""python -m eval.sweep: each factor changes only its own quantity, on the same episodes."""

from __future__ import annotations

import json
from dataclasses import fields

import pytest

from eval import sweep
from eval.suites import load_suite

# the record fields (or env settings) each factor may change
CHANGES = {"first_fix_altitude_m": set(), "fix_sigma_m": {"navigation"},
           "map_tie_sigma_m": {"navigation"}, "prior_sigma_m": {"prior_error_m", "offset_m"},
           "max_thrust_n": set(), "propellant_kg": {"thrusters"}}
ENV_CHANGES = {"first_fix_altitude_m": {"navigation_sensors"}, "max_thrust_n": {"vehicle"}}


@pytest.fixture(scope="module")
def suite():
    return load_suite("flight-heldout-v2", 20)


def _changed(before, after) -> set[str]:
    return {f.name for a, b in zip(before.episodes, after.episodes)
            for f in fields(a) if getattr(a, f.name) != getattr(b, f.name)}


@pytest.mark.parametrize("factor", sweep.FACTORS, ids=lambda f: f.name)
def test_each_factor_changes_only_its_quantity(suite, factor):
    assert [f.name for f in sweep.FACTORS] == list(CHANGES)
    for value in factor.values:
        variant = factor.apply(suite, value)
        assert _changed(suite, variant) <= CHANGES[factor.name]
        env_changed = {k for k in {*suite.env, *variant.env}
                       if suite.env.get(k) != variant.env.get(k)}
        assert env_changed <= ENV_CHANGES.get(factor.name, set())
        assert len(variant.episodes) == len(suite.episodes)


def test_the_factors_set_what_they_name(suite):
    by_name = {f.name: f for f in sweep.FACTORS}
    env = by_name["first_fix_altitude_m"].apply(suite, 6000.0).env
    assert env["navigation_sensors"] == {"fix_below_altitude_m": 6000.0}
    assert env["vehicle"] == suite.env["vehicle"]  # the rest of the env as it was
    thrust = by_name["max_thrust_n"].apply(suite, 750.0).env["vehicle"]["thrusters"]
    assert thrust["max_thrust_n"] == 750.0 and thrust["isp_s"] == 217.5  # v2's Isp kept
    assert {c.navigation.trn_sigma_m
            for c in by_name["fix_sigma_m"].apply(suite, 30.0).episodes} == {30.0}
    assert {c.thrusters.propellant_kg
            for c in by_name["propellant_kg"].apply(suite, 8.0).episodes} == {8.0}
    doubled = by_name["map_tie_sigma_m"].apply(suite, 30.0)
    for a, b in zip(suite.episodes, doubled.episodes):
        assert b.navigation.map_tie_bias_m == pytest.approx(2.0 * a.navigation.map_tie_bias_m)


def test_the_prior_moves_the_truth_and_keeps_the_estimate(suite):
    """The vehicle aims with its estimate (truth + e): a smaller prior error brings the truth
    to the estimate, which stays where it was."""
    prior = {f.name: f for f in sweep.FACTORS}["prior_sigma_m"]
    half = prior.apply(suite, 500.0)
    for a, b in zip(suite.episodes, half.episodes):
        assert b.prior_error_m == pytest.approx(0.5 * a.prior_error_m)
        assert b.offset_m + b.prior_error_m == pytest.approx(a.offset_m + a.prior_error_m)
    exact = prior.apply(suite, 0.0)
    assert all(c.prior_error_m == 0.0 for c in exact.episodes)


@pytest.mark.parametrize("factor", [f for f in sweep.FACTORS
                                    if f.name in ("fix_sigma_m", "map_tie_sigma_m",
                                                  "prior_sigma_m")], ids=lambda f: f.name)
def test_the_nominal_value_flies_the_suite_as_it_is(suite, factor):
    assert factor.apply(suite, factor.nominal).episodes == suite.episodes


def test_a_small_sweep_writes_its_tables(tmp_path):
    out = tmp_path / "sweep"
    result = sweep.main(["--episodes", "2", "--factors", "propellant_kg", "--policies", "zero",
                         "--workers", "1", "--no-progress", "--out", str(out)])
    assert sorted(p.name for p in out.iterdir()) == ["SHA256SUMS", "sweep.csv", "sweep.json",
                                                     "sweep.md", "sweep.png"]
    assert [r["value"] for r in result["rows"]] == [4.0, 8.0, 12.0, 16.0, 24.0]
    assert json.loads((out / "sweep.json").read_text())["rows"] == result["rows"]
    for row in result["rows"]:
        assert 0.0 <= row["reachable_from_first_fix"] <= row["reachable_from_start"] <= 1.0
        zero = row["policies"]["zero"]
        assert zero["fuel_mean_kg"] == 0.0 and zero["landed_mass_mean_kg"] > 0.0
    # zero never thrusts: the tank changes nothing of its descent
    assert len({json.dumps(r["policies"]["zero"]) for r in result["rows"]}) == 1
    assert "`propellant_kg`" in (out / "sweep.md").read_text()


@pytest.mark.parametrize("argv, option", [
    (["--factors", "nope"], "--factors"), (["--factors", ","], "--factors"),
    (["--episodes", "0"], "--episodes"), (["--policies", ","], "--policies"),
    (["--policies", "nope"], "--policies"), (["--suite", "nope"], "--suite"),
    (["--suite", "paper", "--factors", "prior_sigma_m"], "needs a flight suite"),
    (["--suite", "paper", "--factors", "max_thrust_n"], "needs a flight suite"),
    (["--suite", "flight-heldout-v2", "--episodes", "5000"], "--episodes")])
def test_bad_input_is_refused_in_one_line(argv, option, refused, tmp_path):
    assert option in refused(sweep.main, [*argv, "--out", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()


def test_a_folder_it_did_not_write_is_refused(refused, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert "--out" in refused(sweep.main, ["--episodes", "1", "--out", str(mine)])
    assert (mine / "notes.txt").read_text() == "keep"
