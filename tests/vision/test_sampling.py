"""Bilinear samples of a blurred level: values, gradients, the level's scale and its edges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armtrack.vision.sampling import (
    PAPER_SIGMA_PX,
    BlurLevel,
    PyramidLevel,
    blur_level,
    effective_sigma,
    sample,
    scaled_pyramid,
)


def _level(factor: int, origin: tuple[int, int]) -> BlurLevel:
    rng = np.random.default_rng(3)
    return BlurLevel(rng.uniform(0.0, 1.0, (30, 40)).astype(np.float32), factor, origin, 1.66)


def test_values_at_pixel_centres_and_between() -> None:
    level = _level(1, (10, 20))
    img = level.image.astype(float)
    # full-resolution (x, y) = (column + 10, row + 20)
    value, _, inside = sample(level, np.array([[15.0, 27.0], [15.5, 27.0], [15.5, 27.5]]))
    assert inside.all()
    assert abs(value[0] - img[7, 5]) < 1e-6
    assert abs(value[1] - 0.5 * (img[7, 5] + img[7, 6])) < 1e-6
    assert abs(value[2] - 0.25 * (img[7, 5] + img[7, 6] + img[8, 5] + img[8, 6])) < 1e-6


def test_gradient_is_the_derivative_of_the_value_at_any_factor() -> None:
    rng = np.random.default_rng(4)
    for factor in (1, 2, 4):
        level = _level(factor, (8, 4))
        pts = np.column_stack([rng.uniform(12, 8 + 35 * factor, 50), rng.uniform(8, 4 + 25 * factor, 50)])
        value, grad, inside = sample(level, pts)
        assert inside.all()
        eps = 1e-5
        for axis in (0, 1):
            step = np.zeros(2)
            step[axis] = eps
            # inside one bilinear cell the interpolant is smooth: central differences agree
            num = (sample(level, pts + step)[0] - sample(level, pts - step)[0]) / (2 * eps)
            same_cell = np.floor((pts + step + 0.5) / factor) == np.floor((pts - step + 0.5) / factor)
            keep = same_cell.all(axis=1)
            assert keep.sum() > 40
            np.testing.assert_allclose(grad[keep, axis], num[keep], atol=1e-5)


def test_outside_and_behind_the_camera_are_zero() -> None:
    level = _level(2, (0, 0))
    pts = np.array([[-3.0, 5.0], [5.0, 1000.0], [np.nan, 4.0], [10.0, 10.0]])
    value, grad, inside = sample(level, pts)
    assert inside.tolist() == [False, False, False, True]
    assert np.all(value[:3] == 0.0) and np.all(grad[:3] == 0.0)
    assert value[3] > 0.0


def test_a_pyramid_at_scale_one_is_its_factors_with_the_papers_blur() -> None:
    assert scaled_pyramid((4, 2, 1), 1.0) == (PyramidLevel(4), PyramidLevel(2), PyramidLevel(1))
    assert PyramidLevel(4).effective_sigma_px == effective_sigma(4)


@pytest.mark.parametrize("scale", [0.65, 0.8, 1.3, 2.0, 3.1])
def test_a_scaled_pyramids_blurs_follow_the_scale_but_none_is_finer_than_the_papers(scale: float) -> None:
    levels = scaled_pyramid((4, 2, 1), scale)
    blurs = [level.effective_sigma_px for level in levels]
    assert blurs == sorted(blurs, reverse=True)  # coarse to fine
    assert min(blurs) >= PAPER_SIGMA_PX - 1e-9
    for level in levels:
        assert level.sigma_px >= 0.98 * PAPER_SIGMA_PX  # no area average wider than its blur
    wanted = {max(effective_sigma(f) * scale, PAPER_SIGMA_PX) for f in (4, 2, 1)}
    for blur in blurs:
        assert min(abs(blur - w) for w in wanted) < 1e-9
    # the coarsest level always keeps its place against the limbs
    assert blurs[0] == pytest.approx(effective_sigma(4) * scale)


def test_a_pyramid_drops_levels_that_the_floor_makes_alike() -> None:
    levels = scaled_pyramid((4, 2, 1), 0.5)
    # the middle level would be 1.68 px, within 10 % of the fine level's 1.66
    assert len(levels) == 2
    assert levels[-1] == PyramidLevel(1)


def test_a_level_blurs_an_edge_to_its_effective_sigma() -> None:
    # a step edge blurred by a pyramid level: its profile is the normal CDF of the level's blur
    level = scaled_pyramid((4, 2, 1), 0.65)[0]
    mask = np.zeros((60, 240), np.uint8)
    mask[:, 120:] = 1
    blurred = blur_level(mask, level)
    x = np.arange(100.0, 140.0)
    values, _, _ = sample(blurred, np.stack([x, np.full_like(x, 30.0)], axis=1))
    edge = 119.5
    spread = level.effective_sigma_px * math.sqrt(2)
    expected = np.array([0.5 * (1 + math.erf((v - edge) / spread)) for v in x])
    assert np.abs(values - expected).max() < 0.03
