"""The structure of chute_env: ``import chute_env`` loads neither scipy.signal (the turbulence
filter) nor the rendering (Pillow, matplotlib) until they are used; every number it is given
goes through one validator (``chute_env.validation.check_number``) and every physics step through
one stability check (``chute_env.simulator.check_step_s``); the per-episode record
(``chute_env.record``) and its distributions (``chute_env.distributions``) are two modules, both
importable from their public place ``chute_env.conditions``."""

from __future__ import annotations

import ast
import json
import math
import pickle
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from chute_env import conditions, distributions, record
from chute_env.distributions import PRESETS, Randomization, draw_conditions
from chute_env.envs.core import env_settings
from chute_env.envs.mars_parachute import MarsParachuteEnv
from chute_env.envs.vector import MarsParachuteVectorEnv
from chute_env.hardware import NavigationSensors, ThrusterConditions
from chute_env.linear import LinearisationPoint
from chute_env.mission import PoweredDescent
from chute_env.params import Dispersion, Parachute, Risers, Vehicle, vehicle_from_dict
from chute_env.record import Conditions
from chute_env.simulator import STABILITY_MARGIN, Simulator, check_step_s, stable_step_limit_s
from chute_env.validation import check_number
from chute_env.wind import Dryden, Gust

ROOT = Path(__file__).resolve().parents[1]
LAZY = ("scipy.signal", "chute_env.rendering", "matplotlib", "PIL")


