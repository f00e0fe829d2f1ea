"""The physics against flight: what Mars missions measured under their parachutes.

Sources (``../shared/REFERENCES.md``): Phoenix separated at ~1 km and ~56 m/s, InSight at
~60 m/s; Mars Pathfinder descended at ~68-70 m/s under the parachute and 58 m/s at retro-rocket
ignition (~98 m); MSL's subsonic parachute force coefficient was 0.636 in flight against 0.615
before it (Cruz et al., JSR 2014); Phoenix's reconstructed density lay 0-8 % below the
prediction; measured descent winds were below 8 m/s at every site but Phoenix (Paton et al.,
Icarus 2018).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import chute_env  # noqa: F401  (registers MarsParachute-v0)
from chute_env.conditions import PRESETS
from eval.suites import load_suite

FLOWN_DESCENT_RATE_M_S = (56.0, 75.0)  # Phoenix ~56, InSight ~60, Pathfinder ~68-70 at ~1 km
PATHFINDER_IGNITION = (98.0, 58.0)  # altitude [m], descent rate [m/s] at retro-rocket ignition
MSL_DRAG_RATIO = 0.636 / 0.615  # subsonic parachute force coefficient, flight / pre-flight
PHOENIX_DENSITY_DEFICIT = 0.08  # reconstructed density up to 8 % below the prediction
MEASURED_WIND_M_S = 8.0  # descent winds at every site but Phoenix


def _still_air_descent_rate_m_s(handover_altitude_m: float) -> float:
    """The payload's descent rate at the hand-over, the nominal vehicle in still air, unthrust."""
    env = gym.make("MarsParachute-v0", randomization="nominal",
                   handover_altitude_m=handover_altitude_m)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        done = terminated or truncated
    assert terminated and not info["numerical_failure"]
    return float(-info["state"]["vz_m_s"][2])


def test_the_descent_rate_at_one_kilometre_is_what_missions_flew():
    rate = _still_air_descent_rate_m_s(1000.0)
    low, high = FLOWN_DESCENT_RATE_M_S
    assert low <= rate <= high
    assert rate == pytest.approx(69.0, abs=0.5)  # Pathfinder's ~68-70 m/s


def test_near_the_ground_the_model_descends_faster_than_pathfinder():
    """A known deviation of the atmosphere model: at Pathfinder's retro-rocket ignition height
    the model descends at about 66 m/s against the 58 m/s flown, 10-20 % faster; documented,
    not tuned away."""
    altitude_m, flown_m_s = PATHFINDER_IGNITION
    rate = _still_air_descent_rate_m_s(altitude_m)
    assert rate == pytest.approx(66.2, abs=0.5)
    assert 0.10 < rate / flown_m_s - 1.0 < 0.20


def test_the_training_dispersions_cover_the_reconstructed_drag_and_density():
    spread = PRESETS["train"].dispersion  # 3-sigma relative spreads
    assert spread.drag >= MSL_DRAG_RATIO - 1.0
    assert spread.density >= PHOENIX_DENSITY_DEFICIT


def test_the_nominal_suite_winds_lie_inside_the_measured_envelope():
    winds = np.array([c.wind_m_s for c in load_suite("nominal").episodes])
    assert np.abs(winds).max() <= MEASURED_WIND_M_S
