"""Rendering of MarsParachute-v0: headless RGB frames (Pillow), a matplotlib window, GIF/MP4.

Kept apart from the physics: nothing here is imported by the simulator; the env imports this
module only when ``render()`` is first called, and ``chute_env`` when ``save_gif`` or
``save_video`` is first used.  ``Renderer.draw`` turns the flat 18-entry state
(layout in ``chute_env.physics.layout``) into an ``(height, width, 3)`` uint8 frame:

* the main view follows the vehicle (centred on its bounding box, fixed metres-per-pixel scale
  chosen so the whole ~35-40 m chain fits with margin); y is to the right, altitude is up;
* the canopy is a dome of diameter D0 across its axis with the rim at the canopy COM, suspension
  lines run from the rim to the riser hinge, the risers join the hinge points, the backshell is a
  cone (trapezoid), the payload a capsule with a tetrahedral lander drawn inside;
* the lateral thrust is an arrow on the backshell along ``(-sin th2, cos th2) * sign(thrust)``,
  its length proportional to ``|thrust| / max_thrust_n``;
* a wind arrow (top right, length by speed, labelled in m/s), a text HUD (top left), the target
  line y = 0 and the hand-over altitude when they are in view, and a strip at the bottom with the
  payload's lateral offset on a +/-1000 m scale and the +/-100 m success band.

Matplotlib is imported only by ``Renderer.show`` ("human" mode), so ``rgb_array`` works headless.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from chute_env.params import Vehicle
from chute_env.physics.episode import attitude_from_vertical
from chute_env.validation import check_number

# --- colours (RGB); THRUST_COLOR is used by nothing else, so tests can find the arrow ---------
SKY_TOP = (196, 142, 104)
SKY_BOTTOM = (236, 196, 152)
CANOPY_COLOR = (246, 242, 232)
CANOPY_BAND_COLOR = (226, 104, 38)
OUTLINE_COLOR = (70, 46, 38)
LINE_COLOR = (110, 84, 70)
RISER_COLOR = (38, 28, 26)
RISER_SLACK_COLOR = (150, 120, 105)
BACKSHELL_COLOR = (190, 192, 200)
PAYLOAD_COLOR = (250, 247, 238)
LANDER_COLOR = (200, 156, 58)
HINGE_COLOR = (20, 20, 20)
THRUST_COLOR = (0, 160, 255)
WIND_COLOR = (120, 170, 255)
TARGET_COLOR = (40, 140, 60)
HANDOVER_COLOR = (200, 30, 30)
PANEL_COLOR = (34, 24, 22)
TEXT_COLOR = (240, 232, 222)
DIM_TEXT_COLOR = (170, 158, 148)
BAND_COLOR = (56, 150, 72)
MARKER_COLOR = (255, 210, 40)
MARKER_IN_BAND_COLOR = (150, 255, 150)

STRIP_RANGE_M = 1000.0  # the bottom strip spans +/- this lateral offset
SUCCESS_RADIUS_M = 100.0  # the band drawn on the strip (the env's default success radius)
WIND_FULL_SCALE_M_S = 20.0  # wind arrow length saturates here
_MAX_PX = 20000.0  # screen coordinates are clipped to this (Pillow needs C ints)

# Drawing geometry that the physics does not define (metres)
_DOME_HEIGHT = 0.55  # canopy dome height as a fraction of its radius (inflated DGB canopy)
_BAND_FRACTION = 0.4  # the band: the part of the dome within this fraction of its height
_BACKSHELL_TOP_HALF = 0.45
_BACKSHELL_BOTTOM_HALF = 1.3  # MPF aeroshell diameter 2.65 m
_PAYLOAD_RADIUS = 0.9
_ARC = [(math.cos(a), math.sin(a)) for a in np.linspace(0.0, math.pi, 19)]
_A_BAND = math.asin(_BAND_FRACTION)
_BAND_ARC = [(math.cos(a), math.sin(a)) for a in
             [*np.linspace(0.0, _A_BAND, 5), *np.linspace(math.pi - _A_BAND, math.pi, 5)]]


class Renderer:
    """Draws frames of the descent; one per env (it keeps the matplotlib window of "human")."""

    def __init__(self, vehicle: Vehicle, width: int = 600, height: int = 600) -> None:
        if not (isinstance(width, int) and isinstance(height, int) and width >= 200
                and height >= 200):
            raise ValueError(f"width and height must be integers >= 200, got {width!r}, "
                             f"{height!r}")
        self.vehicle = vehicle
        self.width, self.height = width, height
        pc, bs, pl, r = vehicle.parachute, vehicle.backshell, vehicle.payload, vehicle.risers
        self._radius = pc.radius_m
        self._dome = _DOME_HEIGHT * pc.radius_m
        self._l1a, self._l2a, self._l2b, self._l3b = (pc.hinge_distance_m, bs.upper_hinge_m,
                                                      bs.lower_hinge_m, pl.hinge_m)
        self._rest = (r.upper_length_m, r.lower_length_m)
        # canopy top to payload bottom when hanging vertically
        self.vehicle_length_m = (self._dome + self._l1a + r.upper_length_m + self._l2a
                                 + self._l2b + r.lower_length_m + self._l3b + _PAYLOAD_RADIUS)

        self._strip_h = max(44, round(0.1 * height))
        self._view_h = height - self._strip_h
        self.px_per_m = min(self._view_h, width) / (1.3 * self.vehicle_length_m)
        self._lw = max(1, round(0.18 * self.px_per_m))  # riser / outline width
        self._font = _Text(max(10, round(height / 48)))
        self._small = _Text(max(9, round(height / 58)))
        self._line_h = round(1.35 * max(10, round(height / 48)))
        self._background = self._make_background()
        self._centre = (0.0, 0.0)  # world point at the view centre in the last frame
        self._fig = None
        self._image = None
        self._warned_backend = False

    # --- coordinates ------------------------------------------------------------------------
    def world_to_screen(self, y_m: float, z_m: float) -> tuple[float, float]:
        """Pixel (x, y) of a world point in the last drawn frame (x right, y down)."""
        cy, cz = self._centre
        x = 0.5 * self.width + (y_m - cy) * self.px_per_m
        v = 0.5 * self._view_h - (z_m - cz) * self.px_per_m
        return (min(max(x, -_MAX_PX), _MAX_PX), min(max(v, -_MAX_PX), _MAX_PX))

    # --- frame ------------------------------------------------------------------------------
    def draw(self, state: np.ndarray, thrust_n: float, max_thrust_n: float, wind_m_s: float,
             handover_altitude_m: float, t_s: float) -> np.ndarray:
        """The frame of one state, ``(height, width, 3)`` uint8."""
        s = np.asarray(state, dtype=np.float64).reshape(-1).tolist()
        if len(s) != 18:
            raise ValueError(f"state must have 18 entries (3 bodies x 6), got {len(s)}")
        img = self._background.copy()
        d = ImageDraw.Draw(img)
        finite = all(math.isfinite(v) for v in s)
        if finite:
            self._draw_vehicle(d, s, thrust_n, max_thrust_n, handover_altitude_m)
        else:
            self._font.draw(d, (0.5 * self.width, 0.5 * self._view_h), "state is not finite",
                            HANDOVER_COLOR, align="centre")
        img.paste(self._hud_panel, self._hud_xy)
        img.paste(self._wind_panel, self._wind_xy)
        self._draw_hud(d, s, thrust_n, handover_altitude_m, t_s)
        self._draw_wind(d, wind_m_s)
        self._draw_strip(d, s[12])
        return np.asarray(img)

    def _draw_vehicle(self, d: ImageDraw.ImageDraw, s: list, thrust_n: float,
                      max_thrust_n: float, handover_altitude_m: float) -> None:
        y1, z1, th1 = s[0], s[1], s[2]
        y2, z2, th2 = s[6], s[7], s[8]
        y3, z3, th3 = s[12], s[13], s[14]
        c1, s1 = math.cos(th1), math.sin(th1)
        c2, s2 = math.cos(th2), math.sin(th2)
        c3, s3 = math.cos(th3), math.sin(th3)
        R, h = self._radius, self._dome
        # view centre: bounding box of the canopy rim and apex and the payload capsule
        ys = (y1 - R * s1, y1 + R * s1, y1 - h * c1, y3 - _PAYLOAD_RADIUS, y3 + _PAYLOAD_RADIUS)
        zs = (z1 + R * c1, z1 - R * c1, z1 - h * s1, z3 - _PAYLOAD_RADIUS, z3 + _PAYLOAD_RADIUS)
        self._centre = (0.5 * (min(ys) + max(ys)), 0.5 * (min(zs) + max(zs)))
        P = self.world_to_screen
        lw = self._lw

        self._draw_references(d, handover_altitude_m)

        # hinge points
        hinge1 = P(y1 + self._l1a * c1, z1 + self._l1a * s1)
        hinge2a = P(y2 - self._l2a * c2, z2 - self._l2a * s2)
        hinge2b = P(y2 + self._l2b * c2, z2 + self._l2b * s2)
        hinge3 = P(y3 - self._l3b * c3, z3 - self._l3b * s3)

        # canopy: dome from rim to rim through the apex (away from the hinge), lines to the hinge
        dome = [P(y1 - R * ca * s1 - h * sa * c1, z1 + R * ca * c1 - h * sa * s1)
                for ca, sa in _ARC]
        band = [P(y1 - R * ca * s1 - h * sa * c1, z1 + R * ca * c1 - h * sa * s1)
                for ca, sa in _BAND_ARC]
        rim_a, rim_b = dome[0], dome[-1]
        for rim in (rim_a, P(y1 - 0.5 * R * s1, z1 + 0.5 * R * c1),
                    P(y1 + 0.5 * R * s1, z1 - 0.5 * R * c1), rim_b):
            d.line((rim, hinge1), fill=LINE_COLOR, width=1)
        d.polygon(dome, fill=CANOPY_COLOR, outline=OUTLINE_COLOR, width=lw)
        d.polygon(band, fill=CANOPY_BAND_COLOR)
        d.line((band[4], band[5]), fill=OUTLINE_COLOR, width=1)  # the gap between disk and band
        d.line(dome, fill=OUTLINE_COLOR, width=lw)
        d.line((rim_a, rim_b), fill=OUTLINE_COLOR, width=1)

        # risers (drawn light when shorter than their rest length, i.e. slack or compressed)
        for a, b, rest in ((hinge1, hinge2a, self._rest[0]), (hinge2b, hinge3, self._rest[1])):
            length = math.hypot(a[0] - b[0], a[1] - b[1]) / self.px_per_m
            slack = rest > 0.0 and length < rest - 0.02
            d.line((a, b), fill=RISER_SLACK_COLOR if slack else RISER_COLOR, width=lw)

        # backshell: cone from the upper hinge (narrow) to the lower hinge (wide)
        top, bot = self._l2a, self._l2b
        a0, b0 = _BACKSHELL_TOP_HALF, _BACKSHELL_BOTTOM_HALF
        shell = [P(y2 - top * c2 - a0 * s2, z2 - top * s2 + a0 * c2),
                 P(y2 - top * c2 + a0 * s2, z2 - top * s2 - a0 * c2),
                 P(y2 + bot * c2 + b0 * s2, z2 + bot * s2 - b0 * c2),
                 P(y2 + bot * c2 - b0 * s2, z2 + bot * s2 + b0 * c2)]
        d.polygon(shell, fill=BACKSHELL_COLOR, outline=OUTLINE_COLOR, width=1)

        # payload: bridle from its hinge, capsule with the lander inside (apex toward the hinge)
        rp = _PAYLOAD_RADIUS
        d.line((hinge3, P(y3 - rp * c3, z3 - rp * s3)), fill=RISER_COLOR, width=lw)
        cx, cy = P(y3, z3)
        rpx = rp * self.px_per_m
        d.ellipse((cx - rpx, cy - rpx, cx + rpx, cy + rpx), fill=PAYLOAD_COLOR,
                  outline=OUTLINE_COLOR, width=lw)
        k = 0.7 * rp
        lander = [P(y3 - k * c3, z3 - k * s3),
                  P(y3 + 0.5 * k * c3 - 0.8 * k * s3, z3 + 0.5 * k * s3 + 0.8 * k * c3),
                  P(y3 + 0.5 * k * c3 + 0.8 * k * s3, z3 + 0.5 * k * s3 - 0.8 * k * c3)]
        d.polygon(lander, fill=LANDER_COLOR, outline=OUTLINE_COLOR, width=1)

        r_h = max(1.5, 0.12 * self.px_per_m)
        for x, v in (hinge1, hinge2a, hinge2b, hinge3):
            d.ellipse((x - r_h, v - r_h, x + r_h, v + r_h), fill=HINGE_COLOR)

        # thrust arrow: from the side of the backshell at its COM, along +/- the lateral axis
        frac = abs(thrust_n) / max_thrust_n if max_thrust_n > 0 else 0.0
        if math.isfinite(frac) and frac > 1e-3:
            sign = 1.0 if thrust_n > 0 else -1.0
            ux, uz = -s2 * sign, c2 * sign  # world direction of the force
            half = 0.5 * (a0 + b0) + 0.2
            length = min(frac, 1.0) * 6.0  # metres at full thrust
            base = (y2 + half * ux, z2 + half * uz)
            tip = (base[0] + length * ux, base[1] + length * uz)
            _arrow(d, P(*base), P(*tip), THRUST_COLOR, max(2, lw + 1))

    def _draw_references(self, d: ImageDraw.ImageDraw, handover_altitude_m: float) -> None:
        """The target line y = 0 and the hand-over altitude, dashed, when they are in view."""
        x, _ = self.world_to_screen(0.0, 0.0)
        if 0 <= x < self.width:
            for v in range(0, self._view_h, 16):
                d.line(((x, v), (x, min(v + 8, self._view_h - 1))), fill=TARGET_COLOR, width=2)
            self._small.draw(d, (x + 4, 4), "target y = 0", TARGET_COLOR)
        _, v = self.world_to_screen(0.0, handover_altitude_m)
        if 0 <= v < self._view_h:
            for x0 in range(0, self.width, 16):
                d.line(((x0, v), (min(x0 + 8, self.width - 1), v)), fill=HANDOVER_COLOR,
                       width=2)
            self._small.draw(d, (self.width - 4, v + 3), "hand-over altitude", HANDOVER_COLOR,
                             align="right")

    def _draw_hud(self, d: ImageDraw.ImageDraw, s: list, thrust_n: float,
                  handover_altitude_m: float, t_s: float) -> None:
        """The values of the HUD (its labels and units are part of the background)."""
        y3, z3, vy3, vz3 = s[12], s[13], s[15], s[16]
        tilt = [math.degrees(attitude_from_vertical(th)) if math.isfinite(th) else math.nan
                for th in (s[2], s[8], s[14])]
        values = (f"{t_s:.1f}", f"{z3:.1f}", f"{z3 - handover_altitude_m:+.1f}", f"{y3:+.1f}",
                  f"{math.hypot(vy3, vz3):.1f}", f"{vy3:+.1f}  {vz3:+.1f}", f"{thrust_n:+.0f}")
        (x, v), lh, font = self._hud_value_xy, self._line_h, self._font
        for i, text in enumerate(values):
            font.draw(d, (x, v + i * lh), text, TEXT_COLOR, align="right")
        x, v = self._tilt_value_xy
        for i, angle in enumerate(tilt):
            font.draw(d, (x, v + i * lh), f"{angle:+.1f}", TEXT_COLOR, align="right")

    def _draw_wind(self, d: ImageDraw.ImageDraw, wind_m_s: float) -> None:
        w = float(wind_m_s) if math.isfinite(wind_m_s) else 0.0
        cx, v, half = self._wind_centre[0], self._wind_centre[1], self._wind_half
        self._font.draw(d, self._wind_text_xy, f"wind {wind_m_s:+.1f} m/s", TEXT_COLOR,
                        align="centre")
        length = min(abs(w) / WIND_FULL_SCALE_M_S, 1.0) * 2 * half
        if length >= 3:
            sign = 1.0 if w > 0 else -1.0
            _arrow(d, (cx - 0.5 * sign * length, v), (cx + 0.5 * sign * length, v),
                   WIND_COLOR, 3)
        else:
            d.ellipse((cx - 2, v - 2, cx + 2, v + 2), fill=WIND_COLOR)

    def _strip_x(self, y_m: float) -> float:
        x0, x1 = 30, self.width - 30
        return x0 + (y_m + STRIP_RANGE_M) / (2.0 * STRIP_RANGE_M) * (x1 - x0)

    def _draw_strip(self, d: ImageDraw.ImageDraw, y_payload: float) -> None:
        """The payload marker on the offset strip (the strip itself is in the background)."""
        if not math.isfinite(y_payload):
            return
        v = self._strip_axis
        y = min(max(y_payload, -STRIP_RANGE_M), STRIP_RANGE_M)
        x = self._strip_x(y)
        if abs(y_payload) > STRIP_RANGE_M:  # off scale: an arrowhead at the end
            sgn = 1.0 if y_payload > 0 else -1.0
            d.polygon([(x + sgn * 10, v), (x, v - 7), (x, v + 7)], fill=HANDOVER_COLOR)
        else:
            inside = abs(y_payload) <= SUCCESS_RADIUS_M
            d.polygon([(x, v), (x - 6, v - 11), (x + 6, v - 11)],
                      fill=MARKER_IN_BAND_COLOR if inside else MARKER_COLOR, outline=PANEL_COLOR)

    def _panel(self, rows: tuple, bottom: int, left: bool):
        """A panel of (label, value template, unit) rows standing on ``bottom`` in a corner.

        Returns the panel image (labels and units drawn), its position, and the position of
        the right edge / top of the first value (values are drawn right-aligned per frame).
        """
        font, lh = self._font, self._line_h
        label_w = max(font.width(r[0]) for r in rows)
        value_w = max(font.width(r[1]) for r in rows)
        unit_w = max(font.width(r[2]) for r in rows)
        value_x = 5 + label_w + 8 + value_w
        panel = Image.new("RGB", (value_x + 4 + unit_w + 6, 6 + lh * len(rows)), PANEL_COLOR)
        d = ImageDraw.Draw(panel)
        for i, (label, _, unit) in enumerate(rows):
            font.draw(d, (5, 3 + i * lh), label, DIM_TEXT_COLOR)
            font.draw(d, (value_x + 4, 3 + i * lh), unit, DIM_TEXT_COLOR)
        xy = (4 if left else self.width - 4 - panel.width, bottom - 4 - panel.height)
        return panel, xy, (xy[0] + value_x, xy[1] + 3)

    def _make_background(self) -> Image.Image:
        """Sky and offset strip (static), and the HUD and wind panels pasted in each frame."""
        W, H, vh = self.width, self.height, self._view_h
        v = np.linspace(0.0, 1.0, vh)[:, None]
        v = np.floor(v * 32) / 32  # banded: few colours, small GIFs
        sky = (1 - v) * np.array(SKY_TOP) + v * np.array(SKY_BOTTOM)
        arr = np.empty((H, W, 3), np.uint8)
        arr[:vh] = np.round(sky).astype(np.uint8)[:, None, :]
        arr[vh:] = PANEL_COLOR
        img = Image.fromarray(arr, "RGB")
        d = ImageDraw.Draw(img)
        small, lh = self._small, self._line_h

        # HUD panel (bottom left of the view): labels | values (right-aligned, per frame) | units
        rows = (("t", "0000.0", "s"), ("altitude", "00000.0", "m"),
                ("above hand-over", "+00000.0", "m"), ("offset y", "+0000.0", "m"),
                ("speed", "000.0", "m/s"), ("vy  vz", "+00.0  +000.0", "m/s"),
                ("thrust", "+000", "N"))
        self._hud_panel, self._hud_xy, self._hud_value_xy = self._panel(rows, vh, left=True)

        # wind and attitude panel (bottom right): the wind value and arrow are drawn per frame
        rows = (("", "", ""), ("", "", ""), ("tilt canopy", "+000.0", "deg"),
                ("backshell", "+000.0", "deg"), ("payload", "+000.0", "deg"))
        self._wind_panel, self._wind_xy, self._tilt_value_xy = self._panel(rows, vh, left=False)
        cx = self._wind_xy[0] + self._wind_panel.width // 2
        self._wind_text_xy = (cx, self._wind_xy[1] + 3)
        self._wind_half = 0.5 * self._wind_panel.width - 12
        self._wind_centre = (cx, self._wind_xy[1] + 3 + 1.5 * lh)
        self._tilt_value_xy = (self._tilt_value_xy[0], self._tilt_value_xy[1] + 2 * lh)

        # offset strip
        top = vh
        axis_v = top + round(0.5 * self._strip_h)
        self._strip_axis = axis_v
        sx = self._strip_x
        d.rectangle((sx(-SUCCESS_RADIUS_M), axis_v - 7, sx(SUCCESS_RADIUS_M), axis_v + 7),
                    fill=BAND_COLOR)
        d.line(((sx(-STRIP_RANGE_M), axis_v), (sx(STRIP_RANGE_M), axis_v)),
               fill=DIM_TEXT_COLOR, width=1)
        for y in (-1000, -500, 0, 500, 1000):
            x = sx(y)
            d.line(((x, axis_v - 4), (x, axis_v + 4)), fill=DIM_TEXT_COLOR, width=1)
        d.line(((sx(0.0), axis_v - 9), (sx(0.0), axis_v + 9)), fill=TEXT_COLOR, width=2)
        small.draw(d, (4, top + 3), "payload lateral offset (target y = 0, "
                   f"success band +/-{SUCCESS_RADIUS_M:.0f} m)", DIM_TEXT_COLOR)
        for y, text in ((-1000, "-1000 m"), (-500, "-500"), (0, "0"), (500, "+500"),
                        (1000, "+1000 m")):
            small.draw(d, (sx(y), axis_v + 10), text, DIM_TEXT_COLOR, align="centre")
        return img

    # --- human mode -------------------------------------------------------------------------
    def show(self, frame: np.ndarray, fps: float) -> None:
        """Show a frame in a matplotlib window (created on the first call, reused after)."""
        import matplotlib
        import matplotlib.pyplot as plt

        new_window = self._fig is None or not plt.fignum_exists(self._fig.number)
        if new_window:
            plt.ion()
            h, w = frame.shape[:2]
            fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
            ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._image = ax.imshow(frame, interpolation="nearest")
            manager = fig.canvas.manager
            if manager is not None:
                try:
                    manager.set_window_title("MarsParachute-v0")
                except Exception:  # noqa: BLE001 - some backends have no window
                    pass
            self._fig = fig
        else:
            self._image.set_data(frame)
        backend = str(matplotlib.get_backend()).lower()
        if backend in _NON_INTERACTIVE or backend.startswith("module://matplotlib_inline"):
            if not self._warned_backend:
                warnings.warn(f"render_mode='human': matplotlib backend {backend!r} cannot "
                              "open a window; use render_mode='rgb_array' (and save_gif) "
                              "instead", RuntimeWarning, stacklevel=2)
                self._warned_backend = True
            self._fig.canvas.draw_idle()
            return
        # like plt.pause, without raising the window (and stealing focus) on every frame
        canvas = self._fig.canvas
        if new_window:
            plt.show(block=False)
        canvas.draw_idle()
        canvas.start_event_loop(1.0 / fps if fps and fps > 0 else 0.001)

    def close(self) -> None:
        """Close the window of "human" mode, if one was opened."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
            self._image = None


