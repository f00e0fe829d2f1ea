"""The flight setting's laws: the estimator's fix gate and optional canopy
(agents.guidance.WindEstimator), zem_gated, and flight_law's phases (agents.flight.FlightLaw):
the fix detection, the pre-fix limits, the thrust window, the slew limit and the tank."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401
from agents import flight as F
from agents import guidance as G
from agents.baselines import Y_SCALE_M, Z_SCALE_M
from agents.catalogue import make_baseline
from chute_env import FLIGHT_V2_SETTINGS


def _flight_v2_observations(n: int, seed: int = 10_000_000) -> np.ndarray:
    env = gym.make("MarsParachute-v0", **FLIGHT_V2_SETTINGS)
    rows = [env.reset(seed=seed + i)[0] for i in range(n)]
    env.close()
    return np.stack(rows)


def _ideal_observations(n: int) -> np.ndarray:
    env = gym.make("MarsParachute-v0", randomization="train")
    rows = [env.reset(seed=i)[0] for i in range(n)]
    env.close()
    return np.stack(rows)


def _estimators(**options):
    descent = G.Descent()
    return G.WindEstimator(descent, 0.1), G.WindEstimator(descent, 0.1, **options)


def test_the_flight_v2_observation_has_no_canopy():
    """What canopy_optional keys on: flight-v2 reports the canopy's attitude and rate as 0."""
    obs = _flight_v2_observations(3)
    assert np.all(obs[:, 4] == 0.0) and np.all(obs[:, 7] == 0.0)


def test_the_gate_moves_only_the_position_on_a_fix_jump():
    """A 400 m jump of the observed position: the gated estimate takes the new position and
    keeps the velocity, attitude and wind of the estimate without the jump; the ungated one
    pulls its wind estimate by metres per second (what turned zem the wrong way after a fix)."""
    plain, gated = _estimators(fix_gate_m=60.0)
    obs = _ideal_observations(1)
    x = plain.initial(obs)
    thrust = np.zeros(1)
    for _ in range(20):  # settle on the same observation
        x = plain.update(x, thrust, obs)
    jumped = obs.copy()
    jumped[:, 0] += 400.0 / Y_SCALE_M
    calm = gated.update(x, thrust, obs)
    after = gated.update(x, thrust, jumped)
    assert after[0, 0] - calm[0, 0] == pytest.approx(400.0, abs=1e-3)
    np.testing.assert_allclose(after[0, 1:], calm[0, 1:], rtol=0, atol=1e-12)
    ungated = plain.update(x, thrust, jumped)
    assert abs(ungated[0, G.WIND] - calm[0, G.WIND]) > 1.0
    # below the gate the two filters agree exactly
    small = obs.copy()
    small[:, 0] += 30.0 / Y_SCALE_M
    np.testing.assert_array_equal(gated.update(x, thrust, small), plain.update(x, thrust, small))


def test_the_optional_canopy_changes_only_rows_without_one():
    plain, optional = _estimators(canopy_optional=True)
    observed = _ideal_observations(2)
    observed[:, 4], observed[:, 7] = 0.05, 0.01
    blind = observed.copy()
    blind[:, 4] = blind[:, 7] = 0.0
    x = plain.initial(observed) + np.array([1.0, 0.02, 0.3, 0.01, 2.0])
    thrust = np.full(2, 100.0)
    np.testing.assert_array_equal(optional.update(x, thrust, observed),
                                  plain.update(x, thrust, observed))
    # without the canopy: the gain has no canopy columns, and the pair's gain is used
    assert np.all(optional.gain_without_canopy[:, :, 2:] == 0.0)
    assert not np.allclose(optional.gain_without_canopy[:, :, :2], plain.gain[:, :, :2])
    mixed = np.stack([observed[0], blind[1]])
    out = optional.update(x, thrust, mixed)
    np.testing.assert_array_equal(out[0], plain.update(x[:1], thrust[:1], observed[:1])[0])
    assert not np.allclose(out[1], plain.update(x[1:], thrust[1:], blind[1:])[0])


@pytest.mark.parametrize("options", [{"fix_gate_m": 0.0}, {"fix_gate_m": -5.0},
                                     {"fix_gate_m": float("nan")},
                                     {"fix_gate_m": float("inf")}])
