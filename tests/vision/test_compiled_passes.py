"""The per-frame path's one-pass kernels against the OpenCV and array formulations they replace."""

from __future__ import annotations

import cv2
import numpy as np

from armtrack.vision import background
from armtrack.vision.background import BackgroundOptions, build_model
from armtrack.vision.colour import BINS, LimbColours, limb_masks


def test_limb_masks_are_the_back_projection_anded_with_the_foreground_and_closed() -> None:
    rng = np.random.default_rng(3)
    ycc = rng.integers(0, 256, (61, 47, 3), dtype=np.uint8)
    fg = (rng.random((61, 47)) < 0.7).astype(np.uint8)
    # a table that keeps every colour first, so that the removing ones' slots are not their places
    tables = [LimbColours((rng.random((BINS, BINS)) < p).astype(np.float32)) for p in (1.0, 0.3, 0.6)]
    got = limb_masks(ycc, fg, tables)
    for table, mask in zip(tables[1:], got[1:], strict=True):
        keep = cv2.calcBackProject([ycc], [1, 2], table.keep, [0, 256, 0, 256], 1.0)
        want = cv2.morphologyEx(fg & keep, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        assert np.array_equal(mask, want)
        assert mask.any() and not np.array_equal(mask, fg)
    # a table that keeps every colour gives the foreground itself
    assert got[0] is fg
    assert not np.array_equal(got[1], got[2])


def test_one_pass_shadow_test_clears_what_the_two_pass_test_finds() -> None:
    rng = np.random.default_rng(4)
    h, w = 50, 70
    mean = np.stack(
        [rng.uniform(60, 220, (h, w)), rng.uniform(110, 150, (h, w)), rng.uniform(100, 140, (h, w))], -1
    )
    var = np.stack([np.full((h, w), 4.0), np.full((h, w), 1.0), np.full((h, w), 1.0)], -1)
    model = build_model(mean, var, 40, BackgroundOptions())
    # darkened copies of the background (shadows) with chroma scaled or not, and noise
    ratio = rng.uniform(0.2, 1.1, (h, w, 1))
    frame = np.concatenate([mean[..., :1] * ratio, 128 + (mean[..., 1:] - 128) * ratio], -1)
    frame[: h // 2] += rng.normal(0, 4, (h // 2, w, 3))
    ycc = np.clip(np.rint(frame), 0, 255).astype(np.uint8)
    mask = (rng.random((h, w)) < 0.8).astype(np.uint8)
    for x0, y0, x1, y1 in ((0, 0, w, h), (5, 7, 61, 43)):
        sub, part = ycc[y0:y1, x0:x1], mask[y0:y1, x0:x1].copy()
        args = (model._inv_luma[y0:y1, x0:x1], model._chroma_offset[y0:y1, x0:x1])
        err, q = background._shadow_departure(sub, *args)
        found = background._shadow_test(err, q, part, model._shadow_tol[y0:y1, x0:x1], 0.35, 0.97)
        want = part.copy()
        want[found == 1] = 0
        background._clear_shadows(part, sub, *args, model._shadow_tol[y0:y1, x0:x1], 0.35, 0.97)
        assert np.array_equal(part, want)
        # some pixels are shadows, not all
        assert 0 < found.sum() < mask[y0:y1, x0:x1].sum()


def test_median_is_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 10, 11, 540):
        for _ in range(20):
            x = rng.normal(1.0, 0.2, n)
            assert background._median(x) == float(np.median(x))
    for x in (np.array([-0.0, -0.0, 1.0]), np.array([-0.0, -0.0]), np.array([1.0, np.nan, 2.0])):
        want, got = float(np.median(x)), background._median(x)
        assert np.array_equal(np.array(want), np.array(got), equal_nan=True)
        assert np.signbit(want) == np.signbit(got)
