"""Kernelized correlation filter tracking (Henriques et al., TPAMI 2015) with DSST scale.

KCF learns a ridge regression over all cyclic shifts of a padded, cosine-windowed feature patch
around the target. With a Gaussian kernel the solution is diagonal in the Fourier domain:

    alpha_f = y_f / (k_f^{xx} + lambda)                      (KCF eq. 17)
    response(z) = F^-1(k_f^{xz} * alpha_f)                    (KCF eq. 22)
    k^{xz} = exp(-max(0, |x|^2 + |z|^2 - 2 F^-1(sum_c conj(x_f,c) z_f,c)) / (sigma^2 N))  (eq. 31)

Every target uses the same template grid (T x T cells), so `track_frame` runs the patches of all
targets of a frame through one feature extraction and one batched FFT. `KCFTracker` is the
single-target tracker with OpenCV's interface; `pipeline.tracking` builds the multi-target one.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.fft as fft

from pipeline.errors import ConfigError
from pipeline.features import Pyramid, extract_features, sample_patches
from pipeline.kcf_kernels import blend_model, cross_power
from pipeline.scale import ScaleFilter
from pipeline.types import Box


@dataclass(frozen=True)
class KCFParams:
    """Tracker parameters; the defaults are the ones benchmarked (`uavgcs bench tracking`)."""

    padding: float = 2.5  # context on each axis, in units of sqrt(w * h) of the target
    cell_size: int = 4  # pixels per feature cell
    template_cells: int = 24  # side of the (square) template grid, in cells
    colour: bool = True  # add Lab colour channels to FHOG and gray
    lam: float = 1e-4  # ridge regularisation lambda
    kernel_sigma: float = 0.5  # Gaussian kernel bandwidth
    output_sigma_factor: float = 0.1  # regression target width, per geometric-mean target side
    learning_rate: float = 0.02  # model interpolation factor per frame
    motion_gain: float = 0.5  # weight of the newest displacement in the velocity estimate
    n_scales: int = 17  # samples of the 1-D scale filter
    scale_step: float = 1.02  # size ratio between neighbouring scale samples
    scale_cells: int = 6  # side of a scale sample, in cells (DSST keeps it near 512 px)
    scale_learning_rate: float = 0.025
    scale_lam: float = 1e-2
    scale_sigma_factor: float = 0.25
    min_scale: float = 0.2  # size limits relative to the initial box
    max_scale: float = 5.0
    lost_psr: float = 4.0  # below this peak-to-sidelobe ratio the target is lost
    lost_peak_ratio: float = 0.3  # ... or below this share of the usual peak
    reacquire_psr: float = 6.0  # a lost target is re-acquired above both of these
    reacquire_peak_ratio: float = 0.5
    peak_ref_rate: float = 0.1  # how fast the usual peak follows the current one
    redetect_grid: int = 3  # a lost target is searched in a grid of g x g windows
    coast_frames: int = 10  # ... centred where its velocity would have taken it, up to this
    reuse_shift_cells: float = 1.0  # training reuses the detection patch below this move
    psr_exclusion: int = 2  # cells either side of the peak left out of the sidelobe

    def __post_init__(self) -> None:
        checks = {
            "padding": self.padding >= 0.5,
            "cell_size": self.cell_size >= 1,
            "template_cells": self.template_cells >= 8 and self.template_cells % 2 == 0,
            "lam": self.lam > 0,
            "kernel_sigma": self.kernel_sigma > 0,
            "output_sigma_factor": self.output_sigma_factor > 0,
            "learning_rate": 0 < self.learning_rate <= 1,
            "motion_gain": 0 <= self.motion_gain <= 1,
            "peak_ref_rate": 0 < self.peak_ref_rate <= 1,
            "n_scales": self.n_scales >= 3 and self.n_scales % 2 == 1,
            "scale_step": self.scale_step > 1,
            "scale_cells": self.scale_cells >= 2,
            "scale_learning_rate": 0 < self.scale_learning_rate <= 1,
            "min_scale": 0 < self.min_scale <= 1 <= self.max_scale,
            "redetect_grid": self.redetect_grid >= 1 and self.redetect_grid % 2 == 1,
            "coast_frames": self.coast_frames >= 0,
            "reuse_shift_cells": self.reuse_shift_cells >= 0,
            "psr_exclusion": 0 <= self.psr_exclusion < self.template_cells // 4,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ConfigError(f"invalid KCF parameters: {', '.join(bad)} (see KCFParams)")

    @property
    def template_px(self) -> int:
        return self.template_cells * self.cell_size


def check_frame(image: np.ndarray) -> np.ndarray:
    """A BGR uint8 HxWx3 frame; gray HxW (or HxWx1) frames are widened to three channels."""
    if not isinstance(image, np.ndarray):
        raise ConfigError(f"a frame must be a numpy image, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ConfigError(f"frames must be uint8 images, got dtype {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ConfigError(f"frames must be HxW gray or HxWx3 BGR, got shape {image.shape}")
    if image.shape[0] < 2 or image.shape[1] < 2:
        raise ConfigError(f"frame of {image.shape[1]}x{image.shape[0]} pixels is too small")
    return image


def check_box(box: Box | Sequence[float], image: np.ndarray) -> Box:
    """A finite, positive-size box that overlaps the frame; else a ConfigError saying why."""
    b = box if isinstance(box, Box) else Box(*(float(v) for v in box))
    if not b.is_valid():
        raise ConfigError(f"a target box needs a finite position and positive size, got {b}")
    h, w = image.shape[:2]
    if b.x + b.w <= 0 or b.y + b.h <= 0 or b.x >= w or b.y >= h:
        raise ConfigError(f"target box {b.as_tuple()} lies outside the {w}x{h} frame")
    return b


def gaussian_correlation(
    xf: np.ndarray, zf: np.ndarray, x_energy: np.ndarray, z_energy: np.ndarray, sigma: float
) -> np.ndarray:
    """k_f^{xz} for batches: xf, zf are (..., C, T, T//2+1) rfft2 spectra, energies |x|^2 (...).

    KCF eq. 31: k^{xz} = exp(-max(0, |x|^2 + |z|^2 - 2 F^-1(sum_c conj(x_f) z_f)) / (sigma^2 N)),
    N = T * T * C, so sigma is independent of the template size.
    """
    c, t, k = xf.shape[-3:]
    flat = (-1, c, t * k)
    power = cross_power(xf.reshape(flat), zf.reshape(flat)).reshape((*zf.shape[:-3], t, k))
    cross = fft.irfft2(power, s=(t, t), axes=(-2, -1))
    dist = np.maximum(x_energy[..., None, None] + z_energy[..., None, None] - 2 * cross, 0)
    kernel = np.exp(dist * (-1.0 / (sigma * sigma * t * t * c))).astype(np.float32)
    return fft.rfft2(kernel, axes=(-2, -1))


class TargetFilter:
    """One target's translation model, scale filter, motion and health; `track_frame` drives it."""

    def __init__(self, params: KCFParams, box: Box) -> None:
        p = params
        self.params = p
        self.center = box.center
        self.base_size = (box.w, box.h)
        context = p.padding * math.sqrt(box.w * box.h)
        self.base_window = (box.w + context, box.h + context)
        self.scale = 1.0
        self.velocity = (0.0, 0.0)
        self.lost = False
        self.frames_lost = 0
        self.peak = 1.0
        self.psr = math.inf
        self.peak_ref: float | None = None  # running mean of the peaks while tracking
        t = p.template_cells
        # Regression target: a Gaussian over cyclic shifts, peak at zero shift (KCF sec. 5.1).
        tw, th = t * box.w / self.base_window[0], t * box.h / self.base_window[1]
        sigma = p.output_sigma_factor * math.sqrt(tw * th)
        shifts = np.fft.fftfreq(t, 1.0 / t)
        d2 = shifts[:, None] ** 2 + shifts[None, :] ** 2
        self.label_f = fft.rfft2(np.exp(-0.5 * d2 / sigma**2)).astype(np.complex64)
        self.xf: np.ndarray | None = None
        self.x_energy = 0.0
        self.alphaf: np.ndarray | None = None
        self.scale_filter = ScaleFilter(p.n_scales, p.scale_step, p.scale_sigma_factor, p.scale_lam)

    @property
    def size(self) -> tuple[float, float]:
        return (self.base_size[0] * self.scale, self.base_size[1] * self.scale)

    @property
    def window(self) -> tuple[float, float]:
        return (self.base_window[0] * self.scale, self.base_window[1] * self.scale)

    @property
    def box(self) -> Box:
        return Box.from_center(*self.center, *self.size)

    def search_centers(self, frame_shape: tuple[int, ...]) -> list[tuple[float, float]]:
        """Where to look this frame: ahead by the velocity, or a grid of windows when lost."""
        h, w = frame_shape[:2]
        cx, cy = self.center
        if not self.lost:
            cx, cy = cx + self.velocity[0], cy + self.velocity[1]
            return [(min(max(cx, 0.0), w), min(max(cy, 0.0), h))]
        g = self.params.redetect_grid
        ww, wh = self.window
        offsets = [(i - g // 2) * 0.5 for i in range(g)]  # half a window apart
        coast = min(self.frames_lost, self.params.coast_frames)  # where it would be by now
        cx, cy = cx + coast * self.velocity[0], cy + coast * self.velocity[1]
        cx, cy = min(max(cx, 0.0), w), min(max(cy, 0.0), h)
        return [(cx + ox * ww, cy + oy * wh) for oy in offsets for ox in offsets]

    def learn(self, xf: np.ndarray, kf: np.ndarray, rate: float) -> None:
        """KCF eq. 17 on the new patch (kf = its kernel autocorrelation), blended into the model
        with `rate` (1: first frame)."""
        p = self.params
        if self.xf is None or self.alphaf is None or rate >= 1.0:
            self.xf, self.alphaf, rate = np.zeros_like(xf), np.zeros_like(kf), 1.0
        self.x_energy = blend_model(self.xf, self.alphaf, xf, self.label_f, kf, p.lam, rate)


@functools.cache
def _cos_window(t: int) -> np.ndarray:
    """The T x T Hann window that tapers every feature patch (KCF sec. 6.1)."""
    h = np.hanning(t + 2)[1:-1]
    return np.outer(h, h).astype(np.float32)


def _translation_spectra(
    image: Pyramid, params: KCFParams, windows: Sequence[tuple[tuple[float, float], tuple]]
) -> tuple[np.ndarray, np.ndarray]:
    """rfft2 spectra and energies of the windowed feature patches at (center, size) windows."""
    px = params.template_px
    patches = np.concatenate([sample_patches(image, c, [s], (px, px)) for c, s in windows])
    feats = extract_features(patches, params.cell_size, params.colour)
    feats *= _cos_window(params.template_cells)
    energy = np.einsum("ncij,ncij->n", feats, feats)
    return fft.rfft2(feats, axes=(2, 3)), energy


def _scale_samples(
    image: Pyramid, params: KCFParams, filters: Sequence[TargetFilter]
) -> list[np.ndarray]:
    """Per filter, its (S, D) stack of scale samples around the current centre and size.

    FHOG and gray only, as DSST: the mean colour of a few cells hardly changes with size, and
    leaving it out saves a resize and a Lab conversion of every sample (UAV123 AUC unchanged).
    """
    if not filters:
        return []
    side = params.scale_cells * params.cell_size
    patches = [
        sample_patches(image, f.center, np.outer(f.scale_filter.factors, f.size), (side, side))
        for f in filters
    ]
    feats = extract_features(np.concatenate(patches), params.cell_size, colour=False)
    return list(feats.reshape(len(filters), params.n_scales, -1))


def start_filter(image: np.ndarray, params: KCFParams, box: Box) -> TargetFilter:
    """A filter trained on the first frame around `box` (image and box already checked)."""
    f = TargetFilter(params, box)
    image = Pyramid(image)
    xf, energy = _translation_spectra(image, params, [(f.center, f.window)])
    kf = gaussian_correlation(xf, xf, energy, energy, params.kernel_sigma)
    f.learn(xf[0], kf[0], 1.0)
    f.scale_filter.learn(f.scale_filter.spectrum(_scale_samples(image, params, [f])[0]), 1.0)
    return f


def track_frame(image: np.ndarray, filters: Sequence[TargetFilter]) -> None:
    """Advance every filter by one frame: detect, re-detect when lost, rescale, learn.

    All filters must share one KCFParams; their patches are batched per stage.
    """
    if not filters:
        return
    params = filters[0].params
    owners: list[int] = []
    windows: list[tuple[tuple[float, float], tuple[float, float]]] = []
    for i, f in enumerate(filters):
        for c in f.search_centers(image.shape):
            owners.append(i)
            windows.append((c, f.window))
    pyramid = Pyramid(image, _reach(windows))
    found = _detect(pyramid, params, filters, owners, windows)
    apart = _apart([d.filter for d in found])
    learners = [d for d in found if d.filter in apart]
    if not learners:
        return
    # The scale samples, taken at the new centre, also teach the scale filter: at a few per cent
    # of change per frame, sampling again at the new size would cost a lot and change little.
    moved = [d.filter for d in learners]
    for d, samples in zip(learners, _scale_samples(pyramid, params, moved), strict=True):
        f = d.filter
        spectrum = f.scale_filter.spectrum(samples)
        d.scale_change = f.scale_filter.estimate(spectrum)
        f.scale = min(max(f.scale * d.scale_change, params.min_scale), params.max_scale)
        f.scale_filter.learn(spectrum, params.scale_learning_rate)
    _learn_translation(pyramid, params, learners)


@dataclass
class _Detection:
    """A filter found this frame: its best window's spectrum and where in it the target was."""

    filter: TargetFilter
    zf: np.ndarray
    z_energy: float
    shift: tuple[float, float]  # (dy, dx) in cells from the window centre
    scale_change: float = 1.0


def _learn_translation(pyramid: Pyramid, params: KCFParams, learners: list[_Detection]) -> None:
    """Train on the patch centred on each target's new position and size.

    A small move needs no new patch: the detection patch shifted circularly by the displacement
    is that patch, bar the few wrapped-around cells the cosine window mutes; in the Fourier
    domain the shift is a phase ramp, x_f = z_f * exp(2 pi i (k_y dy + k_x dx) / T).
    """
    t = params.template_cells
    reuse = [
        max(abs(d.shift[0]), abs(d.shift[1])) <= params.reuse_shift_cells
        and abs(d.scale_change - 1.0) < 0.01
        for d in learners
    ]
    fresh = [d.filter for d, r in zip(learners, reuse, strict=True) if not r]
    if fresh:
        xf_new, e_new = _translation_spectra(pyramid, params, [(f.center, f.window) for f in fresh])
        fresh_spectra = iter(zip(xf_new, e_new, strict=True))
    ky = np.fft.fftfreq(t)[:, None]
    kx = np.fft.rfftfreq(t)[None, :]
    specs, energies = [], []
    for d, reused in zip(learners, reuse, strict=True):
        if reused:
            dy, dx = d.shift
            ramp = np.exp(2j * np.pi * (ky * dy + kx * dx)).astype(np.complex64)
            specs.append(d.zf * ramp)
            energies.append(d.z_energy)
        else:
            spec, energy = next(fresh_spectra)
            specs.append(spec)
            energies.append(float(energy))
    xf = np.stack(specs)
    energy = np.array(energies, np.float32)
    kf = gaussian_correlation(xf, xf, energy, energy, params.kernel_sigma)  # all at once
    r = params.peak_ref_rate
    for d, spec, k in zip(learners, xf, kf, strict=True):
        f = d.filter
        f.learn(spec, k, params.learning_rate)
        # The usual peak follows only frames the model learns from: a frozen model (targets
        # crossing) keeps its reference, so a fading response there does mark the target lost.
        f.peak_ref = f.peak if f.peak_ref is None else (1 - r) * f.peak_ref + r * f.peak


def _detect(
    pyramid: Pyramid,
    params: KCFParams,
    filters: Sequence[TargetFilter],
    owners: list[int],
    windows: list[tuple[tuple[float, float], tuple[float, float]]],
) -> list[_Detection]:
    """Correlate every search window with its filter's model (one batch); move the filters
    whose best response is confident, mark the others lost. Returns the ones found."""
    t = params.template_cells
    zf, z_energy = _translation_spectra(pyramid, params, windows)
    xf = np.stack([f.xf for f in filters])[owners]
    alphaf = np.stack([f.alphaf for f in filters])[owners]
    x_energy = np.array([f.x_energy for f in filters], np.float32)[owners]
    kzf = gaussian_correlation(xf, zf, x_energy, z_energy, params.kernel_sigma)
    responses = fft.irfft2(kzf * alphaf, s=(t, t), axes=(1, 2))  # KCF eq. 22
    peaks, psrs, dys, dxs = analyse_responses(responses, params.psr_exclusion)
    best_of: dict[int, int] = {}  # filter -> its window with the highest peak
    for j, o in enumerate(owners):
        if o not in best_of or peaks[j] > peaks[best_of[o]]:
            best_of[o] = j
    found: list[_Detection] = []
    for i, f in enumerate(filters):
        best = best_of[i]
        peak, psr, dy, dx = (
            float(peaks[best]),
            float(psrs[best]),
            float(dys[best]),
            float(dxs[best]),
        )
        (wcx, wcy), (ww, wh) = windows[best]
        new_center = (wcx + dx * ww / t, wcy + dy * wh / t)
        f.peak, f.psr = peak, psr
        if not (_accept(f, peak, psr) and _inside(new_center, pyramid.image.shape)):
            f.lost = True
            f.frames_lost += 1
            continue
        if f.lost:  # re-acquired: the jump from the last good box is no velocity
            f.velocity = (0.0, 0.0)
        else:  # exponential smoothing of the per-frame displacement
            g = params.motion_gain
            f.velocity = (
                (1 - g) * f.velocity[0] + g * (new_center[0] - f.center[0]),
                (1 - g) * f.velocity[1] + g * (new_center[1] - f.center[1]),
            )
        f.center = new_center
        f.lost, f.frames_lost = False, 0
        found.append(_Detection(f, zf[best], float(z_energy[best]), (dy, dx)))
    return found


def _apart(found: list[TargetFilter]) -> list[TargetFilter]:
    """The filters that may learn this frame: those whose box overlaps no other target's.

    Where two targets cross, the hidden one's window shows the other: learning from it would
    teach the hidden track the other target. Two tracks on the same spot (IoU > 0.5) are one
    target: the one with the weaker response is marked lost, so it re-detects its own target.
    """
    overlapping: set[int] = set()
    for a in range(len(found)):
        for b in range(a + 1, len(found)):
            fa, fb = found[a], found[b]
            iou = fa.box.iou(fb.box)
            if iou <= 0:
                continue
            overlapping.update((a, b))
            if iou > 0.5:
                weaker = fa if filter_confidence(fa) < filter_confidence(fb) else fb
                weaker.lost, weaker.frames_lost = True, 1
    return [f for k, f in enumerate(found) if k not in overlapping]


def _reach(windows: Sequence[tuple[tuple[float, float], tuple[float, float]]]) -> tuple[int, ...]:
    """The frame region any patch of this frame can touch, for the pyramid to reduce.

    A training window is centred within half a window of its search window's centre and is at
    most step^(S/2) (1.17 by default) times larger, so 1.2 windows either side of the search
    centres, plus a few pixels for the interpolation, cover every patch.
    """
    margin = 16.0
    x0 = min(c[0] - 1.2 * s[0] for c, s in windows) - margin
    y0 = min(c[1] - 1.2 * s[1] for c, s in windows) - margin
    x1 = max(c[0] + 1.2 * s[0] for c, s in windows) + margin
    y1 = max(c[1] + 1.2 * s[1] for c, s in windows) + margin
    return (math.floor(x0), math.floor(y0), math.ceil(x1), math.ceil(y1))


def _inside(center: tuple[float, float], frame_shape: tuple[int, ...]) -> bool:
    return 0 <= center[0] < frame_shape[1] and 0 <= center[1] < frame_shape[0]


def _accept(f: TargetFilter, peak: float, psr: float) -> bool:
    """Is this response the target? Hysteresis: re-acquiring asks for more than keeping."""
    p = f.params
    ref = f.peak_ref if f.peak_ref is not None else peak
    ratio = peak / ref if ref > 0 else 0.0
    if f.lost:
        return psr >= p.reacquire_psr and ratio >= p.reacquire_peak_ratio
    return psr >= p.lost_psr and ratio >= p.lost_peak_ratio


def analyse_responses(
    responses: np.ndarray, exclusion: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per (M, T, T) cyclic response: peak, peak-to-sidelobe ratio, sub-cell dy and dx shifts.

    PSR = (peak - mean) / std of the response outside a (2e+1)^2 window around the peak; the
    sidelobe moments come from the totals minus that window, for all responses at once.
    """
    m, t, _ = responses.shape
    flat = responses.reshape(m, -1)
    idx = np.argmax(flat, axis=1)
    iy, ix = idx // t, idx % t
    rows = np.arange(m)
    peak = flat[rows, idx]
    span = np.arange(-exclusion, exclusion + 1)
    win_y = (iy[:, None, None] + span[None, :, None]) % t
    win_x = (ix[:, None, None] + span[None, None, :]) % t
    window = responses[rows[:, None, None], win_y, win_x].reshape(m, -1)
    n_side = t * t - window.shape[1]
    total = flat.sum(axis=1) - window.sum(axis=1)
    total_sq = (flat * flat).sum(axis=1) - (window * window).sum(axis=1)
    mean = total / n_side
    std = np.sqrt(np.maximum(total_sq / n_side - mean * mean, 0.0))
    psr = (peak - mean) / (std + 1e-12)
    up, down = responses[rows, (iy - 1) % t, ix], responses[rows, (iy + 1) % t, ix]
    left, right = responses[rows, iy, (ix - 1) % t], responses[rows, iy, (ix + 1) % t]
    dy = iy + _subcell(up, peak, down)
    dx = ix + _subcell(left, peak, right)
    # Cyclic shifts past half the grid are negative displacements.
    return peak, psr, np.where(dy > t / 2, dy - t, dy), np.where(dx > t / 2, dx - t, dx)


def _subcell(before: np.ndarray, mid: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Vertex offsets of the parabolas through neighbouring samples, in -0.5..0.5 (0 if flat)."""
    curvature = before - 2 * mid + after
    safe = np.where(curvature < 0, curvature, -1.0)
    return np.where(curvature < 0, np.clip(0.5 * (before - after) / safe, -0.5, 0.5), 0.0)


class KCFTracker:
    """Single-target KCF with OpenCV's tracker interface: `init(image, box)`, `update(image)`."""

    def __init__(self, params: KCFParams | None = None) -> None:
        self.params = params or KCFParams()
        self._filter: TargetFilter | None = None

    def init(self, image_bgr: np.ndarray, box: Box | Sequence[float]) -> None:
        """Start tracking the (x, y, w, h) box in this frame."""
        image = check_frame(image_bgr)
        self._filter = start_filter(image, self.params, check_box(box, image))

    def update(self, image_bgr: np.ndarray) -> tuple[bool, tuple[float, float, float, float]]:
        """Track into the next frame: (ok, box); when lost, ok is False and box the last good."""
        f = self._require()
        track_frame(check_frame(image_bgr), [f])
        return (not f.lost, f.box.as_tuple())

    @property
    def peak(self) -> float:
        """Maximum of the last correlation response (about 1 on a perfect match)."""
        return self._require().peak

    @property
    def psr(self) -> float:
        """Peak-to-sidelobe ratio of the last response: how much the peak stands out."""
        return self._require().psr

    @property
    def confidence(self) -> float:
        """0..1: the last peak relative to the usual peak of this target."""
        return filter_confidence(self._require())

    def _require(self) -> TargetFilter:
        if self._filter is None:
            raise ConfigError("KCFTracker.init(image, box) must be called before update()")
        return self._filter


def filter_confidence(f: TargetFilter) -> float:
    """0..1 confidence of a filter's last response: its peak over the target's usual peak."""
    ref = f.peak_ref or f.peak
    return float(min(max(f.peak / ref, 0.0), 1.0)) if ref > 0 else 0.0