def test_a_bad_gate_is_refused(options):
    with pytest.raises(ValueError, match="fix_gate_m"):
        G.WindEstimator(G.Descent(), 0.1, **options)


def test_zem_gated_is_zem_with_the_flight_options():
    law = make_baseline("zem_gated")
    assert isinstance(law, G.GatedZEMGuidance)
    assert law._estimator.fix_gate_m == G.DEFAULT_FIX_GATE_M and law._estimator.canopy_optional
    plain = make_baseline("zem")._estimator
    assert plain.fix_gate_m is None and not plain.canopy_optional


def _fly(law: F.FlightLaw, obs: np.ndarray, steps: int, state=None):
    """Commands [N] of ``steps`` calls on a fixed observation batch (episode start first), the
    thrust the law wanted at each (before its pulse modulation) and the last state."""
    start = np.ones(obs.shape[0], bool) if state is None else np.zeros(obs.shape[0], bool)
    commands, wanted = [], []
    for _ in range(steps):
        action, state = law.predict(obs, state, start)
        start = np.zeros(obs.shape[0], bool)
        commands.append(action[:, 0].astype(float) * law.max_thrust_n)
        wanted.append(_extra(law, state, F.LAST_THRUST))
    return np.array(commands), np.array(wanted), state


def _extra(law: F.FlightLaw, state: np.ndarray, column: int) -> np.ndarray:
    return state[:, law.state_width - law.extra_state + column]


def _far_off(n: int = 1, offset_m: float = 800.0, altitude_m: float = 5000.0) -> np.ndarray:
    obs = _flight_v2_observations(n)
    obs[:, 0] = offset_m / Y_SCALE_M
    obs[:, 1] = 0.0
    obs[:, 2] = (altitude_m - 1000.0) / Z_SCALE_M
    return obs


def one_pulse_kg(law: F.FlightLaw) -> float:
    return law.max_thrust_n * law.control_period_s / (law.isp_s * 9.80665)


def test_the_wanted_thrust_never_steps_faster_than_the_slew_limit():
    law = F.FlightLaw(slew_n_s=100.0)
    _, wanted, _ = _fly(law, _far_off(2), 30)
    steps = np.abs(np.diff(np.vstack([np.zeros(2), wanted]), axis=0))
    assert steps.max() <= 100.0 * law.control_period_s + 1e-6
    assert np.abs(wanted[-1]).min() > 250.0  # it does ramp up


def test_pulses_are_whole_periods_whose_mean_is_the_wanted_thrust():
    """The minimum on-time of flight-v2's thrusters (50-100 ms of a 100 ms period) makes a
    partial pulse a step of up to the full thrust: the law fires whole periods or none, their
    running mean the thrust it wants (first-order pulse-density modulation)."""
    law = F.FlightLaw(prefix_thrust_n=180.0, slew_n_s=1e6, prefix_propellant_kg=100.0)
    commands, wanted, _ = _fly(law, _far_off(), 50)
    assert set(np.round(np.abs(commands[:, 0]), 3)) <= {0.0, 500.0}
    assert np.all(np.abs(wanted) == pytest.approx(180.0, rel=1e-9))
    # the residue stays within half a pulse: the sums agree to within one pulse
    assert np.all(np.abs(np.cumsum(commands - wanted)) <= 0.5 * law.max_thrust_n + 1e-6)
    smooth, smooth_wanted, _ = _fly(F.FlightLaw(prefix_thrust_n=180.0, slew_n_s=1e6,
                                                prefix_propellant_kg=100.0,
                                                pulse_density=False), _far_off(), 5)
    np.testing.assert_allclose(smooth, smooth_wanted, rtol=1e-6)


def test_before_the_fix_the_law_keeps_within_its_prefix_limits():
    law = F.FlightLaw(prefix_thrust_n=200.0, prefix_propellant_kg=0.5, slew_n_s=1e6)
    _, wanted, state = _fly(law, _far_off(), 300)
    assert np.abs(wanted).max() == pytest.approx(200.0, rel=1e-6)
    # it stops once its pre-fix allowance is spent (within one pulse's burn)
    assert 0.5 <= _extra(law, state, F.FUEL)[0] <= 0.5 + one_pulse_kg(law) + 1e-9
    assert wanted[-1, 0] == 0.0


