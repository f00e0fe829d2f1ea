"""Rendering of MarsParachute-v0 (chute_env.rendering): frames, arrows, GIF, human mode."""

from __future__ import annotations

import math
import subprocess
import sys
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import chute_env  # noqa: F401 - registers MarsParachute-v0
from chute_env.params import Vehicle
from chute_env.rendering import (
    HANDOVER_COLOR,
    MARKER_COLOR,
    MARKER_IN_BAND_COLOR,
    THRUST_COLOR,
    Renderer,
    save_gif,
    save_video,
)
from chute_env.simulator import initial_state

MAX_THRUST = 500.0


def _use_agg():
    """Keep "human" tests off the screen: no window, whatever display the machine has."""
    import matplotlib

    matplotlib.use("Agg")


def _hanging(offset_m: float = 300.0) -> np.ndarray:
    return initial_state(Vehicle(), 5000.0, 100.0, offset_m)


def _thrust_pixels(frame: np.ndarray) -> np.ndarray:
    """(row, col) of the pixels of the thrust arrow's colour."""
    return np.argwhere(np.all(frame == np.array(THRUST_COLOR, np.uint8), axis=-1))


def _draw(r: Renderer, state: np.ndarray, thrust: float, wind: float = 5.0) -> np.ndarray:
    return r.draw(state, thrust, MAX_THRUST, wind, 1000.0, 12.0)


@pytest.fixture
def env():
    e = gym.make("MarsParachute-v0", render_mode="rgb_array")
    yield e
    e.close()


def test_render_rgb_array_is_a_nonblank_frame(env):
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) > 20
    assert frame.std() > 10


def test_frames_change_as_the_vehicle_moves_under_thrust(env):
    env.reset(seed=0)
    first = env.render()
    for _ in range(5):
        env.step(np.array([1.0], np.float32))
    later = env.render()
    assert later.shape == first.shape
    assert np.mean(np.any(first != later, axis=-1)) > 0.001
    assert len(_thrust_pixels(later)) > 0  # the arrow of the last step's thrust


@pytest.mark.parametrize("theta_bs, direction", [
    (-0.5 * math.pi, (1.0, 0.0)),  # hanging: positive thrust pushes toward +y (screen right)
    (0.0, (0.0, 1.0)),  # axis along +y: positive thrust along +z (screen up)
    (0.5 * math.pi, (-1.0, 0.0)),  # upside down: positive thrust toward -y
])
def test_thrust_arrow_points_along_the_lateral_axis(theta_bs, direction):
    r = Renderer(Vehicle())
    state = _hanging()
    state[8] = theta_bs
    assert len(_thrust_pixels(_draw(r, state, 0.0))) == 0
    for sign in (1.0, -1.0):
        frame = _draw(r, state, sign * MAX_THRUST)
        x0, v0 = r.world_to_screen(state[6], state[7])  # backshell COM in this frame
        px = _thrust_pixels(frame)
        assert len(px) > 30
        # screen offsets of the arrow pixels: +x right, +up (rows grow downward)
        dx, dup = px[:, 1] - x0, v0 - px[:, 0]
        along = sign * (direction[0] * dx + direction[1] * dup)
        assert np.mean(along > 0) > 0.95, (theta_bs, sign)
        assert along.max() > 0.5 * 6.0 * r.px_per_m  # a full-thrust arrow is long


def test_thrust_arrow_length_is_proportional_to_thrust():
    r = Renderer(Vehicle())
    state = _hanging()
    x0, _ = r.world_to_screen(state[6], state[7])

    def reach(thrust):
        px = _thrust_pixels(_draw(r, state, thrust))
        return px[:, 1].max() - x0

    full, half, quarter = reach(MAX_THRUST), reach(0.5 * MAX_THRUST), reach(0.25 * MAX_THRUST)
    arrow = 6.0 * r.px_per_m  # arrow length at full thrust
    assert full - half == pytest.approx(0.5 * arrow, abs=3)
    assert half - quarter == pytest.approx(0.25 * arrow, abs=3)
    assert reach(3 * MAX_THRUST) == full  # saturates


