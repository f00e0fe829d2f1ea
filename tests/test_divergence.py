"""Issue 31, item 7: a validated condition never diverges.  The boundary cases of
``eval.divergence`` (the strongest winds at the corners of the dispersions, the slowest starts)
fly at the largest step the env accepts and at the default one without a numerical failure; the
ranges tightened to close the divergence refuse their old extremes in one line naming the field.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from chute_env.envs.mars_parachute import MarsParachuteEnv
from chute_env.params import DISPERSION_RANGES, Dispersion, Vehicle, vehicle_from_dict
from chute_env.simulator import (
    ACCURACY_FRACTION,
    STABILITY_MARGIN,
    START_WIND_RATIO,
    Simulator,
    check_start_wind,
    hanging_step_limit_s,
    largest_step_s,
    stable_step_limit_s,
    swing_step_limit_s,
    terminal_speed_m_s,
)
from eval import divergence as D

# The corners measured nearest to divergence (python -m eval.divergence): light, thin air, low drag
NEAREST = ("density 0.7, drag 0.7, mass 0.8", "density 0.7, drag 0.7, mass 1.2",
           "density 1.3, drag 1.3, mass 0.8")


def _failures(flights: list[D.Flight]) -> list[str]:
    return [f"{f.case.label} {f.case.settings}: {f.step} {f.physics_dt_s:.4g} s, {f.thrusters}, "
            f"{f.pattern}, at {f.t_s:.1f} s" for f in flights if f.failed]


@pytest.mark.slow
def test_the_strongest_winds_at_the_dispersion_corners_never_diverge():
    """Every strong-wind case at the nearest corners: both steps, both thruster models, no
    thrust and full bang-bang thrust."""
    cases = [c for c in D.corner_cases() if c.label.endswith(NEAREST)]
    assert len(cases) == len(NEAREST) * len(D.strong_winds())
    assert _failures(D.fly_all(cases)) == []


@pytest.mark.slow
def test_the_slowest_starts_and_the_largest_default_step_never_diverge():
    """At the default step (below the terminal speed these diverged there): the starts at the
    terminal speed (1000 m, 6000 m and 20000 m) and the 0.1 Hz control period (its default step
    is the largest: 0.2499 of the limit), in the strongest start wind at the lightest corner."""
    cases = [c for c in D.settings_cases() if c.label.endswith("lightest corner")
             and ("descent_speed_m_s" in c.settings and c.settings["descent_speed_m_s"] < 1000.0
                  or "control_rate_hz" in c.settings and c.settings["control_rate_hz"] < 1.0)]
    assert len(cases) == 5
    assert _failures(D.fly_all(cases, steps=("default",))) == []


def test_the_case_nearest_to_divergence_flies_at_the_largest_step():
    case = next(c for c in D.corner_cases()
                if c.label == f"start wind, step gust, sine, downdraft at {NEAREST[0]}")
    assert _failures(D.fly_all([case], steps=("largest",), thrusters=("ideal",))) == []


def test_the_strong_winds_start_in_the_largest_start_wind_allowed():
    """The strong-wind cases start within START_WIND_RATIO x the default 100 m/s, at it but for
    the shear's (it reaches the limit just above the start) and the Dryden field's."""
    env = MarsParachuteEnv(randomization="nominal")
    largest = START_WIND_RATIO * env.settings.descent_speed_m_s
    starts = []
    for case in D.strong_winds():
        _, info = env.reset(seed=0, options={"nominal": True, **case.conditions})
        check_start_wind(info["wind_m_s"], env.settings.descent_speed_m_s)
        starts.append(info["wind_m_s"])
    assert max(starts) == largest and min(starts) > largest - 2.0  # Dryden's start: -1.1 m/s
    with pytest.raises(ValueError) as caught:
        check_start_wind(-75.0, 100.0)
    assert str(caught.value) == (
        "conditions: the wind at the canopy's start (wind_m_s, shear, gust and turbulence "
        "together) must be at most 0.7 x the descent speed (70 m/s at 100 m/s), got -75 m/s")


@pytest.mark.parametrize("rate_hz", [0.1, 4.0, 5.0, 10.0, 1000.0])
def test_the_default_step_is_accepted_at_every_validated_mass(rate_hz):
    """The default step (at most ACCURACY_FRACTION of the limit) is within STABILITY_MARGIN of
    the limit the lightest mass dispersion leaves."""
    env = MarsParachuteEnv(control_rate_hz=rate_hz, randomization="nominal")
    low = DISPERSION_RANGES["mass"][0]
    assert ACCURACY_FRACTION <= STABILITY_MARGIN * math.sqrt(low)
    env.reset(seed=0, options={"nominal": True, "dispersion": {"mass": low}})


@pytest.mark.parametrize("name, old", [(n, v) for n in ("density", "drag", "mass")
                                        for v in (0.5, 1.5)])
def test_tightened_dispersions_refuse_their_old_extremes(name, old):
    low, high = DISPERSION_RANGES[name]
    expected = f"Dispersion.{name} must be a number in [{low:g}, {high:g}], got {old}"
    with pytest.raises(ValueError) as caught:
        Dispersion(**{name: old})
    assert str(caught.value) == expected
    env = MarsParachuteEnv(randomization="nominal")
    with pytest.raises(ValueError) as caught:
        env.reset(seed=0, options={"dispersion": {name: old}})
    assert str(caught.value) == f"conditions.dispersion: {expected}"


def test_steps_beyond_the_measured_margin_are_refused():
    """0.1 / 7 s (0.62 of the limit: the old margin's largest 10 Hz step, where a 40 m/s wind
    diverged within 0.2 s) is refused in one line naming the step; the margin's own is taken."""
    limit = stable_step_limit_s(Vehicle())
    for build in (lambda: MarsParachuteEnv(physics_dt_s=0.1 / 7),
                  lambda: Simulator(dt_s=0.1 / 7)):
        with pytest.raises(ValueError, match=r"^(physics_)?dt_s must be at most ") as caught:
            build()
        assert "\n" not in str(caught.value) and f"{STABILITY_MARGIN} x" in str(caught.value)
    largest = largest_step_s(limit)
    assert Simulator(dt_s=largest).dt_s == largest
    env = MarsParachuteEnv(physics_dt_s=largest, control_rate_hz=1.0 / (16 * largest))
    assert env.physics_substeps == 16