def test_a_position_jump_marks_the_fix_and_full_thrust_follows():
    law = F.FlightLaw(prefix_thrust_n=100.0, slew_n_s=1e6)
    obs = _far_off()
    _, wanted, state = _fly(law, obs, 5)
    assert _extra(law, state, F.FIXED)[0] == 0.0 and np.abs(wanted).max() <= 100.0 + 1e-6
    jumped = obs.copy()
    jumped[:, 0] += 500.0 / Y_SCALE_M  # the fix: 1.3 km off the target
    commands, wanted, state = _fly(law, jumped, 3, state)
    assert _extra(law, state, F.FIXED)[0] == 1.0
    assert np.all(wanted[1:] == pytest.approx(-law.max_thrust_n, rel=1e-9))
    assert np.all(commands[1:] == pytest.approx(-law.max_thrust_n, rel=1e-6))
    # and below the fallback altitude the fix is taken as come, jump or not
    low = _far_off(altitude_m=law.fix_altitude_m - law.fix_fallback_m - 100.0)
    _, _, state = _fly(law, low, 1)
    assert _extra(law, state, F.FIXED)[0] == 1.0


def test_the_window_closes_before_the_handover():
    law = F.FlightLaw(coast_s=5.0, taper_s=10.0, slew_n_s=1e6)
    assert law.window(np.array([20.0, 15.0, 10.0, 5.0, 1.0])).tolist() == [1.0, 1.0, 0.5, 0.0,
                                                                          0.0]
    near = _far_off(altitude_m=1150.0)  # about 2 s above the hand-over: inside the coast
    commands, wanted, _ = _fly(law, near, 3)
    assert np.all(commands == 0.0) and np.all(wanted == 0.0)


def test_the_coast_keeps_its_floor_of_authority():
    law = F.FlightLaw(coast_s=5.0, taper_s=10.0, coast_floor=0.2, slew_n_s=1e6)
    np.testing.assert_allclose(law.window(np.array([20.0, 10.0, 5.0, 1.0])),
                               [1.0, 0.6, 0.2, 0.2])
    # a row held open has the whole window
    np.testing.assert_allclose(law.window(np.array([5.0, 1.0]), np.array([True, False])),
                               [1.0, 0.2])
    _, wanted, _ = _fly(law, _far_off(altitude_m=1150.0), 3)  # inside the coast, 800 m off
    assert np.all(np.abs(wanted[1:]) > 0.0) and np.abs(wanted).max() <= 0.2 * 500.0 + 1e-6


def test_a_predicted_miss_in_the_band_holds_the_window_open():
    """Inside the coast (about 2 s above the hand-over): 120 m off, beyond coast_miss_m (60 m)
    and within coast_miss_max_m (200 m), the window stays open and the law thrusts; 20 m off
    (inside the radius) and 800 m off (out of reach: the lander's divert takes it) it coasts;
    with no upper bound the 800 m row thrusts in full, and with coast_miss_m=inf none does
    (the window alone)."""
    def at(offset_m: float) -> np.ndarray:
        return _far_off(altitude_m=1150.0, offset_m=offset_m)

    law = F.FlightLaw(slew_n_s=1e6)
    assert (law.coast_miss_m, law.coast_miss_max_m) == (60.0, 200.0)
    _, wanted, _ = _fly(law, at(120.0), 3)
    assert np.all(wanted[1:] < -1.0)
    for offset_m in (20.0, 800.0):
        commands, wanted, _ = _fly(law, at(offset_m), 3)
        assert np.all(commands == 0.0) and np.all(wanted == 0.0)
    _, wanted, _ = _fly(F.FlightLaw(coast_miss_max_m=math.inf, slew_n_s=1e6), at(800.0), 3)
    assert np.all(wanted[1:] == pytest.approx(-law.max_thrust_n, rel=1e-9))
    commands, wanted, _ = _fly(F.FlightLaw(coast_miss_m=math.inf, slew_n_s=1e6), at(120.0), 3)
    assert np.all(commands == 0.0) and np.all(wanted == 0.0)