def _run(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def _loaded() -> str:
    return f"sorted({{m.split('.')[0] if m.startswith(('matplotlib', 'PIL')) else m for m in " \
           f"sys.modules if m in {LAZY!r} or m.startswith(('matplotlib.', 'PIL.'))}})"


def test_import_loads_neither_the_filter_nor_the_rendering(tmp_path):
    gif = tmp_path / "one.gif"
    result = _run(f"""
import json, sys
import numpy as np
import gymnasium as gym
import chute_env
from chute_env.wind import Dryden
out = {{"import": {_loaded()}}}
env = gym.make("MarsParachute-v0", randomization="nominal")
env.reset(seed=0)
env.step(np.zeros(1, np.float32))
out["episode"] = {_loaded()}
field = Dryden(intensity_m_s=2.0, length_m=50.0).sample(np.random.default_rng(1), 5, 1.0)
out["filter"] = {_loaded()}
out["field"] = field.tolist()
frame = gym.make("MarsParachute-v0", render_mode="rgb_array")
frame.reset(seed=0)
chute_env.save_gif([frame.render()] * 2, {str(gif)!r}, fps=5)
out["render"] = {_loaded()}
print(json.dumps(out))
""")
    assert result["import"] == []
    assert result["episode"] == []  # no Dryden field, no render
    assert result["filter"] == ["scipy.signal"]
    assert result["render"] == ["PIL", "chute_env.rendering", "scipy.signal"]
    assert gif.stat().st_size > 0
    # the filter is the AR(1) recursion of the stationary field
    d = Dryden(intensity_m_s=2.0, length_m=50.0)
    phi = np.exp(-1.0 / 50.0)
    noise = np.random.default_rng(1).standard_normal(5) * 2.0 * np.sqrt(1.0 - phi * phi)
    noise[0] /= np.sqrt(1.0 - phi * phi)
    expected = [noise[0]]
    for x in noise[1:]:
        expected.append(x + phi * expected[-1])
    np.testing.assert_allclose(result["field"], expected, rtol=1e-12)
    np.testing.assert_array_equal(d.sample(np.random.default_rng(1), 5, 1.0), result["field"])


# --- the one number validator ----------------------------------------------------------------
@pytest.mark.parametrize("value, kwargs, message", [
    (True, {}, "x must be a finite number, got True"),
    (np.True_, {}, "x must be a finite number, got np.True_"),
    ("1.0", {}, "x must be a finite number, got '1.0'"),
    (None, {}, "x must be a finite number, got None"),
    (1 + 0j, {}, "x must be a finite number, got (1+0j)"),
    (math.nan, {"low": 0.0, "high": 1.0}, "x must be a number in [0, 1], got nan"),
    (math.inf, {"low": 0.0}, "x must be a finite number >= 0, got inf"),
    (-math.inf, {"high": 5.0}, "x must be a finite number <= 5, got -inf"),
    (np.float64(np.nan), {}, "x must be a finite number, got np.float64(nan)"),
    (-0.5, {"low": 0.0, "high": 1.5}, "x must be a number in [0, 1.5], got -0.5"),
    (1.75, {"low": 0.0, "high": 1.5}, "x must be a number in [0, 1.5], got 1.75"),
    (0.0, {"low": 0.0, "low_open": True}, "x must be a finite number > 0, got 0.0"),
    (0.5, {"low": 0.0, "high": 0.5, "high_open": True},
     "x must be a number in [0, 0.5), got 0.5"),
    (0.0, {"low": 0.0, "high": 1e5, "low_open": True},
     "x must be a number in (0, 100000], got 0.0"),
    (2.5, {"low": 1, "high": 100, "whole": True}, "x must be a whole number in [1, 100], got 2.5"),
    (3.0, {"low": 0, "high": 10, "integer": True}, "x must be an integer in [0, 10], got 3.0"),
    (0, {"low": 1, "integer": True}, "x must be an integer >= 1, got 0"),
    (2**31, {"low": 0, "high": 2**31 - 1, "integer": True},
     "x must be an integer in [0, 2147483647], got 2147483648"),
])
def test_check_number_refuses(value, kwargs, message):
    with pytest.raises(ValueError) as caught:
        check_number("x", value, **kwargs)
    assert str(caught.value) == message


@pytest.mark.parametrize("kwargs", [{}, {"low": 0.0, "high": 1.0}, {"whole": True},
                                    {"integer": True}])
def test_check_number_refuses_huge_integers(kwargs):
    with pytest.raises(ValueError) as caught:
        check_number("powered_descent.lander_mass_kg", 10**400, **kwargs)
    text = str(caught.value)
    assert text.startswith("powered_descent.lander_mass_kg must be ") and len(text) == 300


@pytest.mark.parametrize("value, kwargs, expected", [
    (np.float32(0.5), {}, 0.5), (np.float64(-2.0), {"low": -2.0}, -2.0),
    (np.int64(7), {"low": 0, "high": 10}, 7.0), (3, {}, 3.0), (Fraction(1, 4), {}, 0.25),
    (1.0, {"low": 0.0, "high": 1.0}, 1.0), (1e-300, {"low": 0.0, "low_open": True}, 1e-300),
    (np.int64(12), {"low": 1, "high": 100, "whole": True}, 12),
    (12.0, {"low": 1, "high": 100, "whole": True}, 12),
    (np.uint32(5), {"low": 0, "high": 10, "integer": True}, 5),
    (2**31 - 1, {"low": 0, "high": 2**31 - 1, "integer": True}, 2**31 - 1),
])
def test_check_number_accepts_real_numbers_numpy_too(value, kwargs, expected):
    checked = check_number("x", value, **kwargs)
    assert checked == expected
    whole = kwargs.get("whole") or kwargs.get("integer")
    assert type(checked) is (int if whole else float)


def test_check_number_cuts_the_message_to_300_characters():
    with pytest.raises(ValueError) as caught:
        check_number("conditions.offset_m", "9" * 1000, -5000.0, 5000.0)
    assert len(str(caught.value)) == 300
    assert str(caught.value).startswith("conditions.offset_m must be a number in [-5000, 5000], "
                                        "got '999")


@pytest.mark.parametrize("build, message", [
    (lambda: PoweredDescent(engine_isp_s=math.nan),
     "powered_descent.engine_isp_s must be a number in [1, 1000], got nan"),
    (lambda: PoweredDescent(engine_count=2.5),
     "powered_descent.engine_count must be a whole number in [1, 100], got 2.5"),
    (lambda: Conditions(offset_m=True),
     "conditions.offset_m must be a number in [-5000, 5000], got True"),
    (lambda: Conditions(noise_seed=1.0),
     "conditions.noise_seed must be an integer in [0, 2147483647], got 1.0"),
    (lambda: Conditions.from_dict({"gust": {"speed_m_s": "20", "top_m": 3.0, "bottom_m": 2.0,
                                            "ramp_m": 0.5}}),
     "conditions.gust.speed_m_s must be a finite number, got '20'"),
    (lambda: Parachute(cd0=0.0), "Parachute.cd0 must be a finite number > 0, got 0.0"),
    (lambda: Parachute(porosity=0.5), "Parachute.porosity must be a number in [0, 0.5), got 0.5"),
    (lambda: Risers(lower_length_m=-1.0),
     "Risers.lower_length_m must be a finite number >= 0, got -1.0"),
    (lambda: Dispersion(mass=1.6), "Dispersion.mass must be a number in [0.8, 1.2], got 1.6"),
    (lambda: Gust(ramp_m=60.0), "gust.ramp_m must be a number in [0, 50], got 60.0"),
    (lambda: Dryden(seed=-1), "turbulence.seed must be an integer in [0, 2147483647], got -1"),
    (lambda: ThrusterConditions(scale_plus="1"),
     "thrusters.scale_plus must be a number in [0, 1.5], got '1'"),
    (lambda: NavigationSensors(fix_period_s=0.0),
     "navigation_sensors.fix_period_s must be a number in (0, 100000], got 0.0"),
    (lambda: NavigationSensors(latency_steps=1.5),
     "navigation_sensors.latency_steps must be an integer in [0, 10], got 1.5"),
    (lambda: env_settings(control_rate_hz=0),
     "control_rate_hz must be a number in [0.1, 1000], got 0"),
    (lambda: Randomization(gust_probability=True),
     "Randomization.gust_probability must be a number in [0, 1], got True"),
    (lambda: vehicle_from_dict({"parachute": {"cd0": "0.3"}}),
     "vehicle.parachute.cd0 must be a finite number, got '0.3'"),
    (lambda: MarsParachuteVectorEnv(num_envs=0), "num_envs must be an integer >= 1, got 0"),
    (lambda: LinearisationPoint(altitude_m=math.nan),
     "LinearisationPoint.altitude_m must be a finite number, got nan"),
])
def test_every_number_goes_through_the_validator(build, message):
    with pytest.raises(ValueError) as caught:
        build()
    assert str(caught.value) == message


def test_numpy_numbers_are_taken_where_python_numbers_are():
    c = Conditions(offset_m=np.float32(250.0), noise_seed=np.int64(3))
    assert c.offset_m == 250.0 and type(c.offset_m) is float and type(c.noise_seed) is int
    assert PoweredDescent(engine_count=np.float64(12.0)).engine_count == 12
    venv = MarsParachuteVectorEnv(num_envs=np.int64(2))
    assert venv.num_envs == 2 and type(venv.num_envs) is int


# --- the one stability check of the physics step ---------------------------------------------
def test_check_step_s_allows_the_margin_and_names_the_field_the_step_and_the_largest():
    check_step_s("physics_dt_s", 0.28, 1.0, "this vehicle")
    with pytest.raises(ValueError) as caught:
        check_step_s("physics_dt_s", 0.3, 1.0, "this vehicle")
    assert str(caught.value) == ("physics_dt_s must be at most 0.28 s for this vehicle (0.28 x "
                                 "the RK4 stability limit of its stiffest mode), got 0.3")
    check_step_s("dt_s", 0.14, 1.0, "dispersion.mass = 0.25", mass_scale=0.25)
    with pytest.raises(ValueError, match=r"dt_s must be at most 0.14 s for dispersion.mass = "):
        check_step_s("dt_s", 0.15, 1.0, "dispersion.mass = 0.25", mass_scale=0.25)
    check_step_s("physics_dt_s", 0.7, 1.0, "the start", margin=0.7)


def _largest(limit_s: float, mass_scale: float = 1.0) -> str:
    return f"at most {STABILITY_MARGIN * limit_s * math.sqrt(mass_scale):.4g} s"


@pytest.mark.parametrize("build, texts", [
    (lambda: Simulator(dt_s=0.02), ["dt_s", _largest(stable_step_limit_s(Vehicle())),
                                     "this riser geometry", "got 0.02"]),
    (lambda: Simulator(dt_s=0.1 / 17).set_dispersion(Dispersion(mass=0.8)),
     ["dt_s", _largest(stable_step_limit_s(Vehicle()), 0.8), "dispersion.mass = 0.8",
      f"got {0.1 / 17!r}"]),
    (lambda: MarsParachuteEnv(physics_dt_s=0.02),
     ["physics_dt_s", _largest(stable_step_limit_s(Vehicle())), "got 0.02"]),
    (lambda: MarsParachuteEnv(physics_dt_s=0.1 / 17, randomization="nominal").reset(
        seed=0, options={"dispersion": {"mass": 0.8}}),
     ["physics_dt_s", _largest(stable_step_limit_s(Vehicle()), 0.8),
      "conditions.dispersion.mass = 0.8", f"got {0.1 / 17!r}"]),
    (lambda: MarsParachuteEnv(descent_speed_m_s=500.0, physics_dt_s=0.1 / 23,
                              randomization="nominal").reset(
        seed=0, options={"dispersion": {"density": 1.3, "drag": 1.3}}),
     ["physics_dt_s", "canopy's start at 500.0 m/s", "conditions.dispersion (density 1.3, drag "
      "1.3, mass 1.0)", f"got {0.1 / 23!r}"]),
])
def test_every_step_goes_through_the_stability_check(build, texts):
    with pytest.raises(ValueError, match="RK4 stability limit of its stiffest mode") as caught:
        build()
    for text in texts:
        assert text in str(caught.value)


# --- the record and its distributions --------------------------------------------------------
def _imported_modules(module) -> set[str]:
    tree = ast.parse(Path(module.__file__).read_text())
    return {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)} | {
        alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
        for alias in node.names}


