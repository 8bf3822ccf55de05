"""Seeded synthetic drone video with ground truth: the stand-in for a real camera.

The scene is an overhead view of textured terrain. Target trajectories are integrated in ground
metres once, at construction, from their motion models; each frame is then rendered by cropping
the pre-rendered terrain (camera drift is a moving crop), blending the targets' sprites at their
sub-pixel positions, drawing occluders over them, and applying illumination gain and sensor noise.
Everything random comes from one seed, split into independent streams per concern, so the same
seed gives byte-identical frames and changing, say, the noise leaves the trajectories alone.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from pipeline.errors import ConfigError
from pipeline.types import Box, Frame, Georeference, HomePoint, TruthTarget
from replay.scenario import LOOKS, MOTIONS, ScenarioSpec, TargetGroup

_STOP_GO_ACCEL = 3.0  # m/s^2 braking and pick-up of stop-and-go targets
_NOISE_BANK = 8  # pre-drawn noise images, picked per frame by the seed
_EDGE = 4.0  # px kept between a bouncing target's box and the frame edge
_LOOK_AHEAD_S = 1.0  # a target that would leave the frame this soon turns back in ...
_STEER_RATE = math.radians(90.0)  # ... at this turn rate, as a vehicle would


@dataclass(frozen=True)
class _Mover:
    """One target's sampled parameters."""

    motion: str
    speed: float
    heading_deg: float
    turn_rate: float  # rad/s
    accel_std: float
    go_s: float
    stop_s: float
    w: float
    h: float
    growth: float
    look: str
    start_px: tuple[float, float]


