"""Headless rendering of :class:`~uavtrack_env.env.UAVTrackEnv` (imported lazily by ``render()``).

One frame is two panels side by side:

* **camera**: the M x M image seen by the nose camera, scaled to the panel. Ground and
  sky are shaded from the attitude (the horizon is where the viewing direction has zero
  elevation), the image border is the field of view, a cross marks the image centre,
  the target sits at its true (noise-free) pixel with a trail of its recent pixels, and
  a ring shows the latest detection the agent observes (noisy, possibly delayed).
* **map**: a top-down North-up view (East to the right) of the UAV's and the target's
  trajectories since reset, the UAV's heading and the camera's horizontal field of
  view, with a scale bar.

Drawing uses Pillow (a dependency of matplotlib) on a numpy buffer: no display needed.
``human`` mode opens a matplotlib window only when a display is available and otherwise
warns once and does nothing.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from . import camera, geometry
from .dynamics import CHI, GAMMA, PD, PE, PHI, PN, TE, TH, TN, TV
from .frames import R_v1_c
from .params import EnvConfig

if TYPE_CHECKING:  # matplotlib is imported lazily, for a window only
    from matplotlib.figure import Figure

PANEL = 420
"""Side of each square panel [px]."""
MARGIN = 16
HEADER = 28
FOOTER = 44
TRAIL = 60
"""Frames of the target's pixel trail in the camera panel."""

BG = (24, 26, 32)
SKY = (126, 170, 214)
GROUND = (112, 138, 92)
HORIZON = (236, 236, 236)
BORDER = (250, 250, 250)
CROSS = (255, 214, 0)
TARGET = (226, 40, 40)
TRAIL_C = (255, 150, 150)
DETECT = (30, 230, 90)
UAV_C = (80, 170, 255)
TARGET_PATH = (255, 120, 70)
GRID = (48, 52, 62)
TEXT = (230, 230, 230)
DIM = (150, 150, 160)
MAP_BG = (34, 37, 45)


def _font(size):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: fixed bitmap font
        return ImageFont.load_default()


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _nice_step(span):
    """A 1-2-5 step giving about 5 grid lines over ``span``."""
    raw = span / 5.0
    p = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * p >= raw:
            return m * p
    return 10.0 * p


