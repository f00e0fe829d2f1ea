"""Honest out-of-distribution claims: ``Randomization.outside`` is the support of
``draw_conditions``; an agent's suite is in its training distribution only where every episode's
conditions lie inside it and the agent flies the env settings it was trained with."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from chute_env import FLIGHT_V2_SETTINGS
from chute_env.conditions import (
    FLIGHT_HARDWARE,
    OUTSIDE_FIELDS,
    PRESETS,
    Conditions,
    Randomization,
    draw_conditions,
)
from chute_env.hardware import ThrusterConditions
from chute_env.params import Dispersion
from chute_env.wind import SEED_LIMIT, Dryden, Gust, Sinusoid
from eval.api import env_outside, evaluate, training_distribution
from eval.policies import PolicySpec, resolve_policy
from eval.reports.evaluation import distribution_blocks
from eval.reports.render import render_markdown
from eval.suites import FLIGHT_ENV, Suite, load_suite

HERE = __name__
TRAIN, FLIGHT, PAPER, STRESS, V2 = (PRESETS[k] for k in ("train", "flight", "paper", "stress",
                                                          "flight-v2"))
# a flight-v2 draw with a vertical wind (seed 3: a 4.7 m/s downdraft from the ground to 4.0 km)
V2_BASE = draw_conditions(np.random.default_rng(3), V2)


def _vertical(**changes) -> Conditions:
    return replace(V2_BASE, vertical_wind=replace(V2_BASE.vertical_wind, **changes))


def _navigation(**changes) -> Conditions:
    return replace(V2_BASE, navigation=replace(V2_BASE.navigation, **changes))
DRAWS = 300


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_draw_lies_inside_its_own_preset(preset):
    r = PRESETS[preset]
    for seed in range(DRAWS):
        c = draw_conditions(np.random.default_rng(10_000 + seed), r)
        assert r.outside(c) == (), (seed, c)
        # as a suite file holds it (JSON, shortest float repr)
        assert r.outside(Conditions.from_dict(json.loads(json.dumps(c.to_dict())))) == ()


def test_draws_of_other_presets_are_placed_by_their_fields():
    assert PRESETS["nominal"].outside(Conditions()) == ()
    assert TRAIN.outside(Conditions()) == ()
    assert PAPER.outside(Conditions()) == ("offset_m",)  # the paper's offsets are 100-900 m
    # stress draws winds of at least 5 m/s and always some turbulence (0.7 + 0.3 = 1)
    assert STRESS.outside(Conditions()) == ("wind_m_s", "turbulence")
    # the train preset draws no thruster conditions: the flight preset's propellant is outside
    c = draw_conditions(np.random.default_rng(3), TRAIN)
    assert FLIGHT.outside(c) == ("thrusters.propellant_kg",)
    d = draw_conditions(np.random.default_rng(3), FLIGHT)
    assert "thrusters.propellant_kg" in TRAIN.outside(d)


# A record inside the train preset, and one inside the flight preset (with its thrusters)
BASE = Conditions(offset_m=-300.0, wind_m_s=-10.0, shear_m_s_per_km=2.0,
                  gust=Gust(speed_m_s=-10.0, top_m=3100.0, bottom_m=3000.0, ramp_m=10.0),
                  turbulence=Dryden(1.0, 100.0, 5), dispersion=Dispersion(1.05, 0.95, 1.01),
                  noise_seed=7)
SINE = replace(BASE, turbulence=Sinusoid(1.0, 2.0, 3.0))
FLIGHT_BASE = replace(BASE, thrusters=ThrusterConditions(
    scale_plus=1.04, scale_minus=0.96, misalignment_plus_rad=0.004,
    misalignment_minus_rad=-0.004, propellant_kg=15.0))
FAILED = replace(FLIGHT_BASE, thrusters=replace(FLIGHT_BASE.thrusters, failed_thruster="minus",
                                                failure_altitude_m=2000.0,
                                                failure_fraction=0.25))


def _with(base: Conditions, **changes) -> Conditions:
    return Conditions.from_dict(changes, base)


def _gust(**changes) -> Conditions:
    g = {"kind": "band", "speed_m_s": -10.0, "top_m": 3100.0, "bottom_m": 3000.0,
         "ramp_m": 10.0, **changes}
    return _with(BASE, gust=g)


def _thrusters(base: Conditions, **changes) -> Conditions:
    return replace(base, thrusters=replace(base.thrusters, **changes))


def test_the_bases_lie_inside():
    assert TRAIN.outside(BASE) == () and TRAIN.outside(SINE) == ()
    assert FLIGHT.outside(FLIGHT_BASE) == () and FLIGHT.outside(FAILED) == ()
    assert TRAIN.outside(FLIGHT_BASE) == ("thrusters.scale_plus", "thrusters.scale_minus",
                                          "thrusters.misalignment_plus_rad",
                                          "thrusters.misalignment_minus_rad",
                                          "thrusters.propellant_kg")


ALWAYS_SHEARED = Randomization(shear_probability=1.0, shear_m_s_per_km=(1.0, 3.0))
ALWAYS_GUSTED = Randomization(gust_probability=1.0, gust_speed_m_s=(0.0, 10.0))
ALWAYS_FAILING = replace(FLIGHT, hardware=replace(FLIGHT_HARDWARE, failure_probability=1.0))

# (randomization, conditions just outside one bound, the field named): one class per field
JUST_OUTSIDE = [
    # magnitudes with random signs: either sign beyond the range
    (TRAIN, _with(BASE, offset_m=900.001), "offset_m"),
    (TRAIN, _with(BASE, offset_m=-900.001), "offset_m"),
    (TRAIN, _with(BASE, wind_m_s=15.001), "wind_m_s"),
    (TRAIN, _with(BASE, wind_m_s=-15.001), "wind_m_s"),
    (STRESS, _with(BASE, wind_m_s=-4.999), "wind_m_s"),  # below the lower bound (5 m/s)
    # no random signs (the paper preset): a negative offset or wind is outside
    (PAPER, Conditions(offset_m=-500.0), "offset_m"),
    (PAPER, Conditions(offset_m=500.0, wind_m_s=-5.0), "wind_m_s"),
    (PAPER, Conditions(offset_m=99.999), "offset_m"),
    # shear: magnitude, never drawn (paper), always drawn (0 is then outside)
    (TRAIN, _with(BASE, shear_m_s_per_km=-3.001), "shear_m_s_per_km"),
    (PAPER, Conditions(offset_m=500.0, shear_m_s_per_km=0.5), "shear_m_s_per_km"),
    (ALWAYS_SHEARED, Conditions(), "shear_m_s_per_km"),
    (ALWAYS_SHEARED, Conditions(shear_m_s_per_km=0.999), "shear_m_s_per_km"),
    # gust: presence (never drawn / always drawn), speed, band width, bottom, ramp
    (PAPER, Conditions(offset_m=500.0, gust=Gust()), "gust"),
    (ALWAYS_GUSTED, Conditions(), "gust"),
    (TRAIN, _gust(speed_m_s=15.001), "gust.speed_m_s"),
    (TRAIN, _gust(top_m=3300.001), "gust.top_m"),  # width 300.001 > 300
    (TRAIN, _gust(top_m=3049.999), "gust.top_m"),  # width below 50
    (TRAIN, _gust(bottom_m=1499.9, top_m=1599.9), "gust.bottom_m"),
    (TRAIN, _gust(bottom_m=5000.1, top_m=5100.1), "gust.bottom_m"),
    (TRAIN, _gust(ramp_m=4.999), "gust.ramp_m"),
    (TRAIN, _gust(ramp_m=25.001), "gust.ramp_m"),
    # turbulence: kind (never drawn / absence impossible), Dryden and sinusoid parameters
    (PAPER, Conditions(offset_m=500.0, turbulence=Dryden()), "turbulence"),
    (replace(TRAIN, sine_probability=0.0), SINE, "turbulence"),
    (replace(TRAIN, dryden_probability=0.0), BASE, "turbulence"),
    (replace(TRAIN, dryden_probability=0.6, sine_probability=0.4), replace(BASE, turbulence=None),
     "turbulence"),
    (TRAIN, _with(BASE, turbulence={"kind": "dryden", "intensity_m_s": 2.401,
                                    "length_m": 100.0, "seed": 5}), "turbulence.intensity_m_s"),
    (TRAIN, _with(BASE, turbulence={"kind": "dryden", "intensity_m_s": 1.0,
                                    "length_m": 49.999, "seed": 5}), "turbulence.length_m"),
    (TRAIN, _with(BASE, turbulence={"kind": "dryden", "intensity_m_s": 1.0,
                                    "length_m": 100.0, "seed": SEED_LIMIT}), "turbulence.seed"),
    (TRAIN, replace(BASE, turbulence=Sinusoid(2.401, 2.0, 3.0)), "turbulence.amplitude_m_s"),
    (TRAIN, replace(BASE, turbulence=Sinusoid(1.0, 0.499, 3.0)), "turbulence.omega_rad_s"),
    (TRAIN, replace(BASE, turbulence=Sinusoid(1.0, 10.001, 3.0)), "turbulence.omega_rad_s"),
    (TRAIN, replace(BASE, turbulence=Sinusoid(1.0, 2.0, math.pi + 1e-6)),
     "turbulence.phase_rad"),
    (TRAIN, replace(BASE, turbulence=Sinusoid(1.0, 2.0, -math.pi - 1e-6)),
     "turbulence.phase_rad"),
    # dispersion: beyond 1 +- the 3-sigma spread (truncated at 3 sigma); never varied (paper)
    (TRAIN, _with(BASE, dispersion={"density": 1.1001}), "dispersion.density"),
    (TRAIN, _with(BASE, dispersion={"drag": 0.8999}), "dispersion.drag"),
    (TRAIN, _with(BASE, dispersion={"mass": 1.0201}), "dispersion.mass"),
    (TRAIN, _with(BASE, dispersion={"thrust": 0.9699}), "dispersion.thrust"),
    (TRAIN, _with(BASE, dispersion={"isp": 1.0201}), "dispersion.isp"),
    (PAPER, Conditions(offset_m=500.0, dispersion=Dispersion(density=1.0001)),
     "dispersion.density"),
    # the navigation-noise seed: the draw's seeds lie below SEED_LIMIT
    (TRAIN, _with(BASE, noise_seed=SEED_LIMIT), "noise_seed"),
    # thruster conditions where the randomization draws none: only the defaults
    (TRAIN, _thrusters(BASE, scale_plus=1.001), "thrusters.scale_plus"),
    (TRAIN, _thrusters(BASE, misalignment_minus_rad=1e-4), "thrusters.misalignment_minus_rad"),
    (TRAIN, _thrusters(BASE, propellant_kg=999.0), "thrusters.propellant_kg"),
    (TRAIN, _thrusters(BASE, min_on_time_s=0.021), "thrusters.min_on_time_s"),
    # the flight hardware spread
    (FLIGHT, _thrusters(FLIGHT_BASE, scale_plus=1.0501), "thrusters.scale_plus"),
    (FLIGHT, _thrusters(FLIGHT_BASE, scale_minus=0.9499), "thrusters.scale_minus"),
    (FLIGHT, _thrusters(FLIGHT_BASE, misalignment_plus_rad=math.radians(0.2501)),
     "thrusters.misalignment_plus_rad"),
    (FLIGHT, _thrusters(FLIGHT_BASE, misalignment_minus_rad=-math.radians(0.2501)),
     "thrusters.misalignment_minus_rad"),
    (FLIGHT, _thrusters(FLIGHT_BASE, propellant_kg=11.999), "thrusters.propellant_kg"),
    (FLIGHT, _thrusters(FLIGHT_BASE, propellant_kg=18.001), "thrusters.propellant_kg"),
    (ALWAYS_FAILING, FLIGHT_BASE, "thrusters.failed_thruster"),
    (FLIGHT, _thrusters(FAILED, failure_altitude_m=999.9), "thrusters.failure_altitude_m"),
    (FLIGHT, _thrusters(FAILED, failure_fraction=0.5001), "thrusters.failure_fraction"),
    (FLIGHT, _thrusters(FLIGHT_BASE, failure_altitude_m=2000.0),  # no failure, yet an altitude
     "thrusters.failure_altitude_m"),
    (FLIGHT, _thrusters(FLIGHT_BASE, failure_fraction=0.2), "thrusters.failure_fraction"),
    (FLIGHT, _thrusters(FLIGHT_BASE, open_delay_s=0.016), "thrusters.open_delay_s"),
    (FLIGHT, _thrusters(FLIGHT_BASE, close_delay_s=0.009), "thrusters.close_delay_s"),
    (FLIGHT, _thrusters(FLIGHT_BASE, on_time_quantum_s=0.003), "thrusters.on_time_quantum_s"),
    (FLIGHT, _thrusters(FLIGHT_BASE, rise_time_constant_s=0.021),
     "thrusters.rise_time_constant_s"),
    (FLIGHT, _thrusters(FLIGHT_BASE, tail_time_constant_s=0.029),
     "thrusters.tail_time_constant_s"),
    # flight v2: the minimum on-time's range, the vertical wind band, the navigation conditions
    (V2, replace(V2_BASE, thrusters=replace(V2_BASE.thrusters, min_on_time_s=0.0499)),
     "thrusters.min_on_time_s"),
    (V2, replace(V2_BASE, prior_error_m=None), "prior_error_m"),
    (V2, replace(V2_BASE, prior_error_m=3000.001), "prior_error_m"),
    (FLIGHT, replace(FLIGHT_BASE, prior_error_m=10.0), "prior_error_m"),
    (V2, replace(V2_BASE, vertical_wind=None), "vertical_wind"),
    (FLIGHT, replace(FLIGHT_BASE, vertical_wind=V2_BASE.vertical_wind), "vertical_wind"),
    # the draw's 10 m/s is the validator's bound: a narrower draw's
    (replace(V2, vertical_wind=replace(V2.vertical_wind, speed_m_s=(0.0, 5.0))),
     _vertical(speed_m_s=5.001), "vertical_wind.speed_m_s"),
    (V2, _vertical(bottom_m=1.0), "vertical_wind.bottom_m"),
    (V2, _vertical(top_m=1999.0), "vertical_wind.top_m"),
    (V2, _vertical(ramp_m=199.0), "vertical_wind.ramp_m"),
    (V2, replace(V2_BASE, navigation=None), "navigation"),
    (V2, _navigation(map_tie_bias_m=45.001), "navigation.map_tie_bias_m"),
    (V2, _navigation(first_fix_delay_s=6.001), "navigation.first_fix_delay_s"),
    (V2, _navigation(trn_sigma_m=12.1), "navigation.trn_sigma_m"),
    (V2, _navigation(trn_correlation_time_s=31.0), "navigation.trn_correlation_time_s"),
    (V2, _navigation(fix_max_off_nadir_rad=0.8), "navigation.fix_max_off_nadir_rad"),
    (V2, _navigation(fix_max_rate_rad_s=0.9), "navigation.fix_max_rate_rad_s"),
    (V2, _navigation(radar_lock_altitude_m=6000.0), "navigation.radar_lock_altitude_m"),
    (V2, _navigation(radar_velocity_m_s=0.2), "navigation.radar_velocity_m_s"),
    (V2, _navigation(altitude_fraction=0.03), "navigation.altitude_fraction"),
]


@pytest.mark.parametrize("randomization, conditions, name", JUST_OUTSIDE,
                         ids=[f"{k}-{case[2]}" for k, case in enumerate(JUST_OUTSIDE)])
def test_just_outside_each_bound_names_the_field(randomization, conditions, name):
    assert randomization.outside(conditions) == (name,)


def test_every_field_class_is_tested():
    assert {name for _, _, name in JUST_OUTSIDE} == set(OUTSIDE_FIELDS)


def test_bounds_are_inclusive_with_round_off_tolerance_only():
    assert TRAIN.outside(_with(BASE, offset_m=900.0, wind_m_s=-15.0)) == ()
    assert TRAIN.outside(_with(BASE, offset_m=900.0 * (1 + 1e-12))) == ()
    assert TRAIN.outside(_with(BASE, offset_m=900.0 * (1 + 1e-8))) == ("offset_m",)
    assert PAPER.outside(Conditions(offset_m=500.0, dispersion=Dispersion(1.0 + 1e-13))) == ()
    assert PAPER.outside(Conditions(offset_m=500.0, dispersion=Dispersion(1.0 + 1e-6))) == (
        "dispersion.density",)
    # a sinusoid's phase is drawn in [-pi, pi): the bound itself is round-off
    assert TRAIN.outside(replace(BASE, turbulence=Sinusoid(1.0, 2.0, math.pi))) == ()
    # a failure with the spread's bounds exactly
    assert FLIGHT.outside(_thrusters(FAILED, failure_altitude_m=6000.0,
                                     failure_fraction=0.5)) == ()


def test_several_fields_are_named_in_the_record_order():
    c = _with(_thrusters(BASE, propellant_kg=15.0), dispersion={"isp": 1.03},
              wind_m_s=20.0, offset_m=1000.0)
    assert TRAIN.outside(c) == ("offset_m", "wind_m_s", "dispersion.isp",
                                "thrusters.propellant_kg")


def test_shipped_suites_against_the_train_preset():
    paper = load_suite("paper").episodes
    assert [TRAIN.outside(c) for c in paper] == [()] * 9 + [("wind_m_s",), ("gust.speed_m_s",)]
    ood = load_suite("ood").episodes
    assert all(TRAIN.outside(c) == ("wind_m_s",) for c in ood[0::2])
    assert all(TRAIN.outside(c) == ("offset_m",) for c in ood[1::2])
    assert all(TRAIN.outside(c) == () for c in load_suite("nominal").episodes)


def test_the_wide_preset_holds_every_drawn_ideal_suite_and_only_them():
    wide = PRESETS["wide"]
    for name in ("paper", "nominal", "train-heldout", "stress", "ood"):
        suite = _suite(load_suite(name).episodes)
        d = training_distribution(_spec("wide"), suite)
        assert d["in_distribution"] is True and d["trained_on"] == "wide", name
    # a little past its ranges is outside; the flight suite's thruster conditions are too
    assert wide.outside(_with(BASE, offset_m=1501.0)) == ("offset_m",)
    assert wide.outside(_with(BASE, wind_m_s=-26.5)) == ("wind_m_s",)
    assert wide.outside(_gust(speed_m_s=25.5)) == ("gust.speed_m_s",)
    assert "thrusters.propellant_kg" in wide.outside(load_suite("flight-heldout").episodes[0])


# --- env settings -------------------------------------------------------------------------
def test_env_settings_the_agent_was_not_trained_with_are_named():
    trained = {"control_rate_hz": 5.0, "observe_wind": False, "reward_weights": None,
               "navigation_noise": None, "thrusters": "ideal", "navigation": "truth"}
    assert env_outside(trained, trained) == {}
    assert env_outside(trained, {**trained, **FLIGHT_ENV}) == {
        "thrusters": {"trained": "ideal", "flown": "pulsed"},
        "navigation": {"trained": "truth", "flown": "flight"}}
    # not a distribution matter: the control rate (the agent flies at its own), the scoring
    assert env_outside(trained, {**trained, "control_rate_hz": 10.0, "success_radius_m": 50.0,
                                 "reward_weights": {"miss": 2.0}, "time_limit_s": 150.0}) == {}
    # nor the reward or the lander after the hand-over: an agent trained on the mission flies
    # its own setting's suite, scored by the paper's reward, inside its distribution
    assert env_outside({**trained, "reward": "mission"}, {
        **trained, "powered_descent": {"divert_acceleration_m_s2": 1.0}}) == {}
    # the world and what the agent observes are
    noisy = env_outside(trained, {**trained, "navigation_noise": {"position_m": 5.0}})
    assert list(noisy) == ["navigation_noise"] and noisy["navigation_noise"]["flown"][
        "position_m"] == 5.0
    assert list(env_outside(trained, {**trained, "canopy_altitude_m": 7000.0})) == [
        "canopy_altitude_m"]
    assert list(env_outside(trained, {**trained, "observe_wind": True})) == ["observe_wind"]
    # the navigation sensors count where a flight navigation flies; the truth takes none
    sensors = {"navigation_sensors": {"fix_position_m": 30.0}}
    with pytest.raises(ValueError, match="^navigation_sensors applies to navigation in "):
        env_outside(trained, {**trained, **sensors})
    for env in (FLIGHT_ENV, FLIGHT_V2_SETTINGS):
        flight = {**trained, **env}
        assert list(env_outside(flight, {**flight, **sensors})) == ["navigation_sensors"]


# --- per agent and suite ------------------------------------------------------------------
def _spec(trained_on, **trained_env) -> PolicySpec:
    env = {"control_rate_hz": 5.0, **trained_env}
    return PolicySpec("agent", "learned", "run", dict(env), "", trained_on, dict(env))


def _suite(episodes: list[Conditions], env: dict | None = None) -> Suite:
    return Suite("hand", episodes, [str(i) for i in range(len(episodes))], env=env or {})


def test_training_distribution_counts_episodes_and_fields():
    suite = _suite([BASE, _with(BASE, wind_m_s=20.0), _with(BASE, wind_m_s=-20.0,
                                                            offset_m=1000.0), SINE])
    d = training_distribution(_spec("train"), suite)
    assert d["in_distribution"] is False and d["trained_on"] == "train"
    assert (d["episodes"], d["episodes_outside"], d["conditions_outside"]) == (4, 2, 2)
    assert d["fields"] == {"offset_m": 1, "wind_m_s": 2} and d["env_settings"] == {}
    assert d["reason"] == ("out: 2 of 4 episodes; 2 of 4 episodes' conditions outside train "
                           "(offset_m 1, wind_m_s 2)")
    inside = training_distribution(_spec("train"), _suite([BASE, SINE]))
    assert inside["in_distribution"] is True and inside["episodes_outside"] == 0
    assert inside["reason"] == ("in: all 2 episodes inside train, flown with its training env "
                                "settings")
    assert training_distribution(PolicySpec("pd", "baseline", "pd"), suite) is None


def test_training_on_wider_ranges_brings_the_suites_it_covers_in():
    ood = _suite(load_suite("ood").episodes)
    assert training_distribution(_spec("train"), ood)["episodes_outside"] == 500
    wide = replace(TRAIN, wind_m_s=(0.0, 22.0), offset_m=(0.0, 1500.0))
    d = training_distribution(_spec(wide), ood)
    assert d["in_distribution"] is True and d["trained_on"] == "custom"
    assert d["randomization"]["wind_m_s"] == (0.0, 22.0)


def test_env_settings_put_every_episode_out():
    suite = _suite([FLIGHT_BASE, FAILED], FLIGHT_ENV)
    ideal = _spec("train")
    d = training_distribution(ideal.flown_on(suite.env), suite)
    assert d["episodes_outside"] == 2 and d["conditions_outside"] == 2
    assert set(d["env_settings"]) == {"thrusters", "navigation"}
    assert d["fields"]["thrusters.propellant_kg"] == 2 and d["fields"][
        "thrusters.failed_thruster"] == 1
    # an agent trained on the flight setting flies this suite in distribution
    flight = _spec("flight", **FLIGHT_ENV)
    assert training_distribution(flight.flown_on(suite.env), suite)["in_distribution"] is True
    # and on the ideal env's episodes it flies their task, the ideal thrusters and the true
    # state, not its training hardware: out, by its env settings
    train_suite = _suite([BASE, SINE])
    d = training_distribution(flight.flown_on(train_suite.env), train_suite)
    assert d["in_distribution"] is False and d["episodes_outside"] == 2 and d["fields"] == {}
    assert d["env_settings"] == {"thrusters": {"trained": "pulsed", "flown": "ideal"},
                                 "navigation": {"trained": "flight", "flown": "truth"}}
    # the ideal thruster ignores the thruster conditions: not counted where it flies
    d = training_distribution(ideal, _suite([FLIGHT_BASE]))
    assert d["in_distribution"] is True


def test_shipped_agents_declare_their_training_distribution():
    ppo, sac = resolve_policy("ppo"), resolve_policy("sac")
    assert ppo.trained_on == sac.trained_on == "train"
    assert ppo.trained_env["control_rate_hz"] == 5.0 and sac.trained_env["control_rate_hz"] == 2.5
    heldout = load_suite("train-heldout", 200)
    assert training_distribution(ppo.flown_on(heldout.env), heldout)["in_distribution"] is True
    flight = load_suite("flight-heldout", 100)
    d = training_distribution(sac.flown_on(flight.env), flight)
    assert d["episodes_outside"] == 100 and d["env_settings"] == {
        "thrusters": {"trained": "ideal", "flown": "pulsed"},
        "navigation": {"trained": "truth", "flown": "flight"}}
    assert ppo.flown_on(flight.env).trained_env == ppo.trained_env  # flying leaves it


# --- the summary and the report -------------------------------------------------------------
class Declared:
    """A user's policy that declares its training distribution (no thrust)."""

    trained_on = "train"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(np.atleast_2d(observation)), 1), dtype=np.float32), state