def test_the_mission_law_holds_the_window_open_only_beyond_the_divert():
    """flight_law_mission is flight_law with a window closing earlier (a coast from 12 s to
    go, not 6 s) and held open for a predicted miss beyond 800 m only (the lander's divert
    reaches ~610 m from rest): inside the coast, 120 m off it coasts where flight_law thrusts,
    and 1000 m off it thrusts in full where flight_law coasts; an explicit coast_miss_m still
    holds, and the catalogue builds it for a suite's env as it builds flight_law."""
    from agents.catalogue import baseline_for
    from chute_env.mission import PoweredDescent, least_miss_m

    def at(offset_m: float) -> np.ndarray:
        return _far_off(altitude_m=1150.0, offset_m=offset_m)

    law, flight = F.MissionFlightLaw(slew_n_s=1e6), F.FlightLaw(slew_n_s=1e6)
    assert law.coast_miss_m == 800.0 and law.coast_miss_max_m == math.inf
    # its window tapers from 17 s to go to a coast at 12 s; flight_law's from 16 s to 6 s
    to_go_s = np.array([20.0, 17.0, 14.0, 12.0, 8.0, 6.0])
    assert law.window(to_go_s) == pytest.approx([1.0, 1.0, 0.4, 0.0, 0.0, 0.0])
    assert flight.window(to_go_s) == pytest.approx([1.0, 1.0, 0.8, 0.6, 0.2, 0.0])
    descent = PoweredDescent()  # 800 m from rest is beyond the divert, 600 m is not
    assert least_miss_m(800.0, 0.0, descent.divert_time_s,
                        descent.lateral_acceleration_m_s2) > descent.pinpoint_radius_m
    assert least_miss_m(600.0, 0.0, descent.divert_time_s,
                        descent.lateral_acceleration_m_s2) == 0.0
    commands, wanted, _ = _fly(law, at(120.0), 3)
    assert np.all(commands == 0.0) and np.all(wanted == 0.0)
    _, wanted, _ = _fly(flight, at(120.0), 3)
    assert np.all(wanted[1:] < -1.0)
    _, wanted, _ = _fly(law, at(1000.0), 3)
    assert np.all(wanted[1:] == pytest.approx(-law.max_thrust_n, rel=1e-9))
    commands, wanted, _ = _fly(flight, at(1000.0), 3)
    assert np.all(commands == 0.0) and np.all(wanted == 0.0)
    _, wanted, _ = _fly(F.MissionFlightLaw(coast_miss_m=60.0, slew_n_s=1e6), at(120.0), 3)
    assert np.all(wanted[1:] < -1.0)
    env = {"navigation": "flight-v2", "thrusters": "pulsed", "control_rate_hz": 5.0}
    mission_law, flight_law = (baseline_for(name, env) for name in ("flight_law_mission",
                                                                    "flight_law"))
    assert type(mission_law) is F.MissionFlightLaw and mission_law.coast_miss_m == 800.0
    for field in ("control_period_s", "pulse_density", "max_thrust_n", "fix_altitude_m"):
        assert getattr(mission_law, field) == getattr(flight_law, field)


def test_no_thrust_past_the_tank():
    law = F.FlightLaw(tank_kg=1.0, reserve_kg=0.2, slew_n_s=1e6, prefix_propellant_kg=10.0)
    obs = _far_off()
    obs[:, 2] = (3000.0 - 1000.0) / Z_SCALE_M  # after the fix: full thrust
    commands, _, state = _fly(law, obs, 400)
    assert _extra(law, state, F.FUEL)[0] <= 0.8 + one_pulse_kg(law) + 1e-9
    assert commands[-1, 0] == 0.0


@pytest.mark.parametrize("field, value", [
    ("prior_weight", -0.1), ("prefix_thrust_n", float("nan")), ("prefix_propellant_kg", -1.0),
    ("coast_s", float("inf")), ("taper_s", -2.0), ("reserve_kg", float("nan")),
    ("slew_n_s", 0.0), ("slew_n_s", float("nan")), ("altitude_gain", 0.0),
    ("altitude_gain", 1.5), ("divert_gain", 0.0), ("tank_kg", -3.0), ("isp_s", float("inf")),
    ("fix_altitude_m", 0.0), ("fix_fallback_m", -1.0), ("fix_gate_m", 0.0),
    ("coast_floor", -0.1), ("coast_floor", 1.5), ("coast_floor", float("nan")),
    ("coast_miss_m", 0.0), ("coast_miss_m", float("nan")), ("coast_miss_m", -5.0),
    ("coast_miss_max_m", 0.0), ("coast_miss_max_m", float("-inf"))])
