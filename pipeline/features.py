"""Dense per-cell image features for correlation filters: FHOG, gray and Lab colour.

FHOG follows Felzenszwalb et al., "Object Detection with Discriminatively Trained Part-Based
Models" (TPAMI 2010), as KCF uses it: per-cell histograms of 18 contrast-sensitive gradient
orientations with bilinear spatial and orientation interpolation, normalised by the four 2x2
blocks around the cell and clipped at 0.2, then reduced to 31 channels (18 sensitive + 9
insensitive + 4 texture). Everything works on a batch of equal-size patches so that all targets of
a frame go through one call; the histogram loop is compiled with numba, and the kernels release
the GIL, so that a frame reader or the console's UI runs beside them on another core.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence

import cv2
import numba
import numpy as np

HOG_CHANNELS = 31
_ORIENTS = 18  # contrast-sensitive orientation bins over 360 degrees
_CLIP = 0.2  # Felzenszwalb's truncation of normalised histogram values
_TEXTURE_GAIN = 0.2357  # 1 / sqrt(18): keeps the 4 texture channels on the scale of the others
_ALIGN = 32  # pyramid regions start on multiples of this


def channel_count(colour: bool) -> int:
    """Channels per cell: FHOG, mean gray, and the Lab a/b means when `colour` is set."""
    return HOG_CHANNELS + 1 + (2 if colour else 0)


def extract_features(patches: np.ndarray, cell: int, colour: bool = True) -> np.ndarray:
    """(N, H, W, 3) BGR uint8 patches -> (N, C, H/cell, W/cell) float32 features.

    Channels first, so that each channel's 2-D FFT runs over contiguous memory.

    H and W must be multiples of `cell`. Channels: 31 FHOG, the cell's mean gray minus 0.5, and
    (with `colour`) Lab a and b of the cell's mean colour, centred and scaled to about +-0.5.
    """
    n, h, w, _ = patches.shape
    if h % cell or w % cell:
        raise ValueError(f"patch size {w}x{h} is not a multiple of the cell size {cell}")
    hc, wc = h // cell, w // cell
    stacked = patches.reshape(n * h, w, 3)  # one tall image: one cv2 call for the whole batch
    gray = cv2.cvtColor(stacked, cv2.COLOR_BGR2GRAY)
    out = np.empty((n, channel_count(colour), hc, wc), np.float32)
    fhog(gray.reshape(n, h, w), cell, out)  # FHOG into channels 0..30
    # Cells tile each patch exactly, so area-averaging the stack averages every cell of every patch.
    mean_gray = cv2.resize(gray, (wc, n * hc), interpolation=cv2.INTER_AREA)
    out[:, HOG_CHANNELS] = mean_gray.reshape(n, hc, wc) * (1.0 / 255.0) - 0.5
    if colour:  # Lab of the cell's mean colour: 1/cell^2 of the cost of averaging Lab pixels
        mean_bgr = cv2.resize(stacked, (wc, n * hc), interpolation=cv2.INTER_AREA)
        lab = cv2.cvtColor(mean_bgr, cv2.COLOR_BGR2LAB).astype(np.float32)
        ab = lab[..., 1:].reshape(n, hc, wc, 2).transpose(0, 3, 1, 2)
        out[:, HOG_CHANNELS + 1 :] = (ab - 128.0) / 64.0
    return out


def fhog(gray: np.ndarray, cell: int, out: np.ndarray | None = None) -> np.ndarray:
    """(N, H, W) uint8 gray -> (N, 31, H/cell, W/cell) Felzenszwalb HOG.

    With `out` (N, >= 31, H/cell, W/cell) the channels are written into its first 31.
    """
    if gray.ndim != 3 or gray.dtype != np.uint8:
        raise ValueError(f"fhog needs an (N, H, W) uint8 batch, got {gray.dtype} {gray.shape}")
    n, h, w = gray.shape
    if out is None:
        out = np.empty((n, HOG_CHANNELS, h // cell, w // cell), np.float32)
    magnitude, angle = _gradients(np.ascontiguousarray(gray))
    _normalise(_orientation_histograms(magnitude, angle, cell), out)
    return out


def _gradients(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradient magnitude and angle in [0, 2 pi] (cv2's vectorised phase)."""
    dx, dy, magnitude = _differences(gray)
    width = gray.shape[2]
    return magnitude, cv2.phase(dx.reshape(-1, width), dy.reshape(-1, width)).reshape(gray.shape)