def test_the_record_does_not_know_its_distributions():
    assert "chute_env.distributions" not in _imported_modules(record)
    assert "chute_env.record" in _imported_modules(distributions)
    for module in (record, distributions):
        assert "chute_env.conditions" not in _imported_modules(module)


def _defined_names(module) -> list[str]:
    """The public names a module defines at its top level (not the ones it imports)."""
    names = []
    for node in ast.parse(Path(module.__file__).read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names += [t.id for t in targets if isinstance(t, ast.Name)]
    return [name for name in names if not name.startswith("_")]


def test_the_public_place_holds_every_public_name_of_both():
    for module in (record, distributions):
        names = _defined_names(module)
        assert len(names) > 10
        for name in names:
            assert getattr(conditions, name) is getattr(module, name), name
    assert {"Conditions", "KEYS", "json_schema"} <= set(_defined_names(record))
    assert {"Randomization", "PRESETS", "FLIGHT_SETTINGS", "OUTSIDE_FIELDS", "draw_conditions",
            "resolve_randomization"} <= set(_defined_names(distributions))
    assert Conditions.__module__ == "chute_env.record"
    assert Randomization.__module__ == "chute_env.distributions"


def test_drawn_conditions_pickle_and_come_back_from_their_dict():
    rng = np.random.default_rng(4)
    for name in ("train", "stress", "flight", "flight-delivery"):
        drawn = draw_conditions(rng, PRESETS[name])
        assert pickle.loads(pickle.dumps(drawn)) == drawn
        assert Conditions.from_dict(drawn.to_dict()) == drawn
        assert PRESETS[name].outside(drawn) == ()
    assert pickle.loads(pickle.dumps(PRESETS["flight"])) == PRESETS["flight"]


def test_kernels_are_cached_under_a_hash_of_every_physics_source():
    """numba checks only a function's own file; the episode step inlines the dynamics, the
    thrusters and the navigation, so the cache folder is named by all of them."""
    import hashlib
    from pathlib import Path

    from chute_env.physics import episode, jit, kernel, navigation

    sources = sorted(Path(jit.__file__).parent.glob("*.py"))
    assert {p.name for p in sources} >= {"kernel.py", "episode.py", "navigation.py",
                                         "thrusters.py"}
    digest = hashlib.sha256(b"".join(p.name.encode() + p.read_bytes() for p in sources))
    assert jit.CACHE_DIR.name == f"numba-{digest.hexdigest()[:16]}"
    for dispatcher in (episode.step_batch, kernel.integrate, navigation.step_batch_v2):
        assert Path(dispatcher.stats.cache_path).parent == jit.CACHE_DIR