def test_the_terminal_speed_is_where_drag_carries_the_weight():
    """Eq. 9's density and Eq. 11's gravity: about 83 m/s at the default 6000 m (the default
    100 m/s start is above it), 67 m/s at 1000 m, 144 m/s at 20000 m."""
    vehicle = Vehicle()
    speeds = [terminal_speed_m_s(vehicle, z) for z in (1000.0, 6000.0, 20000.0)]
    assert speeds == pytest.approx([66.85, 82.72, 144.24], abs=0.01)


# --- one test per class of refusal: the refusal, and the accepted boundary flies ----------------
def _message(build) -> str:
    with pytest.raises(ValueError) as caught:
        build()
    assert "\n" not in str(caught.value)
    return str(caught.value)


@pytest.mark.parametrize("key, value, field, bounds", [
    ("gust", {"speed_m_s": -31.0, "top_m": 4000.0, "bottom_m": 3900.0, "ramp_m": 0.0},
     "gust.speed_m_s", "[-30, 30]"),
    ("turbulence", {"amplitude_m_s": 10.5, "omega_rad_s": 5.0}, "turbulence.amplitude_m_s",
     "[0, 10]"),
    ("turbulence", {"intensity_m_s": 10.5, "length_m": 5.0, "seed": 2},
     "turbulence.intensity_m_s", "[0, 10]"),
    ("vertical_wind", {"speed_m_s": 10.5}, "vertical_wind.speed_m_s", "[-10, 10]"),
])
def test_wind_bounds_refuse_beyond_them_and_their_bounds_fly(key, value, field, bounds):
    env = MarsParachuteEnv(randomization="nominal")
    got = value.get("speed_m_s", value.get("amplitude_m_s", value.get("intensity_m_s")))
    assert _message(lambda: env.reset(seed=0, options={key: value})) == (
        f"conditions.{key}: {field} must be a number in {bounds}, got {got}")
    label = {"gust": "start wind, step gust, sine", "vertical_wind":
             "start wind, step gust, sine, downdraft"}.get(key, "start wind, step gust, " + (
                 "Dryden" if "seed" in value else "sine"))
    case = next(c for c in D.corner_cases() if c.label == f"{label} at {NEAREST[0]}")
    assert _failures(D.fly_all([case], thrusters=("ideal",), patterns=("zero", "alternate"))) \
        == []