_NON_INTERACTIVE = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _arrow(d: ImageDraw.ImageDraw, a: tuple[float, float], b: tuple[float, float],
           color: tuple[int, int, int], width: int) -> None:
    """A line from a to b with a triangular head at b (screen coordinates)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = math.hypot(dx, dy)
    if n < 1e-9:
        return
    ux, uy = dx / n, dy / n
    head = min(max(3.0 * width, 8.0), 0.6 * n)
    base = (b[0] - head * ux, b[1] - head * uy)
    d.line((a, base), fill=color, width=width)
    wh = 0.55 * head
    d.polygon([b, (base[0] - wh * uy, base[1] + wh * ux), (base[0] + wh * uy, base[1] - wh * ux)],
              fill=color)


class _Text:
    """Fast text: glyphs rendered once and composed per string (numbers change every frame).

    ``ImageDraw.text`` with a FreeType font costs ~0.2 ms a call, which alone would blow the frame
    budget; composing cached glyph masks costs a few microseconds.  Kerning is ignored (the
    bundled font has tabular digits, so numbers stay aligned).
    """

    def __init__(self, size: int) -> None:
        try:
            self.font = ImageFont.load_default(size=size)
        except (TypeError, AttributeError, OSError, ImportError):  # old Pillow, no FreeType
            self.font = ImageFont.load_default()
        box = self.font.getbbox("Ag|")
        self.height = int(math.ceil(box[3])) + 2
        self._glyphs: dict[str, tuple[np.ndarray, float]] = {}
        self._strings: dict[str, tuple[Image.Image, int]] = {}

    def _glyph(self, ch: str) -> tuple[np.ndarray, float]:
        g = self._glyphs.get(ch)
        if g is None:
            advance = self.font.getlength(ch)
            cell = Image.new("L", (int(math.ceil(advance)) + 3, self.height), 0)
            ImageDraw.Draw(cell).text((1, 0), ch, fill=255, font=self.font)
            g = self._glyphs[ch] = (np.asarray(cell), advance)
        return g

    def mask(self, text: str) -> tuple[Image.Image, int]:
        """The text's mask (mode L) and its advance width in pixels."""
        m = self._strings.get(text)
        if m is None:
            glyphs = [self._glyph(ch) for ch in text]
            width = sum(a for _, a in glyphs)
            out = np.zeros((self.height, int(math.ceil(width)) + 3), np.uint8)
            x = 0.0
            for cell, advance in glyphs:
                i = int(round(x))
                view = out[:, i:i + cell.shape[1]]
                np.maximum(view, cell[:, :view.shape[1]], out=view)
                x += advance
            if len(self._strings) > 1024:
                self._strings.clear()
            m = self._strings[text] = (Image.fromarray(out, "L"), int(round(width)))
        return m

    def width(self, text: str) -> int:
        return self.mask(text)[1]

    def draw(self, d: ImageDraw.ImageDraw, xy: tuple[float, float], text: str,
             fill: tuple[int, int, int], align: str = "left") -> None:
        """Draw text with its top at xy[1], its left/centre/right at xy[0]."""
        m, w = self.mask(text)
        x = xy[0] - (w if align == "right" else 0.5 * w if align == "centre" else 0) - 1
        d.bitmap((int(round(x)), int(round(xy[1]))), m, fill=fill)


