"""The flight setting v2: its navigation, vertical wind, thrusters and random streams."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import chute_env
from chute_env.conditions import (
    FLIGHT_V2_SETTINGS,
    PRESETS,
    Conditions,
    NavigationSpread,
    draw_conditions,
)
from chute_env.hardware import NavigationConditions
from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.physics import navigation as N
from chute_env.wind import VerticalWind, WindField

V2 = PRESETS["flight-v2"]
ZERO = np.zeros(1, np.float32)


def fly(conditions: Conditions | None = None, seed: int = 0, action=ZERO, **settings):
    """One episode of flight v2 at constant ``action``: per step (t, obs, navigation error,
    fixes, skipped fixes) and the final info."""
    env = gym.make("MarsParachute-v0", **{**FLIGHT_V2_SETTINGS, **settings})
    options = None if conditions is None else conditions.to_dict()
    obs, info = env.reset(seed=seed, options=options)
    nav = env.unwrapped.core.nav[0]
    steps = []
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(action)
        steps.append((info["t_s"], obs.copy(), info["navigation_error"].copy(),
                      nav[N.FIXES], nav[N.SKIPPED_FIXES], info["state"]["z_m"][2]))
        done = terminated or truncated
    return steps, info


def v2_conditions(seed: int = 5, **navigation) -> Conditions:
    c = draw_conditions(np.random.default_rng(seed), V2)
    return replace(c, navigation=replace(c.navigation, **navigation))


def test_v2_fields_come_from_their_own_stream():
    """Adding v2's navigation to the flight preset leaves every v1 field of the draw as it was:
    the v1 -> v2 deltas are paired."""
    with_navigation = replace(PRESETS["flight"], navigation=NavigationSpread(15.0, (2.0, 6.0)))
    for seed in range(20):
        v1 = draw_conditions(np.random.default_rng(seed), PRESETS["flight"])
        v2 = draw_conditions(np.random.default_rng(seed), with_navigation)
        assert v2.navigation is not None and v1.navigation is None
        assert replace(v2, navigation=None) == v1


def test_v2_fields_are_the_same_with_and_without_the_delivery():
    """The ladder's last rung (the consistent delivery) changes only the offset and the prior."""
    independent = replace(V2, delivery=None, offset_m=(0.0, 900.0))
    for seed in range(20):
        a = draw_conditions(np.random.default_rng(seed), V2)
        b = draw_conditions(np.random.default_rng(seed), independent)
        assert (a.vertical_wind, a.navigation, a.thrusters) == (b.vertical_wind, b.navigation,
                                                                b.thrusters)
        assert replace(a, offset_m=0.0, prior_error_m=None) == replace(b, offset_m=0.0)


def test_same_seed_same_episode():
    first, info_a = fly(seed=11)
    second, info_b = fly(seed=11)
    assert len(first) == len(second)
    for a, b in zip(first, second):
        assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2], equal_nan=True)
    assert info_a["miss_distance_m"] == info_b["miss_distance_m"]


def test_canopy_is_not_observed_unless_asked_for():
    steps, _ = fly(seed=1)
    obs = np.array([s[1] for s in steps])
    errors = np.array([s[2] for s in steps])
    assert np.all(obs[:, N.CANOPY_ATTITUDE] == 0.0) and np.all(obs[:, N.CANOPY_RATE] == 0.0)
    assert np.all(np.isnan(errors[:, [N.CANOPY_ATTITUDE, N.CANOPY_RATE]]))
    assert np.all(np.isfinite(np.delete(errors, [N.CANOPY_ATTITUDE, N.CANOPY_RATE], axis=1)))
    seen, _ = fly(seed=1, observe_canopy=True)
    assert np.any(np.array([s[1] for s in seen])[:, N.CANOPY_RATE] != 0.0)


def test_first_fix_comes_its_delay_after_the_trn_start_altitude():
    delay_s = 5.0
    steps, _ = fly(v2_conditions(first_fix_delay_s=delay_s))
    below = next(t for t, *_, z in steps if z <= 4200.0)
    first_fix = next(t for t, _, _, fixes, *_ in steps if fixes > 0)
    assert first_fix == pytest.approx(below + delay_s, abs=0.1 + 1e-9)


def test_a_swinging_camera_gets_no_fix():
    """Fix validity: with a 0 deg off-nadir limit every due fix is skipped, so the solution
    keeps the prior's error to the end; with the LVS limits the fixes are fused."""
    never = v2_conditions(fix_max_off_nadir_rad=0.0)
    steps, _ = fly(never)
    assert steps[-1][3] == 0 and steps[-1][4] > 30
    assert abs(steps[-1][2][0]) > 100.0  # the prior's error (1 km 1-sigma) was never corrected
    steps, _ = fly(v2_conditions())
    assert steps[-1][3] > 30 and steps[-1][4] == 0


def test_the_map_tie_bias_is_what_remains():
    """With a quiet TRN the hand-over knowledge error is the episode's map-tie bias."""
    steps, _ = fly(v2_conditions(map_tie_bias_m=40.0, trn_sigma_m=0.5))
    assert steps[-1][2][0] == pytest.approx(-40.0, abs=2.0)  # the solution follows the map


def test_radar_velocity_and_altitude_noise_proportional_to_range():
    steps, _ = fly(v2_conditions())
    errors = np.array([s[2] for s in steps])
    z = np.array([s[5] for s in steps])
    assert np.max(np.abs(errors[:, 1])) < 0.5  # the radar's 0.1 m/s bounds the velocity error
    high, low = errors[z > 4000.0, 2], errors[z < 2000.0, 2]
    # 2 % of the range: about 90 m at 4.5 km and 30 m at 1.5 km (1-sigma)
    assert 50.0 < np.std(high) < 150.0 and 15.0 < np.std(low) < 50.0
    no_radar, _ = fly(v2_conditions(radar_lock_altitude_m=0.0))
    assert np.std(np.array([s[2] for s in no_radar])[:, 2]) < 10.0  # the inertial 5 m