def test_bad_arguments_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        F.FlightLaw(**{field: value})


@pytest.mark.slow
def test_whole_period_pulses_keep_the_payload_fit_for_separation():
    """On 48 validation episodes of flight-v2, the pulse-density modulation raises flight_law's
    mission success by at least 10 points over the thrusters' own PWM (measured: 77.1 % against
    54.2 %, the difference in separation safety) and leaves its success within 5 points (54.2 %
    both)."""
    from train.tune_law import score

    pulses = score(F.FlightLaw(), "flight-v2", 10_000_000, 48)
    pwm = score(F.FlightLaw(pulse_density=False), "flight-v2", 10_000_000, 48)
    assert pulses["mission_success"] - pwm["mission_success"] >= 0.10
    assert abs(pulses["success"] - pwm["success"]) <= 0.05


def test_the_tuning_ranks_by_the_smallest_margin_over_the_pid(monkeypatch, capsys):
    from train import tune_law

    monkeypatch.setattr(tune_law, "GRID", {"coast_s": (3.0, 6.0)})
    tune_law.main(["--episodes", "3"])
    printed = capsys.readouterr().out
    assert "2 configurations x 2 settings x 3 validation episodes" in printed
    assert "[pid] flight-v2: success" in printed and "best: [" in printed
    assert tune_law.configurations({"a": (1, 2), "b": (3,)}) == [{"a": 1, "b": 3},
                                                                 {"a": 2, "b": 3}]


def test_the_tuning_flies_candidates_with_paired_intervals(capsys):
    from train import tune_law

    tune_law.main(["--episodes", "2", "--candidates", '[{}, {"coast_miss_m": 100.0}]'])
    printed = capsys.readouterr().out
    assert "2 configurations x 2 settings x 2 validation episodes" in printed
    assert "flight-v2 success" in printed and "smallest low" in printed and "best: [" in printed


@pytest.mark.parametrize("text", ["x", "{}", "[]", "[1]", '[{"bogus": 1}]',
                                  '[{"coast_floor": 2.0}]'])
def test_the_tuning_refuses_bad_candidates(text, refused):
    from train import tune_law

    assert "--candidates" in refused(tune_law.main, ["--episodes", "2", "--candidates", text])


@pytest.mark.parametrize("episodes", ["0", "-3", "20000", "x", "1.5", "1_0"])
def test_the_tuning_refuses_a_bad_count(episodes, refused):
    from train import tune_law

    assert "--episodes" in refused(tune_law.main, ["--episodes", episodes])


def test_the_law_is_built_for_the_hardware_of_the_env_it_flies():
    from agents.catalogue import baseline_for
    from eval.suites import FLIGHT_V2_ENV

    ideal = baseline_for("flight_law", {})
    assert ideal.fix_altitude_m == math.inf and not ideal.pulse_density
    flight = baseline_for("flight_law", FLIGHT_V2_ENV)
    assert flight.fix_altitude_m == F.FIX_ALTITUDE_M and flight.pulse_density
    early = baseline_for("flight_law", {**FLIGHT_V2_ENV, "navigation_sensors": {
        "fix_below_altitude_m": 6000.0}, "vehicle": {"thrusters": {"max_thrust_n": 750.0}}})
    assert early.fix_altitude_m == 6000.0 and early.max_thrust_n == 750.0
    assert baseline_for("pid", {"vehicle": {"thrusters": {"max_thrust_n": 750.0}}}
                        ).max_thrust_n == 750.0
    # with the truth there is no fix to wait for: full thrust from the start
    _, wanted, state = _fly(ideal, _far_off(), 3)
    assert _extra(ideal, state, F.FIXED)[0] == 1.0


@pytest.mark.parametrize("kwargs, field", [
    ({"plan_step_s": 1e6}, "plan_step_s"), ({"plan_step_s": float("inf")}, "plan_step_s"),
    ({"plan_step_s": -1.0}, "plan_step_s"), ({"plan_step_s": 0.05}, "plan_step_s"),
    ({"control_period_s": 1e-9}, "control_period_s"),
    ({"control_period_s": float("nan")}, "control_period_s"),
    ({"vehicle": "mpf"}, "vehicle"), ({"vehicle": {"parachute": {}}}, "vehicle"),
    ({"noise": 5}, "noise"), ({"handover_altitude_m": -1.0}, "handover_altitude_m"),
    ({"handover_altitude_m": 1e6}, "handover_altitude_m")])