def test_the_start_wind_is_refused_beyond_its_ratio_at_reset():
    """40 m/s and a 10 m/s/km shear blow 90 m/s at the default start (5021 m above the
    hand-over): refused at reset, naming the limit; the slot keeps its last episode."""
    env = MarsParachuteEnv(randomization="nominal")
    env.reset(seed=0, options={"nominal": True})
    message = _message(lambda: env.reset(seed=0, options={"wind_m_s": 40.0,
                                                          "shear_m_s_per_km": 10.0}))
    assert message.startswith("conditions: the wind at the canopy's start (wind_m_s, shear, "
                              "gust and turbulence together) must be at most 0.7 x the descent "
                              "speed (70 m/s at 100 m/s), got 90.")
    fast = MarsParachuteEnv(randomization="nominal", descent_speed_m_s=130.0)
    _, info = fast.reset(seed=0, options={"wind_m_s": 40.0, "shear_m_s_per_km": 10.0})
    assert info["wind_m_s"] == pytest.approx(90.21, abs=0.01)


def test_starts_below_the_terminal_speed_are_refused_and_at_it_fly():
    floor = terminal_speed_m_s(Vehicle(), 6000.0)
    assert _message(lambda: MarsParachuteEnv(descent_speed_m_s=80.0)) == (
        f"descent_speed_m_s must be a number in [{floor:.6g}, 1000] (at least the vehicle's "
        "terminal speed at canopy_altitude_m = 6000), got 80.0")
    with pytest.raises(ValueError, match="canopy_altitude_m = 20000"):
        MarsParachuteEnv(canopy_altitude_m=20000.0)  # its terminal speed is 144 m/s
    case = D.Case("terminal", {"descent_speed_m_s": floor},
                  D.windy(D.largest_start_wind_m_s(floor)))
    assert _failures(D.fly_all([case], thrusters=("ideal",), patterns=("zero", "alternate"))) \
        == []


@pytest.mark.parametrize("override, message", [
    ({"parachute": {"inertia_kg_m2": 100.0}}, "vehicle.parachute.inertia_kg_m2 must be a number "
     "in [138.08, 552.32] (0.5-2 x the MPF's 276.16), got 100.0"),
    ({"risers": {"upper_length_m": 3.0}}, "vehicle.risers.upper_length_m must be a number in "
     "[3.5, 10] (0.7-2 x the MPF's 5), got 3.0"),
    ({"parachute": {"cd0": 0.29}}, "vehicle.parachute.cd0 must be a number in "
     "[0.293165, 0.6898] (0.85-2 x the MPF's 0.3449), got 0.29"),
    ({"parachute": {"mass_kg": 20.2}}, "vehicle.parachute.mass_kg must be a number in "
     "[8.05, 20.125] (0.5-1.25 x the MPF's 16.1), got 20.2"),
    ({"payload": {"mass_kg": 600.0}}, "vehicle.payload.mass_kg must be a number in "
     "[143.9, 575.6] (0.5-2 x the MPF's 287.8), got 600.0"),
])
def test_vehicle_overrides_beyond_their_factors_are_refused(override, message):
    assert _message(lambda: MarsParachuteEnv(vehicle=override)) == message


