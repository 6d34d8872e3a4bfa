"""Bilinear samples of a blurred level: values, gradients, the level's scale and its edges."""

from __future__ import annotations

import numpy as np

from armtrack.vision.sampling import BlurLevel, sample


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