# --- files ------------------------------------------------------------------------------------
def _frames_as_images(frames: Sequence[np.ndarray]) -> list[Image.Image]:
    if len(frames) == 0:
        raise ValueError("no frames to save")
    images = []
    for i, f in enumerate(frames):
        a = np.asarray(f)
        if a.ndim != 3 or a.shape[2] != 3:
            raise ValueError(f"frame {i} must be (height, width, 3), got shape {a.shape}")
        images.append(Image.fromarray(np.ascontiguousarray(a, dtype=np.uint8), "RGB"))
    return images


def save_gif(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float = 25) -> None:
    """Write the frames as a looping animated GIF (Pillow).

    GIF timing is in 1/100 s, so the frame duration is rounded to 10 ms; Pillow merges
    consecutive identical frames into one longer frame.
    """
    check_number("fps", fps, 0.0, low_open=True)
    images = _frames_as_images(frames)
    duration = max(10, round(1000.0 / fps / 10.0) * 10)
    images[0].save(os.fspath(path), format="GIF", save_all=True, append_images=images[1:],
                   duration=duration, loop=0)


def save_video(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float = 25) -> None:
    """Write the frames as an H.264 MP4 through imageio's ffmpeg backend (``imageio-ffmpeg``).

    Raises ``RuntimeError`` when no ffmpeg backend is installed: use :func:`save_gif` instead.
    """
    check_number("fps", fps, 0.0, low_open=True)
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401 - the backend imageio uses for mp4
    except ImportError as e:
        raise RuntimeError("save_video needs imageio with an ffmpeg backend "
                           "(pip install imageio-ffmpeg); or write a GIF with "
                           "chute_env.rendering.save_gif(frames, path, fps)") from e
    images = _frames_as_images(frames)
    with imageio.get_writer(os.fspath(path), fps=fps, codec="libx264", quality=8,
                            macro_block_size=2) as writer:
        for im in images:
            writer.append_data(np.asarray(im))


__all__ = ["Renderer", "save_gif", "save_video", "THRUST_COLOR"]