def test_a_vehicle_object_is_a_model_variant_of_its_own():
    """The factor ranges hold for the dict overrides that suites and commands take; a Vehicle
    object is the paper's own variants too (Table 5: no upper riser), checked by its fields."""
    paper = Vehicle().with_risers(0.0, 5.0)
    MarsParachuteEnv(vehicle=paper).reset(seed=0)
    assert "upper_length_m must be a number in [3.5, 10]" in _message(
        lambda: MarsParachuteEnv(vehicle={"risers": {"upper_length_m": 0.0}}))
    with pytest.raises(ValueError, match="Parachute"):
        replace(Vehicle().parachute, cd0=float("nan"))


@pytest.mark.parametrize("component, value, kind", [
    ("thrusters", None, "Thrusters"), ("thrusters", "x", "Thrusters"),
    ("payload", Vehicle().backshell, "Payload"), ("atmosphere", 3, "MarsAtmosphere"),
    ("parachute", {"cd0": 0.4}, "Parachute"), ("risers", None, "Risers"),
    ("backshell", Vehicle().payload, "Backshell")], ids=repr)
def test_a_vehicle_component_of_the_wrong_kind_is_refused_by_name(component, value, kind):
    assert _message(lambda: replace(Vehicle(), **{component: value})) == (
        f"Vehicle.{component} must be a chute_env.params.{kind}, got {value!r}")


def test_a_vehicle_too_heavy_for_any_start_speed_is_named_not_the_speed():
    heavy = replace(Vehicle(), payload=replace(Vehicle().payload, mass_kg=1e9))
    floor = terminal_speed_m_s(heavy, 6000.0)
    assert floor > 1000.0
    assert _message(lambda: MarsParachuteEnv(vehicle=heavy)) == (
        f"vehicle: its terminal speed at canopy_altitude_m = 6000 is {floor:.6g} m/s, above "
        f"descent_speed_m_s's maximum 1000 m/s (total mass {heavy.total_mass_kg:.6g} kg: a "
        "lighter vehicle or a larger canopy flies)")


@pytest.mark.parametrize("label", ["vehicle.parachute.inertia_kg_m2 x 0.5",
                                   "vehicle.parachute.suspension_length_m x 2"])
def test_the_swung_canopys_mode_limits_the_step_of_a_vehicle(label):
    """These overrides diverged at 0.28 x their hanging limit (6.46 ms, as the MPF's: their
    swung canopy's mode is the stiffer): 0.1 / 16 s is refused, naming the step, and the
    largest accepted step flies."""
    case = next(c for c in D.vehicle_cases() if c.label == label)
    vehicle = vehicle_from_dict(case.settings["vehicle"])
    mpf = Vehicle()
    assert stable_step_limit_s(vehicle) == pytest.approx(
        stable_step_limit_s(mpf) * swing_step_limit_s(vehicle) / swing_step_limit_s(mpf))
    assert stable_step_limit_s(vehicle) < hanging_step_limit_s(vehicle)
    old = 0.1 / 16
    assert largest_step_s(stable_step_limit_s(vehicle)) < old < largest_step_s(
        hanging_step_limit_s(vehicle))
    message = _message(lambda: MarsParachuteEnv(vehicle=case.settings["vehicle"],
                                                physics_dt_s=old))
    assert message.startswith("physics_dt_s must be at most ") and "this vehicle" in message
    assert _failures(D.fly_all([case], thrusters=("ideal",))) == []


def test_an_mpf_step_limit_is_its_hanging_one():
    """The MPF's steps are as before (its hanging limit); the paper's Table 5 risers too."""
    for vehicle in (Vehicle(), Vehicle().with_risers(0.0, 5.0)):
        assert stable_step_limit_s(vehicle) == hanging_step_limit_s(vehicle)
    assert stable_step_limit_s(Vehicle()) == pytest.approx(0.023062, abs=1e-6)


def test_the_command_describes_itself_and_refuses_an_option_before_flying(capsys, refused):
    from eval import divergence

    with pytest.raises(SystemExit) as stop:
        divergence.main(["--help"])
    assert stop.value.code == 0 and "the env flown at the bounds" in capsys.readouterr().out
    assert "unrecognized arguments: --bogus" in refused(divergence.main, ["--bogus"])
