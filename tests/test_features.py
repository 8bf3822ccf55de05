"""FHOG and patch sampling: shapes, orientation, shift behaviour, sub-pixel and pyramid maths."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.features import (
    HOG_CHANNELS,
    Pyramid,
    channel_count,
    extract_features,
    fhog,
    sample_patch,
)


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, (h // 4, w // 4, 3), dtype=np.uint8)
    return np.kron(small, np.ones((4, 4, 1), np.uint8))  # blocky: gradients at cell borders


def test_feature_layout_and_ranges() -> None:
    patches = np.stack([_texture(32, 48, s) for s in range(3)])
    feats = extract_features(patches, cell=4, colour=True)
    assert feats.shape == (3, channel_count(True), 8, 12) == (3, HOG_CHANNELS + 3, 8, 12)
    assert feats.dtype == np.float32
    hog = feats[:, :HOG_CHANNELS]
    assert hog.min() >= 0.0
    assert hog[:, :27].max() <= 4 * 0.2 * 0.5 + 1e-6  # four clipped block norms, halved
    assert np.all(np.abs(feats[:, HOG_CHANNELS:]) <= 2.0)
    assert extract_features(patches, cell=4, colour=False).shape[1] == HOG_CHANNELS + 1
    with pytest.raises(ValueError, match="multiple"):
        extract_features(patches[:, :30], cell=4)


def test_flat_image_has_no_gradient_features() -> None:
    flat = np.full((1, 16, 16), 90, np.uint8)
    assert np.all(fhog(flat, 4) == 0.0)


def test_orientation_bins_follow_the_edge_direction() -> None:
    ramp_x = np.tile(np.arange(32, dtype=np.uint8) * 6, (32, 1))  # intensity grows to the right
    ramp_y = ramp_x.T.copy()
    fx = fhog(ramp_x[None], 4)[0, :18, 3, 3]
    fy = fhog(ramp_y[None], 4)[0, :18, 3, 3]
    assert int(np.argmax(fx)) in (0, 17)  # gradient angle 0
    assert int(np.argmax(fy)) in (4, 5)  # gradient angle 90 degrees: bins of 20 degrees


def test_features_shift_with_the_image_by_whole_cells() -> None:
    big = _texture(64, 64, 3)
    gray = big[..., 1]
    a = fhog(gray[None, 0:48, 0:48].copy(), 4)[0]
    b = fhog(gray[None, 8:56, 4:52].copy(), 4)[0]  # two cells down, one cell right
    # Cells two or more away from either patch border see the same pixels and block norms.
    np.testing.assert_allclose(a[:, 4:10, 3:10], b[:, 2:8, 2:9], atol=1e-5)


def test_sample_patch_is_subpixel_exact_and_replicates_edges() -> None:
    ramp = np.tile(np.arange(100, dtype=np.float32), (50, 1))
    image = np.repeat(ramp[:, :, None], 3, axis=2).astype(np.uint8)
    # A 10x10 region centred at x = 40.5 covers pixels 35.5..45.5: centres 36..45 -> values 36..45.
    patch = sample_patch(image, (41.0, 25.0), (10.0, 10.0), (10, 10))
    np.testing.assert_array_equal(patch[0, :, 0], np.arange(36, 46))
    left = sample_patch(image, (-20.0, 25.0), (10.0, 10.0), (5, 5))
    assert np.all(left == 0)  # the left edge column, replicated


def test_strong_shrink_is_area_averaged_not_aliased() -> None:
    checker = ((np.indices((256, 256)).sum(axis=0) % 2) * 255).astype(np.uint8)
    image = np.repeat(checker[:, :, None], 3, axis=2)
    patch = sample_patch(image, (128.0, 128.0), (200.0, 200.0), (20, 20))
    assert abs(float(patch.mean()) - 127.5) < 2.0
    assert float(patch.std()) < 3.0


def test_a_pyramid_cut_to_a_region_samples_like_the_whole_frame() -> None:
    image = _texture(240, 320, 5)
    center, size = (150.3, 100.7), (120.0, 90.0)  # shrunk 5x: read from the 4x-reduced level
    whole = sample_patch(Pyramid(image), center, size, (24, 24))
    part = sample_patch(Pyramid(image, (61, 37, 260, 200)), center, size, (24, 24))
    assert np.abs(whole.astype(int) - part.astype(int)).max() <= 1
