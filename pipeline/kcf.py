"""Kernelized correlation filter tracking (Henriques et al., TPAMI 2015) with DSST scale.

KCF learns a ridge regression over all cyclic shifts of a padded, cosine-windowed feature patch
around the target. With a Gaussian kernel the solution is diagonal in the Fourier domain:

    alpha_f = y_f / (k_f^{xx} + lambda)                      (KCF eq. 17)
    response(z) = F^-1(k_f^{xz} * alpha_f)                    (KCF eq. 22)
    k^{xz} = exp(-max(0, |x|^2 + |z|^2 - 2 F^-1(sum_c conj(x_f,c) z_f,c)) / (sigma^2 N))  (eq. 31)

Every target uses the same template grid (T x T cells), so `track_frame` runs the patches of all
targets of a frame through one feature extraction and one batched FFT. `KCFTracker` is the
single-target tracker with OpenCV's interface; `pipeline.tracking` builds the multi-target one.

The correlation filter and a Kalman filter help each other (the paper's idea, used inside the
tracker too): each track's constant-velocity filter (`pipeline.track_motion`) says where to look
and how widely, the correlation peak is its measurement, and the track's own running statistics
of the response (`pipeline.track_quality`) say whether that peak is the target: a weak one moves
the track without teaching the model, a collapsed one marks it lost, and a lost track is found
again only by a response as strong as the track's usual one, where its motion allows.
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
from pipeline.patch_workers import map_chunks, run_both
from pipeline.scale import ScaleFilter
from pipeline.track_motion import MotionModel
from pipeline.track_quality import ResponseQuality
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
    context_weight: float = 0.3  # weight of the target's surroundings in the learnt model (1: KCF)
    n_scales: int = 17  # samples of the 1-D scale filter
    scale_step: float = 1.02  # size ratio between neighbouring scale samples
    scale_cells: int = 6  # side of a scale sample, in cells (DSST keeps it near 512 px)
    scale_learning_rate: float = 0.025
    scale_lam: float = 1e-2
    scale_sigma_factor: float = 0.25
    min_scale: float = 0.2  # size limits relative to the initial box
    max_scale: float = 5.0
    min_side_px: float = 4.0  # ... and no box side shrinks below this
    # Motion model (eq. 5-6 in pixels per frame), in units of the target's geometric-mean side.
    init_speed_std: float = 1.0  # velocity std before the second frame, sides per frame
    accel_std: float = 0.1  # white-noise acceleration, sides per frame^2 ...
    accel_std_px: float = 2.0  # ... plus this many pixels per frame^2 (camera shake)
    meas_std_cells: float = 0.5  # std of a confident correlation peak, in cells
    gate: float = 13.82  # chi-square gate on the squared Mahalanobis distance (2 dof, 99.9%)
    max_search_grid: int = 5  # at most g x g windows per target and frame
    # Response quality against the track's running statistics (`pipeline.track_quality`).
    quality_rate: float = 0.1  # how fast the running mean and spread follow the response
    lost_ratio: float = 0.5  # lost below this share of the usual peak and PSR ...
    lost_sigmas: float = 3.0  # ... or this many spreads below them, whichever is lower
    learn_ratio: float = 0.3  # the model learns only from responses above this share
    reacquire_ratio: float = 0.7  # a lost track takes back only a response above this share
    reuse_shift_cells: float = 1.0  # training reuses the detection patch below this move
    psr_exclusion: int = 2  # cells either side of the peak left out of the sidelobe
    # Threads that sample and featurise a frame's patches and overlap the scale step with the
    # training (`pipeline.patch_workers`); the boxes are the same bit for bit with any number.
    # 1 by default: on the shared 2-core VM (load 30) a second thread cost 5-10 % of wall time
    # for one target and for ten; give it 2 where a core is free.
    workers: int = 1

    def __post_init__(self) -> None:
        checks = {
            "padding": self.padding >= 0.5,
            "cell_size": self.cell_size >= 1,
            "template_cells": self.template_cells >= 8 and self.template_cells % 2 == 0,
            "lam": self.lam > 0,
            "kernel_sigma": self.kernel_sigma > 0,
            "output_sigma_factor": self.output_sigma_factor > 0,
            "learning_rate": 0 < self.learning_rate <= 1,
            "min_side_px": self.min_side_px > 0,
            "init_speed_std": self.init_speed_std > 0,
            "accel_std": self.accel_std >= 0 and self.accel_std_px >= 0,
            "meas_std_cells": self.meas_std_cells > 0,
            "gate": self.gate > 0,
            "max_search_grid": self.max_search_grid >= 1 and self.max_search_grid % 2 == 1,
            "quality_rate": 0 < self.quality_rate <= 1,
            "lost_ratio": 0 < self.lost_ratio <= self.reacquire_ratio <= 1,
            "lost_sigmas": self.lost_sigmas > 0,
            "learn_ratio": 0 <= self.learn_ratio <= 1,
            "context_weight": 0 <= self.context_weight <= 1,
            "n_scales": self.n_scales >= 3 and self.n_scales % 2 == 1,
            "scale_step": self.scale_step > 1,
            "scale_cells": self.scale_cells >= 2,
            "scale_learning_rate": 0 < self.scale_learning_rate <= 1,
            "min_scale": 0 < self.min_scale <= 1 <= self.max_scale,
            "reuse_shift_cells": self.reuse_shift_cells >= 0,
            "psr_exclusion": 0 <= self.psr_exclusion < self.template_cells // 4,
            "workers": self.workers >= 1,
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
        side = math.sqrt(box.w * box.h)
        # Context in proportion to the target: more of a small target's surroundings (a wider
        # window of road around a distant car) made the background outweigh it and drag the box.
        context = p.padding * side
        self.base_window = (box.w + context, box.h + context)
        self.scale = 1.0
        self.lost = False
        self.frames_lost = 0
        self.peak = 1.0
        self.psr = math.inf
        self.confidence = 1.0
        self.quality = ResponseQuality(p.quality_rate)
        self.motion = MotionModel(
            box.center,
            speed_std=p.init_speed_std * side,
            accel_std=p.accel_std * side + p.accel_std_px,
            max_std=self._max_std(),
        )
        t = p.template_cells
        # Regression target: a Gaussian over cyclic shifts, peak at zero shift (KCF sec. 5.1).
        tw, th = t * box.w / self.base_window[0], t * box.h / self.base_window[1]
        sigma = p.output_sigma_factor * math.sqrt(tw * th)
        shifts = np.fft.fftfreq(t, 1.0 / t)
        d2 = shifts[:, None] ** 2 + shifts[None, :] ** 2
        self.label_f = fft.rfft2(np.exp(-0.5 * d2 / sigma**2)).astype(np.complex64)
        self.mask = _target_mask(t, tw, th, p.context_weight)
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

    @property
    def velocity(self) -> tuple[float, float]:
        """Pixels per frame, from the motion model."""
        return self.motion.velocity

    @property
    def meas_std(self) -> float:
        """Std of a confident peak's position, in pixels: a share of a cell at this scale."""
        p = self.params
        return p.meas_std_cells * math.sqrt(self.window[0] * self.window[1]) / p.template_cells

    def _max_std(self) -> float:
        """The positional std at which the widest search grid just covers 3 sigma."""
        reach = (self.params.max_search_grid // 2) * 0.5 + 0.25  # in windows
        return reach * min(self.window) / 3.0

    def rescale(self, change: float) -> None:
        """Apply the scale filter's size change, within the size limits."""
        p = self.params
        low = max(p.min_scale, p.min_side_px / min(self.base_size))
        self.scale = min(max(self.scale * change, low), max(p.max_scale, low))
        self.motion.max_std = self._max_std()

    def search_centers(self, frame_shape: tuple[int, ...]) -> list[tuple[float, float]]:
        """Windows around the motion prediction covering its 3-sigma region: one window while
        the prediction is sure, a grid half a window apart when it is not (the first frames, a
        lost track). A window finds a target within about a quarter of it from its centre."""
        h, w = frame_shape[:2]
        cx, cy = self.motion.center
        cx, cy = min(max(cx, 0.0), w - 1.0), min(max(cy, 0.0), h - 1.0)
        g = self.params.max_search_grid
        offsets = []
        for std, win in zip(self.motion.position_std, self.window, strict=True):
            n = min(math.ceil(max(0.0, 3.0 * std - 0.25 * win) / (0.5 * win)), g // 2)
            offsets.append([k * 0.5 * win for k in range(-n, n + 1)])
        return [(cx + ox, cy + oy) for oy in offsets[1] for ox in offsets[0]]

    def learn(self, xf: np.ndarray, kf: np.ndarray, rate: float) -> None:
        """KCF eq. 17 on the new patch (kf = its kernel autocorrelation), blended into the model
        with `rate` (1: first frame)."""
        p = self.params
        if self.xf is None or self.alphaf is None or rate >= 1.0:
            self.xf, self.alphaf, rate = np.zeros_like(xf), np.zeros_like(kf), 1.0
        self.x_energy = blend_model(self.xf, self.alphaf, xf, self.label_f, kf, p.lam, rate)


def _target_mask(t: int, tw: float, th: float, context_weight: float) -> np.ndarray:
    """T x T weights of the training patch: 1 over the target's cells, `context_weight` around.

    With the whole padded window in the model, a background that fills 90 % of it outvotes the
    target: a static ground pulls the box off a moving target, a panning one drags it along.
    Weighing the surroundings down (a soft version of the zero-padded template of BACF, Kiani
    Galoogahi et al., ICCV 2017) makes the response say where the target is; detection still
    sees the whole window, so the target's context keeps some say.
    """
    u = np.arange(t) - t / 2 + 0.5  # cell centres relative to the patch centre

    def inside(half: float) -> np.ndarray:
        return np.clip(half + 0.5 - np.abs(u), 0.0, 1.0)  # 1 inside, a one-cell ramp at the edge

    box = np.outer(inside(th / 2), inside(tw / 2))
    return (context_weight + (1 - context_weight) * box).astype(np.float32)


def _masked(xf: np.ndarray, masks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spectra of patches (N, C, T, T//2+1) weighted in space by (N, T, T) masks, and energies."""
    t = masks.shape[-1]
    x = fft.irfft2(xf, s=(t, t), axes=(-2, -1)) * masks[:, None]
    return fft.rfft2(x, axes=(-2, -1)), np.einsum("ncij,ncij->n", x, x).astype(np.float32)


@functools.cache
def _cos_window(t: int) -> np.ndarray:
    """The T x T Hann window that tapers every feature patch (KCF sec. 6.1)."""
    h = np.hanning(t + 2)[1:-1]
    return np.outer(h, h).astype(np.float32)


def _translation_spectra(
    image: Pyramid,
    params: KCFParams,
    windows: Sequence[tuple[tuple[float, float], tuple[float, float]]],
) -> tuple[np.ndarray, np.ndarray]:
    """rfft2 spectra and energies of the windowed feature patches at (center, size) windows."""
    px = params.template_px

    def spectra(
        chunk: Sequence[tuple[tuple[float, float], tuple[float, float]]],
    ) -> tuple[np.ndarray, np.ndarray]:
        patches = np.empty((len(chunk), px, px, 3), np.uint8)
        for k, (c, s) in enumerate(chunk):
            sample_patches(image, c, [s], (px, px), dst=patches[k : k + 1])
        feats = extract_features(patches, params.cell_size, params.colour)
        feats *= _cos_window(params.template_cells)
        return feats, fft.rfft2(feats, axes=(2, 3))

    parts = map_chunks(spectra, windows, params.workers)
    feats = parts[0][0] if len(parts) == 1 else np.concatenate([p[0] for p in parts])
    spectra_f = parts[0][1] if len(parts) == 1 else np.concatenate([p[1] for p in parts])
    # The energies of the whole batch at once (see `_training_models`).
    return spectra_f, np.einsum("ncij,ncij->n", feats, feats)


# A scale sampling job: centre, some of a filter's sample sizes, and its largest size.
_ScaleJob = tuple[tuple[float, float], np.ndarray, tuple[float, float]]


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
    # Jobs of whole filters; a lone filter's stack split between the workers.
    parts = params.workers if len(filters) == 1 else 1
    jobs: list[_ScaleJob] = []
    for f in filters:
        sizes = np.outer(f.scale_filter.factors, f.size)
        largest = (float(sizes[:, 0].max()), float(sizes[:, 1].max()))
        if parts == 1:
            jobs.append((f.center, sizes, largest))
        else:
            jobs.extend((f.center, part, largest) for part in np.array_split(sizes, parts))

    def samples(chunk: Sequence[_ScaleJob]) -> np.ndarray:
        patches = np.empty((sum(len(sizes) for _, sizes, _ in chunk), side, side, 3), np.uint8)
        k = 0
        for center, sizes, largest in chunk:
            dst = patches[k : k + len(sizes)]
            sample_patches(image, center, sizes, (side, side), level_for=largest, dst=dst)
            k += len(sizes)
        return extract_features(patches, params.cell_size, colour=False)

    feats = np.concatenate(map_chunks(samples, jobs, params.workers))
    return list(feats.reshape(len(filters), params.n_scales, -1))


def start_filter(image: np.ndarray, params: KCFParams, box: Box) -> TargetFilter:
    """A filter trained on the first frame around `box` (image and box already checked)."""
    f = TargetFilter(params, box)
    pyramid = Pyramid(image)
    xf, _ = _translation_spectra(pyramid, params, [(f.center, f.window)])
    xf, energy = _masked(xf, f.mask[None])
    kf = gaussian_correlation(xf, xf, energy, energy, params.kernel_sigma)
    f.learn(xf[0], kf[0], 1.0)
    f.scale_filter.learn(f.scale_filter.spectrum(_scale_samples(pyramid, params, [f])[0]), 1.0)
    return f


def track_frame(image: np.ndarray, filters: Sequence[TargetFilter]) -> None:
    """Advance every filter by one frame: predict, detect (or re-detect when lost), rescale,
    learn. All filters must share one KCFParams; their patches are batched per stage."""
    if not filters:
        return
    params = filters[0].params
    owners: list[int] = []
    windows: list[tuple[tuple[float, float], tuple[float, float]]] = []
    for i, f in enumerate(filters):
        f.motion.predict()
        for c in f.search_centers(image.shape):
            owners.append(i)
            windows.append((c, f.window))
    pyramid = Pyramid(image, _reach(windows))
    found = _detect(pyramid, params, filters, owners, windows)
    apart = _apart([d.filter for d in found])
    learners = [d for d in found if d.filter in apart and d.learn]
    if not learners:
        return
    # A small move's training sample is the detection patch shifted, whatever the new size:
    # with a second worker, while every learner moved little, their models are made on it as
    # the scale filter runs here, and kept unless a size changed (one worker waits for the
    # scale instead: a size changes by 1 % or more on many frames, and that work would be lost).
    ahead = params.workers > 1 and all(_small_move(d, params) for d in learners)
    _, shifted = run_both(
        lambda: _rescale(pyramid, params, learners),
        lambda: _shifted_models(params, learners) if ahead else None,
        params.workers if ahead else 1,
    )
    if any(abs(d.scale_change - 1.0) >= 0.01 for d in learners):
        shifted = None
    _learn_translation(pyramid, params, learners, shifted)


def _rescale(pyramid: Pyramid, params: KCFParams, learners: list[_Detection]) -> None:
    """Each learner's scale step (DSST): estimate the size change, apply it, learn.

    The scale samples, taken at the new centre, also teach the scale filter: at a few per cent
    of change per frame, sampling again at the new size would cost a lot and change little.
    """
    moved = [d.filter for d in learners]
    for d, samples in zip(learners, _scale_samples(pyramid, params, moved), strict=True):
        f = d.filter
        spectrum = f.scale_filter.spectrum(samples)
        d.scale_change = f.scale_filter.estimate(spectrum)
        f.rescale(d.scale_change)
        f.scale_filter.learn(spectrum, params.scale_learning_rate)


@dataclass
class _Detection:
    """A filter found this frame: its best window's spectrum and where in it the target was."""

    filter: TargetFilter
    zf: np.ndarray
    shift: tuple[float, float]  # (dy, dx) in cells from the window centre to the new centre
    learn: bool  # strong enough for the model to learn from
    scale_change: float = 1.0


def _small_move(d: _Detection, params: KCFParams) -> bool:
    return max(abs(d.shift[0]), abs(d.shift[1])) <= params.reuse_shift_cells


def _shifted_spectrum(d: _Detection, params: KCFParams) -> np.ndarray:
    """The detection patch shifted circularly by the displacement: the patch at the new
    centre, bar the few wrapped-around cells the cosine window mutes; in the Fourier domain the
    shift is a phase ramp, x_f = z_f * exp(2 pi i (k_y dy + k_x dx) / T)."""
    ky, kx = _frequencies(params.template_cells)
    dy, dx = d.shift
    return d.zf * np.exp(2j * np.pi * (ky * dy + kx * dx)).astype(np.complex64)


@functools.cache
def _frequencies(t: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column frequencies of a T x T rfft2 spectrum, in cycles per cell."""
    return np.fft.fftfreq(t)[:, None], np.fft.rfftfreq(t)[None, :]


def _training_models(
    params: KCFParams, spectra: list[np.ndarray], learners: list[_Detection]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per learner, its training patch's masked spectrum and kernel autocorrelation k_f^{xx}.

    All learners in one batch: numpy's einsum sums a lone patch's energy in another order than
    a batch's, and the tracker's figures are kept bit for bit.
    """
    xf, energy = _masked(np.stack(spectra), np.stack([d.filter.mask for d in learners]))
    kf = gaussian_correlation(xf, xf, energy, energy, params.kernel_sigma)  # all at once
    return list(zip(xf, kf, strict=True))


def _shifted_models(
    params: KCFParams, learners: list[_Detection]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The training models of learners that all moved little, from their detection patches."""
    return _training_models(params, [_shifted_spectrum(d, params) for d in learners], learners)


def _learn_translation(
    pyramid: Pyramid,
    params: KCFParams,
    learners: list[_Detection],
    models: list[tuple[np.ndarray, np.ndarray]] | None,
) -> None:
    """Train on the patch centred on each target's new position and size: with `models` (made
    from the shifted detection patches) as they are, else the shifted detection patch for a
    small move at an unchanged size and a new patch for the others."""
    if models is None:
        reuse = [_small_move(d, params) and abs(d.scale_change - 1.0) < 0.01 for d in learners]
        fresh = [d.filter for d, r in zip(learners, reuse, strict=True) if not r]
        fresh_spectra = iter(())
        if fresh:
            windows = [(f.center, f.window) for f in fresh]
            fresh_spectra = iter(_translation_spectra(pyramid, params, windows)[0])
        specs = [
            _shifted_spectrum(d, params) if r else next(fresh_spectra)
            for d, r in zip(learners, reuse, strict=True)
        ]
        models = _training_models(params, specs, learners)
    for d, (spec, k) in zip(learners, models, strict=True):
        f = d.filter
        f.learn(spec, k, params.learning_rate)
        # The usual response follows only frames the model learns from: weak frames (a target
        # passing behind another) must not teach the track that weak is usual.
        f.quality.add(f.peak, f.psr)


def _detect(
    pyramid: Pyramid,
    params: KCFParams,
    filters: Sequence[TargetFilter],
    owners: list[int],
    windows: list[tuple[tuple[float, float], tuple[float, float]]],
) -> list[_Detection]:
    """Correlate every search window with its filter's model (one batch) and judge each
    filter's best candidate; move the found filters, mark the others lost. Returns the found.

    A filter whose best candidate fails the test gets a second look, through one window centred
    on that candidate. A window sees a target off its centre through the cosine taper and the
    filter's cyclic boundary: a car 12 px (3 cells) from the centre of a lost track's search
    window gave 0.76 of its usual peak and 0.63 of its usual PSR, centred 0.98 and 1.15, so a
    lost track whose search grid (half a window apart) never fell on the target stayed lost
    beside it for hundreds of frames. Only if the second look fails too is the filter lost.
    """
    found, missed = _look(pyramid, params, filters, owners, windows)
    retry = [m for m in missed if m.center is not None]
    if retry:
        again, still = _look(
            pyramid,
            params,
            [m.filter for m in retry],
            list(range(len(retry))),
            [(m.center, m.filter.window) for m in retry if m.center is not None],
        )
        found += again
        first = {id(m.filter): m for m in retry}
        missed = [m for m in missed if m.center is None] + [
            max(first[id(m.filter)], m, key=lambda x: x.peak) for m in still
        ]
    for m in missed:
        f = m.filter
        f.peak, f.psr = m.peak, m.psr
        f.lost = True
        f.frames_lost += 1
        f.confidence = 0.5 * f.quality.confidence(m.peak)  # a lost track's best guess
    return found


@dataclass
class _Miss:
    """A filter not found in a look: its strongest response, and where its best candidate was
    (None: no peak inside the frame and the motion's gate, so no second look)."""

    filter: TargetFilter
    peak: float
    psr: float
    center: tuple[float, float] | None


def _look(
    pyramid: Pyramid,
    params: KCFParams,
    filters: Sequence[TargetFilter],
    owners: list[int],
    windows: list[tuple[tuple[float, float], tuple[float, float]]],
) -> tuple[list[_Detection], list[_Miss]]:
    """One batch of windows, correlated and judged: the filters found (moved, as `_Detection`)
    and, for the second look, the missed ones whose best candidate lay inside the gate."""
    t = params.template_cells
    zf, z_energy = _translation_spectra(pyramid, params, windows)
    models = [filters[i] for i in owners]  # one per window
    xf = np.stack([f.xf for f in models])
    alphaf = np.stack([f.alphaf for f in models])
    x_energy = np.array([f.x_energy for f in models], np.float32)
    kzf = gaussian_correlation(xf, zf, x_energy, z_energy, params.kernel_sigma)
    responses = fft.irfft2(kzf * alphaf, s=(t, t), axes=(1, 2))  # KCF eq. 22
    peaks, psrs, dys, dxs = analyse_responses(responses, params.psr_exclusion)
    centers = [
        (wcx + float(dxs[j]) * ww / t, wcy + float(dys[j]) * wh / t)
        for j, ((wcx, wcy), (ww, wh)) in enumerate(windows)
    ]
    by_filter: dict[int, list[int]] = {}
    for j, o in enumerate(owners):
        by_filter.setdefault(o, []).append(j)
    found: list[_Detection] = []
    missed: list[_Miss] = []
    for i, f in enumerate(filters):
        best = _best_candidate(f, by_filter[i], peaks, centers, pyramid.image.shape)
        strongest = max(by_filter[i], key=lambda j: peaks[j])
        j = strongest if best is None else best
        peak, psr = float(peaks[j]), float(psrs[j])
        if best is None or not _accept(f, peak, psr):
            missed.append(_Miss(f, peak, psr, None if best is None else centers[best]))
            continue
        f.peak, f.psr = peak, psr
        f.confidence = f.quality.confidence(peak)
        learn = f.quality.clears(peak, psr, params.learn_ratio)
        # The peak is the filter's measurement (eq. 5's Z), less sure the weaker it is against
        # the track's usual response; after a gap long enough for the search's cap to cut the
        # covariance, the motion starts again at it instead (`MotionModel.restart`).
        if f.motion.capped:
            f.motion.restart(centers[j], params.init_speed_std * math.sqrt(f.size[0] * f.size[1]))
        else:
            strength = f.quality.strength(peak, psr)
            f.motion.update(centers[j], f.meas_std / max(strength, 0.1))
        f.center = f.motion.center
        f.lost, f.frames_lost = False, 0
        (wcx, wcy), (ww, wh) = windows[j]
        shift = ((f.center[1] - wcy) * t / wh, (f.center[0] - wcx) * t / ww)
        found.append(_Detection(f, zf[j], shift, learn))
    return found, missed


def _best_candidate(
    f: TargetFilter,
    candidates: list[int],
    peaks: np.ndarray,
    centers: list[tuple[float, float]],
    frame_shape: tuple[int, ...],
) -> int | None:
    """The window whose peak, weighed by how likely the motion makes its position, is best;
    None when no peak lies in the frame and within the motion's gate."""
    best, best_score = None, -math.inf
    for j in candidates:
        if not _inside(centers[j], frame_shape):
            continue
        d2 = f.motion.mahalanobis2(centers[j], f.meas_std)
        if d2 > f.params.gate:
            continue
        # A soft prior (twice the filter's std): a far peak must be much the stronger one.
        score = float(peaks[j]) * math.exp(-d2 / 8.0)
        if score > best_score:
            best, best_score = j, score
    return best


def _apart(found: list[TargetFilter]) -> list[TargetFilter]:
    """The filters that may learn this frame: those whose box overlaps no other target's.

    Where two targets cross, the hidden one's window shows the other: learning from it would
    teach the hidden track the other target. Two tracks on the same spot (IoU > 0.5) are one
    target: the one with the weaker response is marked lost, so it re-detects its own target.
    """
    overlapping: set[int] = set()
    boxes = [f.box for f in found]
    spans = [(b.x, b.x + b.w, b.y, b.y + b.h) for b in boxes]
    for a in range(len(found)):
        ax0, ax1, ay0, ay1 = spans[a]
        for b in range(a + 1, len(found)):
            bx0, bx1, by0, by1 = spans[b]
            if min(ax1, bx1) <= max(ax0, bx0) or min(ay1, by1) <= max(ay0, by0):
                continue  # apart along an axis: no overlap (`Box.iou` would say 0)
            iou = boxes[a].iou(boxes[b])
            if iou <= 0:
                continue
            overlapping.update((a, b))
            if iou > 0.5:
                fa, fb = found[a], found[b]
                weaker = fa if fa.confidence < fb.confidence else fb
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
    """Is this response the target? A track keeps it unless both its peak and PSR collapsed
    against the track's history; a lost track takes it back only when it is about as strong as
    the track's usual response (hysteresis)."""
    p = f.params
    if f.lost:
        return f.quality.clears(peak, psr, p.reacquire_ratio)
    return not f.quality.collapsed(peak, psr, p.lost_ratio, p.lost_sigmas)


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
        """0..1: the last peak relative to this target's first ones, halved when lost; low
        confidence predicts a wrong box (`uavgcs bench tracking` reports how well)."""
        return self._require().confidence

    def _require(self) -> TargetFilter:
        if self._filter is None:
            raise ConfigError("KCFTracker.init(image, box) must be called before update()")
        return self._filter