class Renderer:
    """Draws the camera view and the top-down map of a :class:`UAVTrackEnv`.

    Parameters
    ----------
    config : EnvConfig
        The env's configuration (camera size, focal length and mount angles).
    """

    def __init__(self, config: EnvConfig) -> None:
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig, got {type(config).__name__}")
        self.config = config
        cam = config.camera
        self.M, self.f, self.az, self.el = cam.M, cam.f, cam.az, cam.el
        self.height = HEADER + PANEL + FOOTER
        self.width = 3 * MARGIN + 2 * PANEL
        self.scale = PANEL / self.M  # camera px -> panel px
        self._font = _font(13)
        self._small = _font(11)
        self._fig: Figure | None = None
        self._warned = False
        self._text_cache: dict[tuple[str, tuple[int, int, int], int], Image.Image] = {}  # (text, fill, font id)
        self._glyphs: dict[tuple[str, int], tuple[Image.Image | None, float]] = {}  # (char, font id)

    # ------------------------------------------------------------------ public
    def draw(self, states: np.ndarray, obs: np.ndarray, truth: dict, ended: bool = False) -> np.ndarray:
        """One frame, uint8 array (H, W, 3), from data only.

        ``states``: the joint truth states since reset, (T, 12), the last one current;
        ``obs``: the current observation; ``truth``: the current info's truth (``time``,
        ``pixel_true``); ``ended``: the episode is over (a banner says so).
        """
        states = np.asarray(states, dtype=float).reshape(-1, 12)
        if len(states) == 0:
            raise ValueError("states must hold at least the current state")
        cx0, my0 = MARGIN, HEADER
        mx0 = 2 * MARGIN + PANEL
        img = Image.new("RGB", (self.width, self.height), BG)
        # each panel is drawn on its own image (Pillow clips at its edges), then pasted
        cam = self._sky_ground(states[-1])
        self._camera_panel(cam, 0, 0, states, obs)
        img.paste(cam, (cx0, my0))
        top = Image.new("RGB", (PANEL, PANEL), MAP_BG)
        self._map_panel(top, 0, 0, states)
        img.paste(top, (mx0, my0))
        self._text(img, states[-1], obs, truth, ended)
        return np.array(img, dtype=np.uint8)

    def show(self, frame: np.ndarray) -> None:
        """Show ``frame`` in a matplotlib window if a display exists; else warn once."""
        if not _has_display():
            if not self._warned:
                warnings.warn(
                    "render_mode='human' needs a display; none found (no DISPLAY), so nothing is shown. "
                    "Use render_mode='rgb_array' to get frames headless.",
                    stacklevel=3,
                )
                self._warned = True
            return
        import matplotlib.pyplot as plt  # lazy: a window only with a display and render_mode="human"

        if self._fig is None:
            plt.ion()
            self._fig, ax = plt.subplots(figsize=(self.width / 100, self.height / 100), dpi=100)
            ax.set_axis_off()
            self._fig.subplots_adjust(0, 0, 1, 1)
            self._im = ax.imshow(frame)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        self._fig.canvas.flush_events()
        plt.pause(0.001)

    def close(self) -> None:
        """Close the window, if one was opened."""
        if self._fig is not None:
            import matplotlib.pyplot as plt  # lazy: as in show()

            plt.close(self._fig)
            self._fig = None

    # ------------------------------------------------------------------ camera
    def _to_panel(self, ex, ey, x0, y0):
        return x0 + (np.asarray(ex) + 0.5 * self.M) * self.scale, y0 + (np.asarray(ey) + 0.5 * self.M) * self.scale

    def _sky_ground(self, s):
        """The camera panel with sky and ground: ground where the viewing ray points below the horizon.

        A pixel's ray is ``p^c = (eps_x, eps_y, f)``; its vehicle-1 down component,
        row 3 of ``(R_v1^c)^T p^c`` (Sec III-C), is linear in the pixel, so the ground is
        the image rectangle clipped by a half-plane (drawn as a polygon).
        """
        R = R_v1_c(s[GAMMA], s[PHI], self.az, self.el)
        a, b, c = R[0, 2], R[1, 2], R[2, 2]  # third row of R^T
        half = 0.5 * self.M
        corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
        down = [a * x + b * y + c * self.f for x, y in corners]
        poly = []
        for k in range(4):  # Sutherland-Hodgman against down > 0
            (x1, y1), (x2, y2), v1, v2 = corners[k], corners[(k + 1) % 4], down[k], down[(k + 1) % 4]
            if v1 > 0:
                poly.append((x1, y1))
            if (v1 > 0) != (v2 > 0):
                t = v1 / (v1 - v2)
                poly.append((x1 + t * (x2 - x1), y1 + t * (y2 - y1)))
        img = Image.new("RGB", (PANEL, PANEL), SKY)
        if len(poly) >= 3:
            px, py = self._to_panel([p[0] for p in poly], [p[1] for p in poly], 0, 0)
            ImageDraw.Draw(img).polygon(list(zip(px.tolist(), py.tolist(), strict=True)), fill=GROUND)
        return img

    def _put_chars(self, img, xy, text, fill, font):
        """Draw ``text`` glyph by glyph from a per-character cache (no kerning: fine for read-outs)."""
        x, y = xy
        for ch in text:
            key = (ch, id(font))
            glyph = self._glyphs.get(key)
            if glyph is None:
                glyph = (self._mask(ch, font) if not ch.isspace() else None, font.getlength(ch))
                self._glyphs[key] = glyph
            if glyph[0] is not None:
                img.paste(fill, (int(round(x)), int(y)), glyph[0])
            x += glyph[1]

    @staticmethod
    def _mask(text, font):
        _, _, r, b = font.getbbox(text)
        mask = Image.new("L", (max(int(math.ceil(r)), 1), max(int(math.ceil(b)), 1)), 0)
        ImageDraw.Draw(mask).text((0, 0), text, fill=255, font=font)
        return mask

    def _put(self, img, xy, text, fill, font):
        """Draw ``text`` at ``xy``; each (text, colour, font) is rasterised once and cached."""
        key = (text, fill, id(font))
        mask = self._text_cache.get(key)
        if mask is None:
            mask = self._mask(text, font)
            if len(self._text_cache) > 512:
                self._text_cache.clear()
            self._text_cache[key] = mask
        img.paste(fill, (int(round(xy[0])), int(round(xy[1]))), mask)

    def _camera_panel(self, img, x0, y0, states, obs):
        d = ImageDraw.Draw(img)
        M, half = self.M, 0.5 * self.M
        # horizon line: rays with zero elevation, eta across the view
        s = states[-1]
        eta = np.linspace(-math.pi, math.pi, 361)
        # (arrays here: the kernels' results are typed float or array)
        hx, hy, hz = map(
            np.asarray, camera.angles_to_pixels(eta, np.zeros_like(eta), s[PHI], s[GAMMA], self.f, self.az, self.el)
        )
        ok = (hz > 1e-6) & (np.abs(hx) < 4 * M) & (np.abs(hy) < 4 * M)
        if ok.sum() >= 2:
            px, py = self._to_panel(hx[ok], hy[ok], x0, y0)
            pts = list(zip(px.tolist(), py.tolist(), strict=True))
            d.line(pts, fill=HORIZON, width=1)
        # trail of true target pixels
        tail = states[-TRAIL:]
        dv = geometry.relative_v1(tail)
        tx, ty, tz = camera.project(dv, tail[:, GAMMA], tail[:, PHI], self.f, self.az, self.el)
        vis = np.asarray(camera.in_view(tx, ty, tz, M))
        px, py = self._to_panel(tx, ty, x0, y0)
        for k in np.flatnonzero(vis[:-1]):
            r = 1.5
            d.ellipse([px[k] - r, py[k] - r, px[k] + r, py[k] + r], fill=TRAIL_C)
        # image centre cross
        cx, cy = self._to_panel(0.0, 0.0, x0, y0)
        L = 12
        d.line([cx - L, cy, cx + L, cy], fill=CROSS, width=2)
        d.line([cx, cy - L, cx, cy + L], fill=CROSS, width=2)
        # the latest detection (what the policy sees), a ring
        if obs[2] > 0.5 or obs[3] > 0:
            mx, my = self._to_panel(obs[0] * half, obs[1] * half, x0, y0)
            r = 9
            col = DETECT if obs[2] > 0.5 else DIM
            d.ellipse([mx - r, my - r, mx + r, my + r], outline=col, width=2)
        # the target at its true pixel
        if vis[-1]:
            r = 5
            d.ellipse([px[-1] - r, py[-1] - r, px[-1] + r, py[-1] + r], fill=TARGET, outline=(255, 255, 255))
        # FOV border
        d.rectangle([x0, y0, x0 + PANEL - 1, y0 + PANEL - 1], outline=BORDER, width=2)
        # a legend band at the top
        d.rectangle([x0 + 2, y0 + 2, x0 + PANEL - 3, y0 + 21], fill=(20, 22, 28))
        self._put(img, (x0 + 8, y0 + 5), "camera", TEXT, self._font)
        lx, ly = x0 + 80, y0 + 12
        d.ellipse([lx - 4, ly - 4, lx + 4, ly + 4], fill=TARGET, outline=(255, 255, 255))
        self._put(img, (lx + 8, ly - 7), "target (true)", TEXT, self._small)
        lx += 100
        d.ellipse([lx - 5, ly - 5, lx + 5, ly + 5], outline=DETECT, width=2)
        self._put(img, (lx + 9, ly - 7), "detection (observed)", TEXT, self._small)
        lx += 140
        d.line([lx - 6, ly, lx + 6, ly], fill=CROSS, width=2)
        d.line([lx, ly - 6, lx, ly + 6], fill=CROSS, width=2)
        self._put(img, (lx + 10, ly - 7), "centre", TEXT, self._small)
        if not vis[-1]:
            d.rectangle([x0 + PANEL / 2 - 70, y0 + PANEL - 30, x0 + PANEL / 2 + 70, y0 + PANEL - 10], fill=(20, 22, 28))
            self._put(img, (x0 + PANEL / 2 - 56, y0 + PANEL - 27), "target out of view", TARGET, self._font)

    # ------------------------------------------------------------------ map
    def _map_panel(self, img, x0, y0, states):
        d = ImageDraw.Draw(img)
        uav_e, uav_n = states[:, PE], states[:, PN]
        tgt_e, tgt_n = states[:, TE], states[:, TN]
        es = np.concatenate([uav_e, tgt_e])
        ns = np.concatenate([uav_n, tgt_n])
        span = max(es.max() - es.min(), ns.max() - ns.min(), 100.0) * 1.15
        ce, cn = 0.5 * (es.max() + es.min()), 0.5 * (ns.max() + ns.min())
        k = PANEL / span  # panel px per metre

        def to_px(e: npt.ArrayLike, n: npt.ArrayLike) -> tuple[Any, Any]:  # floats or arrays, as (e, n)
            return x0 + PANEL / 2 + (np.asarray(e) - ce) * k, y0 + PANEL / 2 - (np.asarray(n) - cn) * k

        # grid
        step = _nice_step(span)
        e_lo, e_hi = ce - span / 2, ce + span / 2
        n_lo, n_hi = cn - span / 2, cn + span / 2
        for e in np.arange(math.ceil(e_lo / step) * step, e_hi, step):
            X, _ = to_px(e, 0.0)
            d.line([X, y0, X, y0 + PANEL - 1], fill=GRID)
        for n in np.arange(math.ceil(n_lo / step) * step, n_hi, step):
            _, Y = to_px(0.0, n)
            d.line([x0, Y, x0 + PANEL - 1, Y], fill=GRID)
        # camera horizontal field of view from the UAV (a wedge, 1/4 of the panel long)
        s = states[-1]
        ux, uy = to_px(s[PE], s[PN])
        half_fov = math.radians(self.config.camera.fov_deg) / 2
        axis = s[CHI] + self.az
        reach = PANEL * 0.25
        wedge = [(ux, uy)]
        for a in np.linspace(axis - half_fov, axis + half_fov, 16):
            wedge.append((ux + reach * math.sin(a), uy - reach * math.cos(a)))
        d.polygon(wedge, fill=(60, 70, 90), outline=(90, 104, 130))
        # trajectories
        for e, n, col in ((uav_e, uav_n, UAV_C), (tgt_e, tgt_n, TARGET_PATH)):
            X, Y = to_px(e, n)
            if len(X) >= 2:
                d.line(list(zip(X.tolist(), Y.tolist(), strict=True)), fill=col, width=2)
            r = 3
            d.ellipse([X[0] - r, Y[0] - r, X[0] + r, Y[0] + r], outline=col, width=1)  # start
        # target now
        tx, ty = to_px(s[TE], s[TN])
        d.ellipse([tx - 5, ty - 5, tx + 5, ty + 5], fill=TARGET, outline=(255, 255, 255))
        # UAV now: a triangle along its course
        c, sn = math.cos(s[CHI]), math.sin(s[CHI])

        def rot(f: float, r: float) -> tuple[float, float]:  # forward / right body offsets [px] -> panel
            return ux + f * sn + r * c, uy - f * c + r * sn

        d.polygon([rot(11, 0), rot(-7, 7), rot(-4, 0), rot(-7, -7)], fill=UAV_C, outline=(255, 255, 255))
        # frame, labels, scale bar, north arrow
        d.rectangle([x0, y0, x0 + PANEL - 1, y0 + PANEL - 1], outline=(90, 94, 104), width=1)
        d.rectangle([x0 + 1, y0 + 1, x0 + PANEL - 2, y0 + 21], fill=(24, 26, 32))
        self._put(img, (x0 + 8, y0 + 5), "map (North up)", TEXT, self._font)
        bx, by = x0 + 12, y0 + PANEL - 14
        d.line([bx, by, bx + step * k, by], fill=TEXT, width=2)
        d.line([bx, by - 4, bx, by + 4], fill=TEXT, width=1)
        d.line([bx + step * k, by - 4, bx + step * k, by + 4], fill=TEXT, width=1)
        self._put(img, (bx + 4, by - 17), f"{step:g} m", TEXT, self._small)
        ax_, ay_ = x0 + PANEL - 18, y0 + 40
        d.polygon([(ax_, ay_ - 12), (ax_ - 5, ay_), (ax_ + 5, ay_)], fill=TEXT)
        self._put(img, (ax_ - 4, ay_ + 2), "N", TEXT, self._small)
        ly = y0 + 5
        d.line([x0 + 120, ly + 7, x0 + 138, ly + 7], fill=UAV_C, width=3)
        self._put(img, (x0 + 142, ly), "UAV", UAV_C, self._small)
        d.line([x0 + 176, ly + 7, x0 + 194, ly + 7], fill=TARGET_PATH, width=3)
        self._put(img, (x0 + 198, ly), "target", TARGET_PATH, self._small)
        d.polygon([(x0 + 250, ly + 2), (x0 + 268, ly + 2), (x0 + 259, ly + 13)], fill=(60, 70, 90))
        self._put(img, (x0 + 272, ly), "camera FOV", DIM, self._small)

    # ------------------------------------------------------------------ text
    def _text(self, img, s, obs, truth, ended):
        """Header and footer read-outs (they change every frame: drawn from cached glyphs)."""
        r, eta, xi, _ = (float(v) for v in geometry.relative_geometry(s))
        t = float(truth["time"])
        ex, ey = (float(v) for v in truth["pixel_true"])
        deg = math.degrees
        y, x = HEADER + PANEL + 8, 2 * MARGIN + PANEL
        lines = [
            ((MARGIN, 7), f"t = {t:6.2f} s    range = {r:6.1f} m    altitude = {-s[PD]:6.1f} m", self._font),
            (
                (MARGIN, y),
                f"phi = {deg(s[PHI]):6.1f} deg   gamma = {deg(s[GAMMA]):6.1f} deg   chi = {deg(s[CHI]):7.1f} deg",
                self._font,
            ),
            (
                (MARGIN, y + 17),
                f"target pixel ({ex:7.1f}, {ey:7.1f}) px   eta = {deg(eta):6.1f} deg   xi = {deg(xi):6.1f} deg",
                self._font,
            ),
            (
                (x, y),
                f"UAV (N, E) = ({s[PN]:7.1f}, {s[PE]:7.1f}) m   target (N, E) = ({s[TN]:7.1f}, {s[TE]:7.1f}) m",
                self._small,
            ),
            (
                (x, y + 17),
                f"target speed {s[TV]:5.1f} m/s, heading {deg(s[TH]):7.1f} deg   "
                f"detected: {'yes' if obs[2] > 0.5 else 'no'}",
                self._small,
            ),
        ]
        for xy, text, font in lines:
            self._put_chars(img, xy, text, TEXT, font)
        if ended:
            self._put(img, (x, 7), "episode over", TARGET, self._font)