class SyntheticScene:
    """Frames of one scenario for one seed; iterate it, or index it with `frame(i)`."""

    def __init__(self, spec: ScenarioSpec, seed: int = 0, home: HomePoint | None = None) -> None:
        self.spec = spec.validate()
        try:
            self.seed = operator.index(seed)
        except TypeError:
            self.seed = -1
        if self.seed < 0 or isinstance(seed, bool):
            raise ConfigError(f"the seed must be a whole number >= 0, got {seed!r}")
        self.home = home or HomePoint()
        streams = np.random.SeedSequence(self.seed).spawn(5)
        self._rng_targets, self._rng_look, self._rng_terrain, self._rng_noise, self._rng_occ = (
            np.random.default_rng(s) for s in streams
        )
        n = spec.frame_count
        self.times = np.arange(n) / spec.fps
        drift = np.asarray(spec.camera_drift_px_s) * self.times[:, None]
        self._crop = np.round(drift).astype(np.int64)  # frame i shows canvas from crop[i] + pad
        self._pad = np.maximum(0, -self._crop.min(axis=0)) + 8
        extent = self._crop.max(axis=0) - self._crop.min(axis=0) + 16
        self._canvas_size = (spec.width + int(extent[0]), spec.height + int(extent[1]))
        self._movers = self._sample_movers()
        self._pos, self._vel, self._scale = self._integrate()
        self._sprites = [self._render_sprite(m) for m in self._movers]
        self._occluders = self._place_occluders()
        self._gain = 1.0 + spec.illumination_amplitude * np.sin(
            2 * math.pi * self.times / spec.illumination_period_s
        )
        self._noise_index = self._rng_noise.integers(0, _NOISE_BANK, size=n)
        # This scene's georeferences by crop (drift is slow: few distinct). Kept by the scene, not
        # in a class-wide cache, which would hold the last scenes (terrain and noise bank, ~13 MB
        # each) alive after their missions.
        self._georefs: dict[tuple[int, int], Georeference] = {}

    def __len__(self) -> int:
        return self.spec.frame_count

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(i) for i in range(len(self)))

    # -- geometry -------------------------------------------------------------------------------

    def georef(self, i: int) -> Georeference:
        """Frame i's pixel -> ground map: the home point's pixel moves against the camera drift."""
        return self._georef_at(int(self._crop[i, 0]), int(self._crop[i, 1]))

    def _georef_at(self, cx: int, cy: int) -> Georeference:
        georef = self._georefs.get((cx, cy))
        if georef is None:
            hx, hy = self.spec.home_px
            s = self.spec.metres_per_pixel
            georef = Georeference.overhead(s, (hx - cx, hy - cy), self.home)
            self._georefs[(cx, cy)] = georef
        return georef

    def _ground_to_frame_px(self, i: int, ground: np.ndarray) -> np.ndarray:
        s, (hx, hy) = self.spec.metres_per_pixel, self.spec.home_px
        cx, cy = self._crop[i]
        x = hx - cx + ground[..., 0] / s
        y = hy - cy - ground[..., 1] / s
        return np.stack([x, y], axis=-1)

    def _frame_px_to_ground(self, i: int, px: np.ndarray) -> np.ndarray:
        s, (hx, hy) = self.spec.metres_per_pixel, self.spec.home_px
        cx, cy = self._crop[i]
        return np.stack([(px[..., 0] - hx + cx) * s, -(px[..., 1] - hy + cy) * s], axis=-1)

    # -- targets --------------------------------------------------------------------------------

    def _sample_movers(self) -> list[_Mover]:
        rng, spec = self._rng_targets, self.spec
        movers: list[_Mover] = []
        placed: list[tuple[float, float, float]] = []
        for group in spec.targets:
            for _ in range(group.count):
                k = len(movers)
                movers.append(self._sample_mover(group, k, rng, placed))
        return movers

    def _sample_mover(
        self, g: TargetGroup, k: int, rng: np.random.Generator, placed: list
    ) -> _Mover:
        spec = self.spec
        motion = MOTIONS[k % len(MOTIONS)] if g.motion == "mixed" else g.motion
        look = LOOKS[k % len(LOOKS)] if g.look == "mixed" else g.look
        side = rng.uniform(*g.size_px)
        w, h = (side * 1.8, side) if look == "car" else (side, side * rng.uniform(0.75, 1.0))
        heading = g.heading_deg if g.heading_deg is not None else rng.uniform(0.0, 360.0)
        if look == "car" and abs(math.sin(math.radians(heading))) < 0.7:
            w, h = h, w  # a car points along its (mostly north-south) direction of travel
        grow = max(1.0, g.growth)
        margin = 0.5 * max(w, h) * grow + _EDGE + 2
        start = g.start_px
        if start is None:  # a free spot inside the frame, away from home and from other targets
            for _ in range(50):
                start = (
                    rng.uniform(margin, spec.width - margin),
                    rng.uniform(margin, spec.height - margin),
                )
                clear = all(math.dist(start, p[:2]) > 0.6 * (p[2] + max(w, h)) for p in placed)
                if clear and math.dist(start, spec.home_px) > 2.0 * max(w, h):
                    break
        assert start is not None  # given, or drawn at least once above
        placed.append((start[0], start[1], max(w, h)))
        return _Mover(
            motion=motion,
            speed=rng.uniform(*g.speed_m_s),
            heading_deg=heading,
            turn_rate=math.radians(rng.uniform(*g.turn_rate_deg_s)),
            accel_std=g.accel_std_m_s2,
            go_s=rng.uniform(*g.go_s),
            stop_s=rng.uniform(*g.stop_s),
            w=w,
            h=h,
            growth=g.growth,
            look=look,
            start_px=(float(start[0]), float(start[1])),
        )

    def _integrate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions and velocities (frames x targets x 2, ground metres) and size factors."""
        spec, movers = self.spec, self._movers
        n, m, dt = spec.frame_count, len(movers), 1.0 / spec.fps
        pos = np.zeros((n, m, 2))
        vel = np.zeros((n, m, 2))
        if m == 0:
            return pos, vel, np.ones((n, 0))
        p = self._frame_px_to_ground(0, np.array([mv.start_px for mv in movers]))
        hdg = np.radians([mv.heading_deg for mv in movers])
        v0 = np.array([mv.speed for mv in movers])
        v = np.stack([v0 * np.sin(hdg), v0 * np.cos(hdg)], axis=1)  # compass -> (east, north)
        kind = np.array([MOTIONS.index(mv.motion) for mv in movers])
        turn = np.array([mv.turn_rate for mv in movers])
        accel_std = np.array([mv.accel_std for mv in movers])
        go = np.array([mv.go_s for mv in movers])
        stop = np.array([mv.stop_s for mv in movers])
        moving = np.ones(m, dtype=bool)
        phase_t = np.zeros(m)
        speed = v0.copy()  # stop-and-go's current speed along its heading
        progress = np.arange(n) / max(n - 1, 1)
        growth = np.array([mv.growth for mv in movers])
        scale = 1.0 + (growth[None, :] - 1.0) * progress[:, None]
        half = 0.5 * np.array([[mv.w, mv.h] for mv in movers])
        noise = self._rng_targets.standard_normal((n, m, 2))
        ct, ra, sg = (MOTIONS.index(k) for k in ("coordinated-turn", "random-accel", "stop-and-go"))
        for i in range(n):
            pos[i], vel[i] = p, v
            # Coordinated turn: the velocity vector rotates at the turn rate (clockwise > 0).
            a = np.where(kind == ct, -turn * dt, 0.0)
            c, s = np.cos(a), np.sin(a)
            v = np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=1)
            # Random acceleration: velocity random walk, speed held within [0.3, 1.6] x nominal.
            dv = accel_std[:, None] * math.sqrt(dt) * noise[i]
            v = np.where((kind == ra)[:, None], v + dv, v)
            sp = np.hypot(v[:, 0], v[:, 1])
            lim = np.clip(sp, 0.3 * v0, 1.6 * v0)
            rescale = (lim / np.maximum(sp, 1e-9))[:, None]
            v = np.where(((kind == ra) & (sp > 0))[:, None], v * rescale, v)
            # Stop-and-go: drive for go_s, brake, wait stop_s, pick up again.
            phase_t += np.where(moving | (speed <= 0.0), dt, 0.0)  # the wait starts once stopped
            flip = (kind == sg) & (phase_t >= np.where(moving, go, stop))
            moving ^= flip
            phase_t[flip] = 0.0
            want = np.where(moving, v0, 0.0)
            speed = speed + np.clip(want - speed, -_STOP_GO_ACCEL * dt, _STOP_GO_ACCEL * dt)
            v_sg = np.stack([speed * np.sin(hdg), speed * np.cos(hdg)], axis=1)
            v = np.where((kind == sg)[:, None], v_sg, v)
            p = p + v * dt
            if spec.keep_in_frame and i + 1 < n:
                v = self._steer_inwards(i + 1, p, v, half * scale[i + 1][:, None], dt)
                p, v = self._bounce(i + 1, p, v, half * scale[i + 1][:, None])
            # A stopped target keeps the heading it will resume along (bounces included).
            hdg = np.where(np.hypot(v[:, 0], v[:, 1]) > 0, np.arctan2(v[:, 0], v[:, 1]), hdg)
        return pos, vel, scale

    def _steer_inwards(
        self, i: int, p: np.ndarray, v: np.ndarray, half: np.ndarray, dt: float
    ) -> np.ndarray:
        """Turn targets about to leave frame i towards its centre at a bounded rate."""
        spec = self.spec
        ahead = self._ground_to_frame_px(i, p + v * _LOOK_AHEAD_S)
        size = np.array([spec.width, spec.height])
        leaving = np.any((ahead < half + _EDGE) | (ahead > size - half - _EDGE), axis=1)
        centre = self._frame_px_to_ground(i, size / 2.0)
        to_centre = centre - p
        # Signed angle from the velocity to the centre; turn by at most the steering rate.
        cross = v[:, 0] * to_centre[:, 1] - v[:, 1] * to_centre[:, 0]
        dot = (v * to_centre).sum(axis=1)
        angle = np.arctan2(cross, dot)
        turn = np.where(leaving, np.clip(angle, -_STEER_RATE * dt, _STEER_RATE * dt), 0.0)
        c, s = np.cos(turn), np.sin(turn)
        return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=1)

    def _bounce(
        self, i: int, p: np.ndarray, v: np.ndarray, half: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Reflect targets off the edges of frame i: the last resort when steering was too slow."""
        px = self._ground_to_frame_px(i, p)
        lo = half + _EDGE
        hi = np.array([self.spec.width, self.spec.height]) - half - _EDGE
        vpx = np.stack([v[:, 0], -v[:, 1]], axis=1)  # image y runs against north
        out = ((px < lo) & (vpx < 0)) | ((px > hi) & (vpx > 0))
        v = np.where(out, -v, v)
        px = np.clip(px, lo, np.maximum(lo, hi))
        return self._frame_px_to_ground(i, px), v

    def trajectories(self) -> np.ndarray:
        """Every target's ground position in every frame (frames x targets x 2, m): the truth of
        any frame, future ones included, without rendering it (integrated at construction)."""
        return self._pos.copy()

    def truth(self, i: int) -> tuple[TruthTarget, ...]:
        """Ground truth of every target in frame i."""
        if not self._movers:
            return ()
        s = self.spec.metres_per_pixel
        centre = self._ground_to_frame_px(i, self._pos[i])
        drift = np.asarray(self.spec.camera_drift_px_s)
        out = []
        for k, mv in enumerate(self._movers):
            w, h = mv.w * self._scale[i, k], mv.h * self._scale[i, k]
            box = Box.from_center(float(centre[k, 0]), float(centre[k, 1]), w, h)
            ve, vn = self._vel[i, k]
            cx, cy = centre[k]
            out.append(
                TruthTarget(
                    target_id=k + 1,  # ids start at 1, as the tracker's and the console's
                    box=box,
                    velocity_px=(float(ve / s - drift[0]), float(-vn / s - drift[1])),
                    position_m=(float(self._pos[i, k, 0]), float(self._pos[i, k, 1])),
                    velocity_m=(float(ve), float(vn)),
                    in_frame=bool(0 <= cx < self.spec.width and 0 <= cy < self.spec.height),
                    occluded=self._occluded_share(i, box),
                )
            )
        return tuple(out)

    # -- rendering ------------------------------------------------------------------------------

    def frame(self, i: int) -> Frame:
        if not 0 <= i < len(self):
            raise IndexError(f"frame {i} outside 0..{len(self) - 1}")
        spec = self.spec
        ox, oy = self._crop[i] + self._pad
        img = self._terrain[oy : oy + spec.height, ox : ox + spec.width].copy()
        centre = self._ground_to_frame_px(i, self._pos[i]) if self._movers else None
        for k, sprite in enumerate(self._sprites):  # a sprite per mover: then centre is set
            assert centre is not None
            scale = self._scale[i, k]
            _blend(img, sprite, float(centre[k, 0]), float(centre[k, 1]), scale)
        for occ in self._occluders:
            _blend(img, occ.sprite, occ.x - (ox - self._pad[0]), occ.y - (oy - self._pad[1]), 1.0)
        if self._gain[i] != 1.0:
            img = cv2.convertScaleAbs(img, alpha=float(self._gain[i]))
        if spec.noise_std > 0:  # signed noise as two saturating uint8 steps: +max(n,0), -max(-n,0)
            up, down = self._noise_bank[self._noise_index[i]]
            img = cv2.subtract(cv2.add(img, up), down)
        return self._frame(i, img)

    def truth_frames(self) -> Iterator[Frame]:
        """The frames without pixels (a blank, read-only image): for runs that observe ground truth
        and never look at the picture, at a fraction of the rendering cost."""
        blank = np.broadcast_to(np.zeros(1, np.uint8), (self.spec.height, self.spec.width, 3))
        return (self._frame(i, blank) for i in range(len(self)))

    def _frame(self, i: int, image: np.ndarray) -> Frame:
        return Frame(
            index=i,
            timestamp=float(self.times[i]),
            image=image,
            georef=self.georef(i),
            truth=self.truth(i),
        )

    @cached_property
    def _terrain(self) -> np.ndarray:
        return _render_terrain(self._rng_terrain, *self._canvas_size)

    @cached_property
    def _noise_bank(self) -> np.ndarray:
        shape = (self.spec.height, self.spec.width, 3)
        bank = np.empty((_NOISE_BANK, 2, *shape), np.uint8)
        # One image at a time (the same draws in the same order as the whole bank at once): the
        # float64 bank and its temporaries at once peaked at ~300 MB per 640x480 scene.
        for k in range(_NOISE_BANK):
            noise = np.round(self._rng_noise.normal(0.0, self.spec.noise_std, size=shape))
            np.clip(noise, -255, 255, out=noise)
            bank[k, 0] = np.maximum(noise, 0)
            bank[k, 1] = np.maximum(-noise, 0)
        return bank

    def _render_sprite(self, mv: _Mover) -> np.ndarray:
        """A BGRA sprite at the target's largest size; alpha is the target's soft outline."""
        rng = self._rng_look
        grow = max(1.0, mv.growth)
        w, h = max(2, round(mv.w * grow)), max(2, round(mv.h * grow))
        hue = rng.uniform(0, 180)
        base = cv2.cvtColor(
            np.array([[[hue, rng.uniform(120, 255), rng.uniform(90, 240)]]], np.uint8),
            cv2.COLOR_HSV2BGR,
        )[0, 0].astype(np.float32)
        tex = _smooth_noise(rng, h, w, cells=max(2, min(w, h) // 5))
        body = np.clip(base[None, None, :] * (0.65 + 0.7 * tex[..., None]), 0, 255)
        alpha: np.ndarray = np.zeros((h, w), np.float32)
        if mv.look == "car":
            r = max(1, min(w, h) // 5)
            cv2.rectangle(alpha, (0, r), (w - 1, h - 1 - r), 1.0, -1)
            cv2.rectangle(alpha, (r, 0), (w - 1 - r, h - 1), 1.0, -1)
            for cxy in ((r, r), (w - 1 - r, r), (r, h - 1 - r), (w - 1 - r, h - 1 - r)):
                cv2.circle(alpha, cxy, r, 1.0, -1)
            # Cabin and windscreen: darker panes across the car's length.
            long_axis_x = w >= h
            a, b = (w, h) if long_axis_x else (h, w)
            c0, c1 = int(a * 0.3), int(a * 0.62)
            pane = (slice(int(b * 0.18), int(b * 0.82)), slice(c0, c1))
            glass = body[pane] if long_axis_x else body[pane[::-1]]
            glass *= 0.35
            edge = (slice(int(b * 0.18), int(b * 0.82)), slice(c1 - max(1, a // 14), c1))
            (body[edge] if long_axis_x else body[edge[::-1]])[:] = 30
        else:
            cv2.ellipse(
                alpha,
                (w // 2, h // 2),
                (max(1, w // 2 - 1), max(1, h // 2 - 1)),
                0,
                0,
                360,
                1.0,
                -1,
            )
            ring = np.zeros_like(alpha)
            cv2.ellipse(ring, (w // 2, h // 2), (max(1, w // 4), max(1, h // 4)), 0, 0, 360, 1.0, 2)
            body *= (1.0 - 0.5 * ring)[..., None]
        alpha = cv2.GaussianBlur(alpha, (3, 3), 0.8)
        return np.dstack([body, alpha * 255.0]).round().astype(np.uint8)

    def _place_occluders(self) -> list[_Occluder]:
        rng = self._rng_occ
        cw, ch = self._canvas_size
        out = []
        for _ in range(self.spec.occluders):
            size = int(rng.uniform(50, 90))
            tex = _smooth_noise(rng, size, size, cells=6)
            green = np.array([40, 95, 35], np.float32)
            body = green[None, None, :] * (0.55 + 0.8 * tex[..., None])
            alpha: np.ndarray = np.zeros((size, size), np.float32)
            for _ in range(5):  # a canopy is a cluster of overlapping crowns
                c = rng.uniform(0.3, 0.7, size=2) * size
                cv2.circle(alpha, (int(c[0]), int(c[1])), int(size * rng.uniform(0.18, 0.3)), 1, -1)
            alpha = cv2.GaussianBlur(alpha, (5, 5), 1.5)
            x = rng.uniform(0.15, 0.85) * cw - self._pad[0]
            y = rng.uniform(0.15, 0.85) * ch - self._pad[1]
            sprite = np.clip(np.dstack([body, alpha * 255.0]), 0, 255).round().astype(np.uint8)
            out.append(_Occluder(sprite, float(x), float(y)))
        return out

    def _occluded_share(self, i: int, box: Box) -> float:
        if not self._occluders or box.w <= 0 or box.h <= 0:
            return 0.0
        cx, cy = self._crop[i]
        hidden = 0.0
        for occ in self._occluders:  # frame-0 coordinates of the occluder's centre
            ox, oy = occ.x - cx, occ.y - cy
            half = occ.sprite.shape[0] / 2
            ix = max(0.0, min(box.x + box.w, ox + half) - max(box.x, ox - half))
            iy = max(0.0, min(box.y + box.h, oy + half) - max(box.y, oy - half))
            if ix * iy > 0:
                x0 = int(max(box.x, ox - half) - (ox - half))
                y0 = int(max(box.y, oy - half) - (oy - half))
                patch = occ.sprite[y0 : y0 + max(1, int(iy)), x0 : x0 + max(1, int(ix)), 3]
                hidden += float(patch.mean(dtype=np.float64) / 255.0) * ix * iy
        return min(1.0, hidden / (box.w * box.h))


@dataclass(frozen=True)
class _Occluder:
    sprite: np.ndarray  # BGRA uint8
    x: float  # centre, in frame-0 pixel coordinates
    y: float


def _blend(img: np.ndarray, sprite: np.ndarray, cx: float, cy: float, scale: float) -> None:
    """Alpha-blend a BGRA sprite centred at sub-pixel (cx, cy), clipped to the image."""
    sh, sw = sprite.shape[:2]
    # Resample the sprite so its centre lands exactly on (cx, cy): one affine warp, scale included.
    out_w, out_h = math.ceil(sw * scale) + 2, math.ceil(sh * scale) + 2
    x0, y0 = math.floor(cx - out_w / 2), math.floor(cy - out_h / 2)
    M = np.array(
        [[scale, 0, cx - x0 - scale * sw / 2], [0, scale, cy - y0 - scale * sh / 2]], np.float32
    )
    H, W = img.shape[:2]
    ax0, ay0, ax1, ay1 = max(0, x0), max(0, y0), min(W, x0 + out_w), min(H, y0 + out_h)
    if ax0 >= ax1 or ay0 >= ay1:
        return
    warped = cv2.warpAffine(
        sprite,
        M,
        (out_w, out_h),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    part = warped[ay0 - y0 : ay1 - y0, ax0 - x0 : ax1 - x0]
    a = part[..., 3].astype(np.float32) * (1.0 / 255.0)
    roi = img[ay0:ay1, ax0:ax1]
    roi[:] = cv2.blendLinear(np.ascontiguousarray(part[..., :3]), roi.copy(), a, 1.0 - a)


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cells: int) -> np.ndarray:
    """Value noise in [0, 1]: a coarse random grid upsampled with bicubic interpolation."""
    grid = rng.random((cells + 1, cells + 1)).astype(np.float32)
    up = cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
    return np.clip(up, 0.0, 1.0)


def _render_terrain(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """Terrain-like texture: fractal value noise coloured as fields and soil, with roads."""
    height_map = np.zeros((height, width), np.float32)
    amp, total = 1.0, 0.0
    for octave in range(6):  # fractal sum: each octave twice as fine, 0.55x as strong
        cells = 3 * 2**octave
        grid = rng.random((cells + 1, int(cells * width / height) + 1)).astype(np.float32)
        height_map += amp * cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= 0.55
    height_map /= total
    moisture = _smooth_noise(rng, height, width, cells=5)
    grass = np.array([60, 130, 80], np.float32)
    soil = np.array([70, 110, 150], np.float32)
    mix = np.clip((moisture - 0.25) * 1.6, 0, 1)[..., None]
    img = (grass * mix + soil * (1 - mix)) * (0.6 + 0.8 * height_map[..., None])
    fine = rng.normal(0, 9, size=(height, width, 1)).astype(np.float32)  # ground clutter
    img += cv2.GaussianBlur(fine, (3, 3), 0.7)[..., None]
    for _ in range(2):  # straight roads across the scene, with a centre line
        p0 = (int(rng.uniform(0, width)), 0)
        p1 = (int(rng.uniform(0, width)), height - 1)
        if rng.random() < 0.5:
            p0, p1 = (0, int(rng.uniform(0, height))), (width - 1, int(rng.uniform(0, height)))
        cv2.line(img, p0, p1, (105, 105, 110), int(rng.uniform(10, 18)), cv2.LINE_AA)
        cv2.line(img, p0, p1, (200, 200, 200), 1, cv2.LINE_AA)
    return np.clip(img, 0, 255).astype(np.uint8)