def test_wind_arrow_direction_and_length():
    r = Renderer(Vehicle())
    state = _hanging()
    calm = _draw(r, state, 0.0, wind=0.0)

    def wind_pixels(w):
        frame = _draw(r, state, 0.0, wind=w)
        return np.argwhere(np.any(frame != calm, axis=-1))  # arrow and label differ from calm

    cx = r._wind_centre[0]
    for w in (8.0, -8.0):
        px = wind_pixels(w)
        arrow_rows = px[np.abs(px[:, 0] - r._wind_centre[1]) <= 6]
        head = arrow_rows[:, 1].max() if w > 0 else arrow_rows[:, 1].min()
        assert (head - cx) * w > 0
    assert np.ptp(wind_pixels(16.0)[:, 1]) > np.ptp(wind_pixels(4.0)[:, 1]) - 1


def test_offset_strip_marker_moves_with_the_payload():
    r = Renderer(Vehicle())
    frames = {y: _draw(r, _hanging(y), 0.0) for y in (-500.0, 0.0, 500.0, 5000.0)}
    strip = slice(r._view_h, r.height)

    def marker_x(frame):
        sub = frame[strip]
        for colour in (MARKER_COLOR, MARKER_IN_BAND_COLOR, HANDOVER_COLOR):
            px = np.argwhere(np.all(sub == np.array(colour, np.uint8), axis=-1))
            if len(px):
                return px[:, 1].mean()
        raise AssertionError("no marker on the strip")

    xs = [marker_x(frames[y]) for y in (-500.0, 0.0, 500.0, 5000.0)]
    assert xs[0] < xs[1] < xs[2] < xs[3]
    assert xs[1] == pytest.approx(0.5 * r.width, abs=2)
    assert xs[2] - xs[1] == pytest.approx(xs[1] - xs[0], abs=2)


def test_save_gif_writes_every_frame(env, tmp_path):
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(9):
        env.step(np.array([0.7], np.float32))
        frames.append(env.render())
    path = tmp_path / "descent.gif"
    save_gif(frames, path, fps=10)
    with Image.open(path) as im:
        assert im.n_frames == 10
        assert im.size == (600, 600)
        assert im.info.get("duration") == 100
    with pytest.raises(ValueError):
        save_gif([], tmp_path / "empty.gif")
    with pytest.raises(ValueError):
        save_gif(frames, tmp_path / "bad.gif", fps=0)


def test_save_video_mp4_or_clear_error(tmp_path):
    frames = [np.full((64, 64, 3), i * 20, np.uint8) for i in range(5)]
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        with pytest.raises(RuntimeError, match="save_gif"):
            save_video(frames, tmp_path / "descent.mp4")
    else:
        save_video(frames, tmp_path / "descent.mp4")
        assert (tmp_path / "descent.mp4").stat().st_size > 0


def test_render_without_render_mode_warns_and_returns_none():
    e = gym.make("MarsParachute-v0")
    e.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert e.render() is None
    e.close()


@pytest.mark.parametrize("thetas", [
    (0.0, 0.0, 0.0),  # all horizontal
    (math.pi, math.pi, math.pi),
    (0.5 * math.pi, 0.5 * math.pi, 0.5 * math.pi),  # upside down
    (-0.5 * math.pi, 0.5 * math.pi, 0.0),
    (1e3, -1e3, 37.0),  # unwrapped angles
])
def test_extreme_attitudes_do_not_crash(thetas):
    r = Renderer(Vehicle())
    state = _hanging()
    state[[2, 8, 14]] = thetas
    before = state.copy()
    for thrust in (-MAX_THRUST, 0.0, MAX_THRUST):
        frame = _draw(r, state, thrust)
        assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(state, before)  # the state is not touched


def test_degenerate_inputs_do_not_crash():
    r = Renderer(Vehicle())
    s = _hanging()
    far = s.copy()
    far[12] = 1e12  # bodies astronomically far apart and off the strip
    far[13] = -1e12
    nan = s.copy()
    nan[[0, 7, 14]] = np.nan
    inf = s.copy()
    inf[1] = np.inf
    for state in (far, nan, inf):
        assert r.draw(state, 100.0, MAX_THRUST, 3.0, 1000.0, 1.0).shape == (600, 600, 3)
    for thrust, max_thrust, wind, t in ((np.nan, MAX_THRUST, np.nan, np.nan),
                                        (100.0, 0.0, np.inf, 0.0), (-1e9, MAX_THRUST, -1e9, 1e9)):
        assert r.draw(s, thrust, max_thrust, wind, 1000.0, t).shape == (600, 600, 3)
    with pytest.raises(ValueError):
        r.draw(np.zeros(6), 0.0, MAX_THRUST, 0.0, 1000.0, 0.0)