@pytest.mark.parametrize("law", [F.FlightLaw, G.GatedZEMGuidance, G.MPCGuidance])
def test_bad_construction_is_refused_by_name_before_any_long_work(law, kwargs, field):
    with pytest.raises(ValueError, match=field):
        law(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    ({"pulse_density": "no"}, "pulse_density"), ({"pulse_density": 1}, "pulse_density"),
    ({"reserve_kg": 20.0, "tank_kg": 12.0}, "reserve_kg"),
    ({"coast_miss_m": 100.0, "coast_miss_max_m": 50.0}, "coast_miss_max_m"),
    ({"coast_miss_m": 100.0, "coast_miss_max_m": 100.0}, "coast_miss_max_m")])
def test_flight_laws_own_arguments_are_checked_together(kwargs, field):
    with pytest.raises(ValueError, match=field):
        F.FlightLaw(**kwargs)


@pytest.mark.parametrize("name, env_kwargs, field", [
    ("flight_law", {"control_rate_hz": 0}, "control_rate_hz"),
    ("zem_gated", {"control_rate_hz": -5.0}, "control_rate_hz"),
    ("flight_law", {"control_rate_hz": "10"}, "control_rate_hz"),
    ("flight_law", None, "env_kwargs"), ("zem_gated", [], "env_kwargs"),
    ("flight_law", "x", "env_kwargs"), (None, {}, "name")])
def test_baseline_for_refuses_bad_input_by_name(name, env_kwargs, field):
    from agents.catalogue import baseline_for

    with pytest.raises(ValueError, match=field):
        baseline_for(name, env_kwargs)


HOSTILE = ["abc", None, 2 + 0j, [1.0], {}, np.array([1.0, 2.0])]


@pytest.mark.parametrize("value", HOSTILE, ids=repr)
@pytest.mark.parametrize("law, field", [
    (F.FlightLaw, "prior_weight"), (F.FlightLaw, "coast_s"), (F.FlightLaw, "tank_kg"),
    (F.FlightLaw, "altitude_gain"), (F.FlightLaw, "slew_n_s"), (F.FlightLaw, "fix_altitude_m"),
    (F.FlightLaw, "fix_gate_m"), (F.FlightLaw, "max_thrust_n"), (G.ZEMGuidance, "gain"),
    (G.ZEMGuidance, "plan_step_s"), (G.MPCGuidance, "miss_target_m"),
    (G.MPCGuidance, "miss_funnel_m_per_s"), (G.EstimatorPD, "omega_rad_s"),
    (G.EstimatorPD, "zeta"), (G.EstimatorPD, "control_period_s"),
    (G.GatedZEMGuidance, "handover_altitude_m")])
def test_a_number_of_the_wrong_kind_is_refused_by_name(law, field, value):
    if value is None and (law, field) == (F.FlightLaw, "coast_s"):
        assert law(coast_s=None).coast_s == law.default_coast_s  # None: the class's default
        return
    with pytest.raises(ValueError, match=field):
        law(**{field: value})


@pytest.mark.parametrize("kwargs, field", [
    ({"miss_target_m": float("inf")}, "miss_target_m"),
    ({"miss_funnel_m_per_s": float("inf")}, "miss_funnel_m_per_s"),
    ({"miss_funnel_m_per_s": 1e308}, "miss_funnel_m_per_s"), ({"plan_step_s": "1"}, "plan_step_s")])
def test_the_mpc_refuses_a_radius_its_lp_cannot_hold(kwargs, field):
    with pytest.raises(ValueError, match=field):
        G.MPCGuidance(**kwargs)


@pytest.mark.parametrize("env_kwargs, field", [
    ({"control_rate_hz": None}, "control_rate_hz"),
    ({"navigation": "flight-v2", "navigation_sensors": {"fix_below_altitude_m": "x"}},
     "fix_below_altitude_m"),
    ({"vehicle": {"thrusters": {"max_thrust_n": "big"}}}, "max_thrust_n")])
def test_baseline_for_names_a_bad_hardware_number(env_kwargs, field):
    from agents.catalogue import baseline_for

    with pytest.raises(ValueError, match=field):
        baseline_for("flight_law", env_kwargs)
