"""KCF: the kernel maths, the scale filter, tracking accuracy on synthetic scenes, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.kcf import KCFParams, KCFTracker, analyse_responses, gaussian_correlation
from pipeline.kcf_kernels import blend_model
from pipeline.scale import ScaleFilter
from pipeline.types import Box
from replay.scenario import ScenarioSpec, TargetGroup
from replay.synthetic import SyntheticScene


def _scene(group: TargetGroup, frames: int, seed: int = 3, **spec) -> SyntheticScene:
    fields = {"name": "test", "width": 320, "height": 240, "fps": 30.0, "noise_std": 2.0}
    fields.update(spec)
    return SyntheticScene(
        ScenarioSpec(duration_s=frames / fields["fps"], targets=(group,), **fields), seed=seed
    )


def _centre_error(a: Box, b: Box) -> float:
    return math.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1])


def test_fourier_kernel_correlation_equals_direct_sum_over_cyclic_shifts() -> None:
    rng = np.random.default_rng(0)
    t, c, sigma = 8, 3, 0.7
    x, z = rng.random((c, t, t), np.float32), rng.random((c, t, t), np.float32)
    kf = gaussian_correlation(
        np.fft.rfft2(x),
        np.fft.rfft2(z),
        np.float32((x * x).sum()),
        np.float32((z * z).sum()),
        sigma,
    )
    k = np.fft.irfft2(kf, s=(t, t))
    direct = np.empty((t, t))
    for i in range(t):
        for j in range(t):
            shifted = np.roll(z, (-i, -j), axis=(1, 2))  # z[n + (i, j)]
            direct[i, j] = math.exp(-((x - shifted) ** 2).sum() / (sigma**2 * x.size))
    np.testing.assert_allclose(k, direct, rtol=1e-4, atol=1e-5)


def test_model_update_blends_eq17_and_its_energy_is_the_patch_energy() -> None:
    rng = np.random.default_rng(2)
    t, c, rate, lam = 8, 3, 0.25, 1e-2
    old, new = rng.random((c, t, t), np.float32), rng.random((c, t, t), np.float32)
    xf, xf_new = np.fft.rfft2(old).astype(np.complex64), np.fft.rfft2(new).astype(np.complex64)
    label_f = np.fft.rfft2(rng.random((t, t))).astype(np.complex64)
    kf = np.fft.rfft2(rng.random((t, t)) + 1.0).astype(np.complex64)
    alphaf = (label_f / (kf + 0.5)).astype(np.complex64)
    expected_alphaf = (1 - rate) * alphaf + rate * label_f / (kf + lam)
    energy = blend_model(xf, alphaf, xf_new, label_f, kf, lam, rate)
    blended = (1 - rate) * old + rate * new  # the model patch, in pixels
    np.testing.assert_allclose(np.fft.irfft2(xf, s=(t, t)), blended, atol=1e-5)
    np.testing.assert_allclose(alphaf, expected_alphaf, rtol=1e-4)
    assert energy == pytest.approx(float((blended * blended).sum()), rel=1e-5)


@pytest.mark.parametrize("shift", [-3, 0, 2])
def test_scale_filter_finds_the_size_change_of_shifted_samples(shift: int) -> None:
    rng = np.random.default_rng(1)
    n, step = 17, 1.02
    # Smooth random features along the scale axis: a sample at index k of a target grown by
    # step^shift looks like the model's sample at k - shift.
    base = np.cumsum(rng.normal(size=(n + 10, 64)), axis=0).astype(np.float32)
    model, grown = base[5 : 5 + n], base[5 - shift : 5 - shift + n]
    sf = ScaleFilter(n, step, sigma_factor=0.25, lam=1e-2)
    sf.learn(sf.spectrum(model), 1.0)
    assert sf.estimate(sf.spectrum(grown)) == pytest.approx(step**shift, rel=0.01)
    np.testing.assert_allclose(
        sf.spectrum(model), np.fft.rfft(model * np.hanning(n + 2)[1:-1, None], axis=0), rtol=1e-4
    )


def test_textured_target_in_constant_motion_is_tracked_within_2px() -> None:
    group = TargetGroup(
        motion="constant-velocity",
        speed_m_s=(10.0, 10.0),  # 1.3 px per frame at 0.25 m/px and 30 fps
        size_px=(26.0, 26.0),
        look="blob",
        start_px=(60.0, 120.0),
        heading_deg=80.0,
    )
    scene = _scene(group, frames=301)
    frames = list(scene)
    tracker = KCFTracker()
    tracker.init(frames[0].image, frames[0].truth[0].box.as_tuple())
    errors = []
    for f in frames[1:]:
        ok, box = tracker.update(f.image)
        assert ok
        errors.append(_centre_error(Box(*box), f.truth[0].box))
    assert len(errors) == 300
    assert max(errors) < 2.0
    assert 0.0 <= tracker.confidence <= 1.0
    assert tracker.psr > 5.0


def test_scale_follows_a_target_that_grows_twofold() -> None:
    group = TargetGroup(
        motion="constant-velocity",
        speed_m_s=(3.0, 3.0),
        size_px=(24.0, 24.0),
        look="car",
        growth=2.0,
        start_px=(160.0, 150.0),
        heading_deg=0.0,
    )
    frames = list(_scene(group, frames=240))
    tracker = KCFTracker()
    tracker.init(frames[0].image, frames[0].truth[0].box.as_tuple())
    for f in frames[1:]:
        ok, box = tracker.update(f.image)
    truth = frames[-1].truth[0].box
    assert ok
    assert math.sqrt(box[2] * box[3]) / math.sqrt(truth.w * truth.h) == pytest.approx(1.0, abs=0.12)
    assert _centre_error(Box(*box), truth) < 4.0


def test_occluded_target_is_lost_then_reacquired() -> None:
    group = TargetGroup(
        motion="constant-velocity",
        speed_m_s=(7.5, 7.5),
        size_px=(28.0, 28.0),
        look="blob",
        start_px=(80.0, 120.0),
        heading_deg=90.0,
    )
    frames = list(_scene(group, frames=140))
    rng = np.random.default_rng(7)
    hidden = range(60, 75)  # a cloud of noise over the target for 15 frames
    tracker = KCFTracker()
    tracker.init(frames[0].image, frames[0].truth[0].box.as_tuple())
    states = []
    for f in frames[1:]:
        image = f.image
        if f.index in hidden:
            image = image.copy()
            b = f.truth[0].box
            x0, y0 = int(b.x) - 10, int(b.y) - 10
            image[y0 : y0 + int(b.h) + 20, x0 : x0 + int(b.w) + 20] = rng.integers(
                90, 140, (int(b.h) + 20, int(b.w) + 20, 3), dtype=np.uint8
            )
        ok, box = tracker.update(image)
        states.append((f.index, ok, _centre_error(Box(*box), f.truth[0].box)))
    lost_at = next(i for i, ok, _ in states if not ok)
    assert hidden.start <= lost_at <= hidden.start + 2
    back_at = next(i for i, ok, _ in states if ok and i > lost_at)
    assert hidden.stop <= back_at <= hidden.stop + 5
    assert all(ok and err < 3.0 for i, ok, err in states if i >= back_at)


def test_target_at_the_border_and_a_frame_size_change_are_handled() -> None:
    rng = np.random.default_rng(2)
    image = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    tracker = KCFTracker()
    tracker.init(image, (-10.0, -8.0, 30.0, 24.0))  # partly outside
    ok, box = tracker.update(image)
    assert ok
    assert _centre_error(Box(*box), Box(-10.0, -8.0, 30.0, 24.0)) < 1.0
    ok, box = tracker.update(image[:60, :80].copy())  # the source changed its frame size
    assert all(math.isfinite(v) for v in box)


def test_gray_frames_are_accepted() -> None:
    rng = np.random.default_rng(4)
    gray = rng.integers(0, 255, (100, 100), dtype=np.uint8)
    tracker = KCFTracker()
    tracker.init(gray, (40, 40, 20, 20))
    ok, box = tracker.update(gray[:, :, None])
    assert ok
    assert box == pytest.approx((40, 40, 20, 20), abs=0.5)


@pytest.mark.parametrize(
    "box",
    [(10, 10, 0, 20), (10, 10, 20, -5), (math.nan, 10, 20, 20), (500, 10, 20, 20), (-40, 5, 30, 9)],
)
def test_bad_boxes_are_config_errors(box: tuple[float, ...]) -> None:
    image = np.zeros((100, 100, 3), np.uint8)
    with pytest.raises(ConfigError):
        KCFTracker().init(image, box)


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((50, 50, 3), np.float32),
        np.zeros((50, 50, 4), np.uint8),
        np.zeros((1, 50, 3), np.uint8),
        [[0, 1], [2, 3]],
    ],
)
def test_bad_frames_are_config_errors(image: object) -> None:
    with pytest.raises(ConfigError):
        KCFTracker().init(image, (5, 5, 10, 10))  # type: ignore[arg-type]


def test_update_before_init_and_bad_parameters_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="init"):
        KCFTracker().update(np.zeros((50, 50, 3), np.uint8))
    with pytest.raises(ConfigError, match="padding"):
        KCFParams(padding=-1.0)
    with pytest.raises(ConfigError, match="n_scales"):
        KCFParams(n_scales=4)


def test_response_analysis_finds_the_subcell_peak_and_its_sidelobe_ratio() -> None:
    t = 16
    rng = np.random.default_rng(5)
    yy, xx = np.meshgrid(np.fft.fftfreq(t, 1 / t), np.fft.fftfreq(t, 1 / t), indexing="ij")
    # A paraboloid peak at (-2.3, 3.4) cells, cyclic, over weak noise.
    peak_shape = 1.0 - 0.05 * ((yy + 2.3) ** 2 + (xx - 3.4) ** 2)
    response = np.maximum(peak_shape, 0.0) + 0.01 * rng.random((t, t))
    peaks, psrs, dys, dxs = analyse_responses(response[None], exclusion=2)
    assert dys[0] == pytest.approx(-2.3, abs=0.1)
    assert dxs[0] == pytest.approx(3.4, abs=0.1)
    iy, ix = np.unravel_index(np.argmax(response), response.shape)
    mask = np.ones_like(response, bool)
    mask[np.ix_(np.arange(iy - 2, iy + 3) % t, np.arange(ix - 2, ix + 3) % t)] = False
    side = response[mask]
    assert peaks[0] == pytest.approx(response.max())
    assert psrs[0] == pytest.approx((response.max() - side.mean()) / side.std(), rel=1e-6)