def test_other_frame_sizes():
    for w, h in ((400, 300), (800, 800), (1280, 720)):
        r = Renderer(Vehicle(), width=w, height=h)
        frame = _draw(r, _hanging(), 200.0)
        assert frame.shape == (h, w, 3)
        assert len(_thrust_pixels(frame)) > 0
    with pytest.raises(ValueError):
        Renderer(Vehicle(), width=50, height=50)


def test_the_whole_vehicle_is_in_view():
    r = Renderer(Vehicle())
    s = _hanging()
    r.draw(s, 0.0, MAX_THRUST, 0.0, 1000.0, 0.0)
    pc, pl = Vehicle().parachute, s[12:14]
    top = r.world_to_screen(s[0], s[1] + 0.55 * pc.radius_m)
    bottom = r.world_to_screen(pl[0], pl[1] - 0.9)
    assert 0.05 * r._view_h < top[1] < bottom[1] < 0.95 * r._view_h
    assert bottom[1] - top[1] > 0.6 * r._view_h  # and it is not tiny


def test_draw_is_fast():
    r = Renderer(Vehicle())
    rng = np.random.default_rng(0)
    base = _hanging()
    states = [base + rng.normal(0.0, 1.0, 18) * np.tile([10, 10, 0.3, 2, 2, 0.3], 3)
              for _ in range(60)]
    r.draw(base, 0.0, MAX_THRUST, 0.0, 1000.0, 0.0)
    start = time.perf_counter()
    for i, s in enumerate(states):
        r.draw(s, 400.0 * math.sin(i), MAX_THRUST, 5.0 * math.cos(i), 1000.0, 0.2 * i)
    ms = (time.perf_counter() - start) / len(states) * 1e3
    assert ms < 20.0, f"{ms:.2f} ms per frame"  # ~1 ms on a laptop core; loose for CI


def test_rgb_array_does_not_import_matplotlib():
    code = ("import sys, gymnasium as gym, chute_env\n"
            "e = gym.make('MarsParachute-v0', render_mode='rgb_array'); e.reset(seed=0)\n"
            "assert e.render().shape == (600, 600, 3)\n"
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_show_and_close_headless():
    _use_agg()
    import matplotlib.pyplot as plt

    r = Renderer(Vehicle())
    frame = _draw(r, _hanging(), 100.0)
    with pytest.warns(RuntimeWarning, match="rgb_array"):
        r.show(frame, 25)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once only
        r.show(_draw(r, _hanging(), -100.0), 25)
    fig = r._fig
    assert fig is not None and plt.fignum_exists(fig.number)
    np.testing.assert_array_equal(np.asarray(r._image.get_array()), _draw(r, _hanging(), -100.0))
    r.close()
    assert not plt.fignum_exists(fig.number)
    r.close()  # twice is fine


def test_human_mode_env_and_check_env():
    """check_env renders the env in each declared render mode (rgb_array and human)."""
    _use_agg()
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # Agg cannot open a window
        e = gym.make("MarsParachute-v0", render_mode="human")
        e.reset(seed=0)
        assert e.render() is None
        e.step(np.array([0.5], np.float32))
        e.close()
        check_env(gym.make("MarsParachute-v0").unwrapped)


def test_show_interactive_path_without_a_display(monkeypatch):
    """The code path of an interactive backend, run on Agg (no window can open here)."""
    _use_agg()
    import matplotlib

    monkeypatch.setattr(matplotlib, "get_backend", lambda *a, **k: "tkagg")
    r = Renderer(Vehicle())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # Agg: "cannot be shown"
        start = time.perf_counter()
        for thrust in (0.0, 100.0, -100.0):
            r.show(_draw(r, _hanging(), thrust), 50)
        assert time.perf_counter() - start >= 3 * 0.02 * 0.9  # waits 1/fps a frame
    assert not r._warned_backend
    r.close()