def test_vertical_wind_band_and_its_effect_on_the_descent():
    w, _ = WindField(vertical=VerticalWind(8.0, 4000.0, 1000.0, 500.0)).build(None, 0.0, 7000.0)
    assert kernel.vertical_wind_speed(w, 2500.0) == 8.0
    assert kernel.vertical_wind_speed(w, 1250.0) == pytest.approx(4.0)
    assert kernel.vertical_wind_speed(w, 4500.0) == 0.0
    assert w[L.UPDRAFT_SPEED] == 8.0
    calm = replace(draw_conditions(np.random.default_rng(2), V2),
                   vertical_wind=VerticalWind(0.0, 0.0, 0.0, 0.0))
    times = {}
    for speed in (-10.0, 0.0, 10.0):
        c = replace(calm, vertical_wind=VerticalWind(speed, 7000.0, 0.0, 0.0))
        times[speed] = fly(c)[1]["descent_time_s"]
    assert times[10.0] > times[0.0] * 1.1 > times[-10.0] * 1.2  # an updraft slows the descent


def test_v2_draws_min_on_time_and_isp_in_the_class_ranges():
    env = gym.make("MarsParachute-v0", **FLIGHT_V2_SETTINGS)
    on_times, isp = [], []
    for seed in range(40):
        _, info = env.reset(seed=seed)
        on_times.append(info["conditions"]["thrusters"]["min_on_time_s"])
        isp.append(217.5 * info["conditions"]["dispersion"]["isp"])
    assert 0.050 <= min(on_times) and max(on_times) <= 0.100
    assert 215.0 - 1e-9 <= min(isp) and max(isp) <= 220.0 + 1e-9
    assert env.unwrapped.vehicle.thrusters.isp_s == 217.5


@pytest.mark.parametrize("settings, message", [
    ({"observe_canopy": True, "navigation": "flight", "randomization": "flight"},
     "observe_canopy applies"),
    ({"navigation": "flight"}, "navigation='flight-v2'"),
    ({"observe_canopy": 1}, "observe_canopy must be True or False"),
])
def test_settings_that_do_not_go_together_are_refused(settings, message):
    with pytest.raises(ValueError, match=message):
        gym.make("MarsParachute-v0", **{**FLIGHT_V2_SETTINGS, **settings})


def test_flight_v2_conditions_need_flight_v2_navigation():
    env = gym.make("MarsParachute-v0", **chute_env.FLIGHT_SETTINGS)
    with pytest.raises(ValueError, match="conditions.navigation is flight-v2's"):
        env.reset(seed=0, options={"navigation": {}})


@pytest.mark.parametrize("field, value", [("trn_sigma_m", -1.0), ("map_tie_bias_m", 501.0),
                                          ("trn_correlation_time_s", 0.0),
                                          ("altitude_fraction", float("nan"))])
def test_navigation_conditions_out_of_range_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"navigation.{field}"):
        Conditions.from_dict({"navigation": {field: value}})
    assert NavigationConditions().trn_sigma_m > 0


@pytest.mark.slow
def test_handover_knowledge_error_lies_in_the_published_band():
    """The statistic the defaults match: the 99th percentile of |lateral knowledge error| at
    the hand-over, on validation episodes with no thrust, within 33-60 m (Mars 2020's best
    pre-landing estimate and its TRN error budget)."""
    env = gym.make_vec("MarsParachute-v0", num_envs=50, **FLIGHT_V2_SETTINGS)
    errors = []
    for start in range(0, 300, 50):
        env.reset(seed=[10_000_000 + start + i for i in range(50)])
        done = np.zeros(50, bool)
        while not done.all():
            _, _, terminated, truncated, info = env.step(np.zeros((50, 1), np.float32))
            ended = (terminated | truncated) & ~done
            errors += list(np.abs(info["navigation_error"][ended, 0]))
            done |= terminated | truncated
    assert 33.0 <= np.percentile(errors, 99) <= 60.0


def test_a_v1_agent_is_marked_out_of_distribution_on_the_v2_suite():
    """The training-distribution marking names v2's fields (the prior, the vertical wind, the
    navigation) for an agent trained on the v1 flight preset."""
    from eval.api import training_distribution
    from eval.policies import resolve_policy
    from eval.suites import load_suite

    suite = load_suite("flight-heldout-v2", 20)
    marked = training_distribution(resolve_policy("ppo_flight").flown_on(suite.env), suite)
    assert marked is not None and marked["in_distribution"] is False
    assert {"prior_error_m", "navigation"} <= set(marked["fields"])


def test_the_v2_preset_on_the_truth_navigation_is_pointed_to_the_v2_settings():
    """Its delivery and its navigation conditions both need a flight navigation; the message
    names the one that flies both (following the other's advice was refused next)."""
    with pytest.raises(ValueError, match=r"^randomization with navigation conditions \(e.g. "
                                         r"'flight-v2'\) needs navigation='flight-v2'"):
        gym.make("MarsParachute-v0", randomization="flight-v2")
    with pytest.raises(ValueError, match=r"^randomization with navigation conditions"):
        gym.make("MarsParachute-v0", randomization="flight-v2", navigation="flight")
    gym.make("MarsParachute-v0", **chute_env.FLIGHT_V2_SETTINGS).reset(seed=0)
