"""Model-error variants: the vehicle's JSON form (chute_env.params.vehicle_from_dict), its checks,
that each variant of eval.model_error changes the descent, and the command end to end."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401  (registers MarsParachute-v0)
from chute_env.params import Parachute, Risers, Vehicle, vehicle_from_dict
from eval import model_error
from eval.suites import load_suite, write_suite


def test_overrides_replace_only_the_named_numbers():
    v = vehicle_from_dict({"parachute": {"cd0": 0.3, "mass_kg": 20}, "risers": {
        "upper_length_m": 6.0}})
    assert v.parachute.cd0 == 0.3 and v.parachute.mass_kg == 20.0
    assert v.risers.upper_length_m == 6.0 and v.risers.lower_length_m == Risers().lower_length_m
    assert v.parachute.kcl_1_rad == Parachute().kcl_1_rad and v.payload == Vehicle().payload
    assert vehicle_from_dict({}) == Vehicle()


BAD_VEHICLES = [  # (overrides, text the error must contain)
    ([1, 2], "vehicle must be a dict"),
    ({"canopy": {}}, "vehicle.canopy: unknown component"),
    ({"parachute": 0.3}, "vehicle.parachute must be a dict"),
    ({"parachute": {"drag": 0.3}}, "vehicle.parachute.drag: unknown field"),
    ({"risers": {"tension_only": 1.0}}, "vehicle.risers.tension_only: unknown field"),
    ({"parachute": {"cd0": "0.3"}}, "vehicle.parachute.cd0 must be a finite number"),
    ({"parachute": {"cd0": True}}, "vehicle.parachute.cd0 must be a finite number"),
    ({"parachute": {"kcm_1_rad": math.nan}}, "vehicle.parachute.kcm_1_rad must be a finite"),
    ({"risers": {"upper_length_m": math.inf}}, "vehicle.risers.upper_length_m must be a fin"),
    ({"parachute": {"cd0": -0.3}}, "Parachute.cd0 must be a finite number > 0"),
    ({"risers": {"lower_length_m": -1.0}}, "Risers.lower_length_m must be a finite number >= 0"),
]


@pytest.mark.parametrize("overrides, text", BAD_VEHICLES)
def test_bad_overrides_are_refused_naming_the_field(overrides, text):
    with pytest.raises(ValueError) as error:
        vehicle_from_dict(overrides)
    assert text in str(error.value)
    with pytest.raises(ValueError) as error:  # the env refuses it the same way, at make
        gym.make("MarsParachute-v0", vehicle=overrides)
    assert text in str(error.value) or "vehicle must be" in str(error.value)


def _zero_thrust_descent(vehicle) -> tuple[float, float]:
    env = gym.make("MarsParachute-v0", randomization="nominal", vehicle=vehicle)
    env.reset(options={"offset_m": 0.0, "wind_m_s": 8.0})
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        done = terminated or truncated
    return info["final_offset_m"], info["max_attitude_excursion_deg"][0]


def test_each_variant_changes_the_descent():
    """Every variant is a different vehicle (no silent no-op): drift in a steady wind or the
    canopy's peak attitude differs from the nominal vehicle's; the expected number changed."""
    nominal = _zero_thrust_descent(None)
    for name in model_error.VARIANTS:
        assert _zero_thrust_descent(model_error.variant_vehicle(None, name)) != nominal, name
    cd = vehicle_from_dict(model_error.variant_vehicle(None, "cd-15%")).parachute
    assert cd.cd0 == pytest.approx(0.85 * Parachute().cd0) and cd.mass_kg == Parachute().mass_kg
    risers = vehicle_from_dict(model_error.variant_vehicle(None, "risers+20%")).risers
    assert risers.upper_length_m == risers.lower_length_m == pytest.approx(6.0)


def test_variants_are_relative_to_the_suites_vehicle():
    """On a suite with its own vehicle, "cd-15%" is 15 % less drag than *that* vehicle's, and
    the suite's other overrides stay."""
    own = {"parachute": {"cd0": 0.4}, "risers": {"upper_length_m": 6.0}}
    variant = vehicle_from_dict(model_error.variant_vehicle(own, "cd-15%"))
    assert variant.parachute.cd0 == pytest.approx(0.85 * 0.4)
    assert variant.risers.upper_length_m == 6.0
    longer = vehicle_from_dict(model_error.variant_vehicle(own, "risers+20%")).risers
    assert longer.upper_length_m == pytest.approx(7.2)
    assert longer.lower_length_m == pytest.approx(1.2 * Risers().lower_length_m)


def test_a_suite_file_carries_a_variant(tmp_path):
    suite = model_error.variant_suite(load_suite("paper"), "cla+30%")
    write_suite(suite, tmp_path / "suite.json")
    again = load_suite(str(tmp_path / "suite.json"))
    assert again.env["vehicle"] == model_error.variant_vehicle(None, "cla+30%")


def test_end_to_end(tmp_path):
    out = tmp_path / "me"
    result = model_error.main(["--policies", "pd,zero", "--suite", "paper", "--episodes", "6",
                               "--variants", "cd-15%,canopy-mass+25%", "--workers", "1",
                               "--out", str(out), "--no-progress"])
    assert set(result["policies"]) == {"pd", "zero"}
    for entry in result["policies"].values():
        for v in entry["variants"].values():  # the paired mean of 0/1 pairs is the rate gap
            loss = 100.0 * (entry["nominal"]["success_rate"] - v["success_rate"])
            assert v["loss_points"] == pytest.approx(loss)
            low, high = v["loss_ci95_points"]
            assert low <= v["loss_points"] <= high
    assert json.loads((out / "model_error.json").read_text())["command"].startswith(
        model_error.PROG)
    assert "| cd-15% |" in (out / "model_error.md").read_text()


@pytest.mark.parametrize("args, named", [
    (["--variants", "cd-50%"], "--variants"),
    (["--variants", ","], "--variants"),
    (["--episodes", "0"], "--episodes"),
    (["--episodes", "12", "--suite", "paper"], "--episodes"),
    (["--policies", ","], "--policies"),
    (["--policies", "nope"], "--policies"),
    (["--suite", "nope"], "--suite"),
    (["--workers", "0"], "--workers"),
    (["--suite", "draw:ood", "--seed", "10000000", "--episodes", "1000000000"], "--episodes"),
    (["--suite", "draw:stress", "--seed", "4000000"], "--suite"),  # the frozen stress suite
])
def test_bad_arguments_exit_2_naming_the_field(tmp_path, refused, args, named):
    argv = ["--suite", "paper", "--episodes", "2", "--out", str(tmp_path / "o"),
            "--no-progress", *args]
    assert named in refused(model_error.main, argv)
    assert not (tmp_path / "o").exists()


def test_a_foreign_output_folder_is_refused(tmp_path, capsys):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "mine.txt").write_text("keep")
    with pytest.raises(SystemExit):
        model_error.main(["--suite", "paper", "--episodes", "1", "--out", str(tmp_path / "o")])
    assert (tmp_path / "o" / "mine.txt").read_text() == "keep"