declared = Declared()
undeclared_bad = Declared()
undeclared_bad.trained_on = "nonsense"


def test_summary_and_report_mark_the_declared_policies_only():
    suite = _suite([Conditions(offset_m=300.0), Conditions(offset_m=500.0, wind_m_s=26.0)])
    result = evaluate(["pd", f"{HERE}:declared"], suite, workers=1)
    policies = result.summary["policies"]
    assert policies["pd"]["distribution"] is None and policies["pd"]["trained_on"] is None
    d = policies[f"{HERE}:declared"]["distribution"]
    assert (d["in_distribution"], d["episodes_outside"], d["fields"]) == (False, 1, {
        "wind_m_s": 1})
    json.dumps(result.summary, allow_nan=False)
    md = render_markdown("t", distribution_blocks(list(policies), result.summary))
    assert "Training distribution" in md and "| pd |" not in md
    assert f"| {HERE}:declared | train | **out** | 1 of 2 | wind_m_s (1) |" in md
    assert distribution_blocks(["pd"], {"policies": {"pd": policies["pd"]}}) == []


def test_a_bad_declaration_is_refused_by_name():
    with pytest.raises(ValueError, match="trained_on") as caught:
        resolve_policy(f"{HERE}:undeclared_bad")
    assert f"{HERE}:undeclared_bad" in str(caught.value)