@numba.njit(cache=True, nogil=True)
def _differences(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centred differences [-1, 0, 1] of gray/255 inside each patch, one-sided at its border,
    and the gradient magnitude sqrt(dx^2 + dy^2).

    Compiled without fastmath, so the magnitude is IEEE float32 arithmetic bit for bit (cv2's
    magnitude takes a different SIMD path by buffer alignment, and its last bit, then the
    tracker's boxes and the mission, varied from process to process).
    """
    n, h, w = gray.shape
    dx = np.empty((n, h, w), np.float32)
    dy = np.empty((n, h, w), np.float32)
    magnitude = np.empty((n, h, w), np.float32)
    s = np.float32(1.0 / 255.0)
    for k in range(n):
        for y in range(h):
            row, up, down = gray[k, y], gray[k, max(y - 1, 0)], gray[k, min(y + 1, h - 1)]
            ox, oy, om = dx[k, y], dy[k, y], magnitude[k, y]
            # The border columns apart, so that the interior loop has no bounds to clamp.
            for x in (0, w - 1):
                gx = np.float32(s * (np.float32(row[min(x + 1, w - 1)]) - row[max(x - 1, 0)]))
                gy = np.float32(s * (np.float32(down[x]) - up[x]))
                ox[x], oy[x], om[x] = gx, gy, np.sqrt(gx * gx + gy * gy)
            # In float32 throughout, the same numbers: a difference of two bytes times s is
            # exact in float64, so rounding it once to float32 is float32's own product.
            for x in range(1, w - 1):
                gx = s * np.float32(np.int32(row[x + 1]) - np.int32(row[x - 1]))
                gy = s * np.float32(np.int32(down[x]) - np.int32(up[x]))
                ox[x], oy[x], om[x] = gx, gy, np.sqrt(gx * gx + gy * gy)
    return dx, dy, magnitude


@numba.njit(cache=True, fastmath=True, nogil=True)
def _orientation_histograms(magnitude: np.ndarray, angle: np.ndarray, cell: int) -> np.ndarray:
    """Per-cell gradient-magnitude histograms over 18 orientations, bilinear in space and angle.

    Separable: a pixel row votes into one row of cell histograms (interpolated across x and
    angle), which is then split between the two cell rows above and below it (across y). That
    halves the scattered additions per pixel, the cost of this loop.
    """
    n, h, w = magnitude.shape
    hc, wc = h // cell, w // cell
    row_len = (wc + 2) * _ORIENTS  # a margin cell either side: no bound checks
    hist = np.zeros((n, hc + 2, row_len), np.float32)
    row = np.zeros(row_len, np.float32)
    col = np.empty(w, np.int64)  # offset of the left cell's histogram (+1 for the margin)
    col_w = np.empty(w, np.float32)  # weight of the right cell
    for x in range(w):
        fx = (x + 0.5) / cell - 0.5  # pixel centre in cell coordinates
        c = math.floor(fx)
        col[x] = (c + 1) * _ORIENTS
        col_w[x] = fx - c
    bins_per_rad = np.float32(_ORIENTS / (2.0 * math.pi))
    for k in range(n):
        for y in range(h):
            for x in range(w):
                fo = angle[k, y, x] * bins_per_rad
                o0 = int(fo)
                wo = fo - o0
                if o0 >= _ORIENTS:
                    o0 -= _ORIENTS
                o1 = o0 + 1
                if o1 == _ORIENTS:
                    o1 = 0
                right = magnitude[k, y, x] * col_w[x]
                left = magnitude[k, y, x] - right
                a, b = col[x], col[x] + _ORIENTS
                row[a + o0] += left * (1 - wo)
                row[a + o1] += left * wo
                row[b + o0] += right * (1 - wo)
                row[b + o1] += right * wo
            fy = (y + 0.5) / cell - 0.5
            r = math.floor(fy)
            wy = np.float32(fy - r)
            above, below = hist[k, r + 1], hist[k, r + 2]
            for i in range(row_len):
                above[i] += row[i] * (1 - wy)
                below[i] += row[i] * wy
                row[i] = 0.0
    # With its margin of one cell around: a contiguous array, which `_normalise` reads fast.
    return hist.reshape(n, hc + 2, wc + 2, _ORIENTS)


@numba.njit(cache=True, fastmath=True, nogil=True)
def _normalise(hist: np.ndarray, out: np.ndarray) -> None:
    """Block-normalise, clip and reduce 18-bin histograms to the 31 FHOG channels of `out`
    (N, >= 31, Hc, Wc), written in place so that callers need no copy. `hist` is
    (N, Hc + 2, Wc + 2, 18), a margin cell around (`_orientation_histograms`)."""
    n, hc, wc = hist.shape[0], hist.shape[1] - 2, hist.shape[2] - 2
    half = _ORIENTS // 2
    energy = np.zeros((n, hc, wc), np.float32)  # squared norm of the contrast-insensitive histogram
    for k in range(n):
        for i in range(hc):
            for j in range(wc):
                e = np.float32(0.0)
                for b in range(half):
                    v = hist[k, i + 1, j + 1, b] + hist[k, i + 1, j + 1, b + half]
                    e += v * v
                energy[k, i, j] = e
    clip = np.float32(_CLIP)
    for k in range(n):
        for i in range(hc):
            up, down = max(i - 1, 0), min(i + 1, hc - 1)
            for j in range(wc):
                left, right = max(j - 1, 0), min(j + 1, wc - 1)
                # 1 / norm of the four 2x2 blocks that contain cell (i, j), clamped at the borders.
                e = energy[k, i, j] + np.float32(1e-6)
                n0 = 1 / math.sqrt(e + energy[k, up, j] + energy[k, i, left] + energy[k, up, left])
                n1 = 1 / math.sqrt(
                    e + energy[k, up, j] + energy[k, i, right] + energy[k, up, right]
                )
                n2 = 1 / math.sqrt(
                    e + energy[k, down, j] + energy[k, i, left] + energy[k, down, left]
                )
                n3 = 1 / math.sqrt(
                    e + energy[k, down, j] + energy[k, i, right] + energy[k, down, right]
                )
                t0 = t1 = t2 = t3 = np.float32(0.0)
                for b in range(_ORIENTS):
                    h_b = hist[k, i + 1, j + 1, b]
                    v0, v1 = min(h_b * n0, clip), min(h_b * n1, clip)
                    v2, v3 = min(h_b * n2, clip), min(h_b * n3, clip)
                    out[k, b, i, j] = 0.5 * (v0 + v1 + v2 + v3)
                    t0, t1, t2, t3 = t0 + v0, t1 + v1, t2 + v2, t3 + v3
                for b in range(half):
                    h_b = hist[k, i + 1, j + 1, b] + hist[k, i + 1, j + 1, b + half]
                    out[k, _ORIENTS + b, i, j] = 0.5 * (
                        min(h_b * n0, clip)
                        + min(h_b * n1, clip)
                        + min(h_b * n2, clip)
                        + min(h_b * n3, clip)
                    )
                out[k, 27, i, j] = _TEXTURE_GAIN * t0  # texture: summed over orientations
                out[k, 28, i, j] = _TEXTURE_GAIN * t1
                out[k, 29, i, j] = _TEXTURE_GAIN * t2
                out[k, 30, i, j] = _TEXTURE_GAIN * t3


class Pyramid:
    """A frame and its exact 2x area-averaged reductions, made on demand, shared by all patches.

    Sampling a region shrunk by more than 2x from the full frame would alias; an exact 2x
    INTER_AREA step is a fast special case in OpenCV. Reduced levels cover only `roi`
    (x0, y0, x1, y1), the part of the frame the patches of this frame can reach. Patches may
    be sampled from several threads at once (`pipeline.patch_workers`): one of them makes a level.
    """

    def __init__(self, image: np.ndarray, roi: tuple[int, int, int, int] | None = None) -> None:
        h, w = image.shape[:2]
        x0, y0, x1, y1 = roi or (0, 0, w, h)
        # Origins on a 32-pixel grid: the reduced pixels of levels up to 32x fall on the same grid
        # as for the whole frame, wherever the region lies, so sampling does not jitter with it.
        x0, y0 = x0 // _ALIGN * _ALIGN, y0 // _ALIGN * _ALIGN
        x0, y0 = min(max(x0, 0), w - 2), min(max(y0, 0), h - 2)
        x1, y1 = max(min(x1, w), x0 + 2), max(min(y1, h), y0 + 2)
        self.image = image
        self._origin = (float(x0), float(y0))
        self._roi = image[y0:y1, x0:x1]
        self._levels: list[np.ndarray] = []  # level k is reduced 2^(k+1) times
        self._making = threading.Lock()

    def level(self, shrink: float) -> tuple[np.ndarray, float, tuple[float, float]]:
        """The level for a region shrunk by `shrink`: (pixels, scale, origin in frame pixels).

        Frame coordinate x (continuous, pixel centres at +0.5) is (x - origin) * scale there.
        """
        depth = max(0, math.floor(math.log2(1.0 / shrink))) if shrink < 0.5 else 0
        if depth == 0:
            return self.image, 1.0, (0.0, 0.0)
        if len(self._levels) < depth:
            with self._making:
                self._make_levels(depth)
        depth = min(depth, len(self._levels))
        if depth == 0:
            return self.image, 1.0, (0.0, 0.0)
        return self._levels[depth - 1], 0.5**depth, self._origin

    def _make_levels(self, depth: int) -> None:
        while len(self._levels) < depth:
            top = self._levels[-1] if self._levels else self._roi
            h, w = top.shape[:2]
            if h < 4 or w < 4:
                break
            even = top[: h // 2 * 2, : w // 2 * 2]
            self._levels.append(cv2.resize(even, (w // 2, h // 2), interpolation=cv2.INTER_AREA))


def sample_patch(
    image: np.ndarray | Pyramid,
    center: tuple[float, float],
    size: tuple[float, float],
    out: tuple[int, int],
) -> np.ndarray:
    """Resample the image region of `size` (w, h) around `center` to `out` (w, h) pixels.

    Sub-pixel exact (bilinear, pixel centres at +0.5), edge pixels replicated outside the image;
    regions shrunk more than 2x are read from an area-averaged pyramid level, so they do not alias.
    """
    return sample_patches(image, center, [size], out)[0]


def sample_patches(
    image: np.ndarray | Pyramid,
    center: tuple[float, float],
    sizes: Sequence[tuple[float, float]] | np.ndarray,
    out: tuple[int, int],
    *,
    level_for: tuple[float, float] | None = None,
    dst: np.ndarray | None = None,
) -> np.ndarray:
    """(len(sizes), out_h, out_w, 3): concentric regions of (w, h) `sizes`, each resampled like
    `sample_patch`, all from the pyramid level of the largest size (or of the `level_for`
    size: the parts of a stack sampled apart then come from the level of the whole).

    With `dst` (len(sizes), out_h, out_w, 3) uint8 the patches are written there, so that a
    caller stacking several calls needs no copy. The arithmetic runs on Python floats: a frame
    samples some 20 stacks, and numpy's per-call cost on a few numbers was most of the time.
    """
    pyramid = image if isinstance(image, Pyramid) else Pyramid(image)
    ow, oh = out
    wh = (
        sizes.tolist()
        if isinstance(sizes, np.ndarray)
        else [(float(w), float(h)) for w, h in sizes]
    )
    lw, lh = level_for or (max(w for w, _ in wh), max(h for _, h in wh))
    source, g, (ox, oy) = pyramid.level(min(ow / lw, oh / lh))
    cx, cy = (center[0] - ox) * g, (center[1] - oy) * g
    patches = np.empty((len(wh), oh, ow, 3), np.uint8) if dst is None else dst
    # Output pixel u maps to source index x = sx * u + cx + sx * (0.5 - ow / 2) - 0.5.
    scales = [(w * g / ow, h * g / oh) for w, h in wh]
    transforms = np.array(
        [
            [[sx, 0.0, cx + sx * (0.5 - ow / 2) - 0.5], [0.0, sy, cy + sy * (0.5 - oh / 2) - 0.5]]
            for sx, sy in scales
        ]
    )
    for patch, M in zip(patches, transforms, strict=True):
        cv2.warpAffine(
            source,
            M,
            (ow, oh),
            dst=patch,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
    return patches
