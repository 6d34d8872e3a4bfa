"""The per-frame path's one-pass kernels against the OpenCV and array formulations they replace."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from armtrack.vision import background
from armtrack.vision.background import BackgroundOptions, build_model
from armtrack.vision.colour import BINS, CHROMA_SPAN, CHROMA_Y0, LimbColours, limb_masks


@pytest.mark.parametrize("chromaticity", [False, True])
def test_limb_masks_are_the_tables_lookup_anded_with_the_foreground_and_closed(chromaticity: bool) -> None:
    """Of chrominance, OpenCV's back projection; of chromaticity, each pixel's chromaticity
    computed in floating point and binned (the bins of values at the bins' edges drawn too)."""
    rng = np.random.default_rng(3)
    ycc = rng.integers(0, 256, (61, 47, 3), dtype=np.uint8)
    fg = (rng.random((61, 47)) < 0.7).astype(np.uint8)
    # a table that keeps every colour first, so that the removing ones' slots are not their
    # places; the removing ones with luminance floors of their own (none, and one)
    tables = [
        LimbColours((rng.random((BINS, BINS)) < p).astype(np.float32), floor, chromaticity)
        for p, floor in ((1.0, 90), (0.3, 0), (0.6, 70))
    ]
    got = limb_masks(ycc, fg, tables)
    for table, mask in zip(tables[1:], got[1:], strict=True):
        if chromaticity:
            y = ycc[..., 0].astype(float) + CHROMA_Y0
            i, j = (
                np.clip(
                    np.floor(((ycc[..., k] - 128.0) / y / CHROMA_SPAN + 1.0) * BINS / 2), 0, BINS - 1
                ).astype(int)
                for k in (1, 2)
            )
            keep = table.keep[i, j].astype(np.uint8)
        else:
            keep = cv2.calcBackProject([ycc], [1, 2], table.keep, [0, 256, 0, 256], 1.0)
        lit = (ycc[..., 0] >= table.min_luma).astype(np.uint8)
        want = cv2.morphologyEx(fg & keep & lit, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        assert np.array_equal(mask, want)
        assert mask.any() and not np.array_equal(mask, fg)
    # a table that keeps every colour gives the foreground itself
    assert got[0] is fg
    assert not np.array_equal(got[1], got[2])
    with pytest.raises(ValueError, match="at once"):
        limb_masks(ycc, fg, [tables[1], LimbColours(tables[2].keep, 0, not chromaticity)])


def _reference_shadows(
    model: background.BackgroundModel, ycc: np.ndarray, mask: np.ndarray, rel: float, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """The shadow test in array form: 1 where a foreground pixel is a shadow; and how far each
    pixel's (averaged) departure is from its tolerance (for the ties float rounding may break)."""
    lo, hi = model.options.shadow_ratio
    y = ycc[..., 0].astype(np.float32)
    ratio = y * model._inv_luma
    err = ycc[..., 1:].astype(np.float32) - 128.0 - model._chroma_offset * ratio[..., None]
    cand = ((mask == 1) & (ratio >= lo) & (ratio <= hi)).astype(np.float32)
    if window > 1:
        # the mean over the window's candidates within the rectangle (zeros beyond its edge)
        edge = cv2.BORDER_CONSTANT
        total = cv2.blur(err * cand[..., None], (window, window), borderType=edge)
        count = cv2.blur(cand, (window, window), borderType=edge)
        err = total / np.maximum(count, 1e-9)[..., None]
    margin = model._shadow_tol + rel * y - np.abs(err).max(axis=2)
    return ((cand == 1) & (margin >= 0)).astype(np.uint8), margin


@pytest.mark.parametrize("window", [1, 5])
def test_shadow_kernels_clear_what_the_array_formulation_finds(window: int) -> None:
    """The per-pixel kernel and the averaged one (all pixels averaged) against the test written
    with NumPy and ``cv2.blur``, over a whole frame and over a rectangle of one."""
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
    everywhere = np.ones((h, w), dtype=bool)
    for (x0, y0, x1, y1), rel in itertools.product(((0, 0, w, h), (5, 7, 61, 43)), (0.0, 0.04)):
        sub, part = ycc[y0:y1, x0:x1], mask[y0:y1, x0:x1].copy()
        args = (
            model._inv_luma[y0:y1, x0:x1],
            model._chroma_offset[y0:y1, x0:x1],
            model._shadow_tol[y0:y1, x0:x1],
        )
        sub_model = build_model(mean[y0:y1, x0:x1], var[y0:y1, x0:x1], 40, BackgroundOptions())
        found, margin = _reference_shadows(sub_model, sub, part, rel, window)
        want = part.copy()
        want[found == 1] = 0
        if window == 1:
            background._clear_shadows(part, sub, *args, rel, 0.35, 0.97)
        else:
            where = everywhere[y0:y1, x0:x1]
            background._clear_shadows_averaged(part, sub, *args, where, rel, 0.35, 0.97, window)
        settled = np.abs(margin) > 1e-3
        assert np.array_equal(part[settled], want[settled])
        # some pixels are shadows, not all
        assert 0 < found.sum() < mask[y0:y1, x0:x1].sum()


def _reference_similar(
    model: background.BackgroundModel, ycc: np.ndarray, mask: np.ndarray, half: int
) -> tuple[np.ndarray, np.ndarray]:
    """The averaged shadow test written out pixel by pixel: each candidate's departures averaged
    over the window's candidates whose departures are within 3 sigma of its own (all of them
    where their spread is within the noise's); 1 where that is a shadow, and the margin to the
    tolerance (for the ties float rounding may break)."""
    opts = model.options
    lo, hi = opts.shadow_ratio
    assert model._chroma_sigma is not None
    sigma = model._chroma_sigma.astype(np.float64)
    y = ycc[..., 0].astype(np.float64)
    ratio = y * model._inv_luma
    err = ycc[..., 1:].astype(np.float64) - 128.0 - model._chroma_offset * ratio[..., None]
    reach = opts.shadow_chroma_tol + (opts.t_chroma + 3.0) * sigma + opts.shadow_chroma_rel * y
    cand = (mask == 1) & (ratio >= lo) & (ratio <= hi) & (np.abs(err).max(axis=2) <= reach)
    found = np.zeros(mask.shape, np.uint8)
    margin = np.full(mask.shape, np.inf)
    h, w = mask.shape
    for r, c in zip(*np.nonzero(cand), strict=True):
        window = (slice(max(r - half, 0), r + half + 1), slice(max(c - half, 0), c + half + 1))
        near = err[window][cand[window]]
        if (near.var(axis=0).sum()) > 4.0 * sigma[r, c] ** 2:
            near = near[(np.abs(near - err[r, c]) <= 3.0 * sigma[r, c]).all(axis=1)]
        mean = near.mean(axis=0)
        allowed = opts.shadow_chroma_tol + opts.t_chroma * sigma[r, c] / np.sqrt(len(near))
        margin[r, c] = allowed + opts.shadow_chroma_rel * y[r, c] - np.abs(mean).max()
        found[r, c] = margin[r, c] >= 0
    return found, margin


def test_the_averaged_shadow_test_clears_what_the_written_out_test_finds() -> None:
    """A background with a shadow, a patch of another chroma beside it (an arm against its own
    shadow) and noise: the compiled test against the same test written out pixel by pixel."""
    rng = np.random.default_rng(9)
    h, w = 40, 60
    mean = np.stack([np.full((h, w), 170.0), np.full((h, w), 134.0), np.full((h, w), 124.0)], -1)
    var = np.stack([np.full((h, w), 4.0), np.full((h, w), 2.0), np.full((h, w), 2.0)], -1)
    model = build_model(mean, var, 40, BackgroundOptions())
    frame = mean.copy()
    frame[5:35, 5:40] = (100.0, 128 + 6 * 100 / 170, 128 - 4 * 100 / 170)  # a shadow
    frame[10:30, 25:50] = (90.0, 131.0, 134.0)  # an arm, partly over it
    frame += rng.normal(0, 1.5, frame.shape)
    ycc = np.clip(np.rint(frame), 0, 255).astype(np.uint8)
    mask = (np.abs(ycc.astype(float) - mean) > 6).any(axis=2).astype(np.uint8)
    found, margin = _reference_similar(model, ycc, mask, 2)
    part = mask.copy()
    background._suppress_shadows(model, ycc, (0, 0, w, h), part)
    want = mask.copy()
    want[found == 1] = 0
    settled = np.abs(margin) > 1e-3
    assert np.array_equal(part[settled], want[settled])
    # the shadow is cleared and the arm kept, up to their common edge
    assert found[8:32, 7:22].mean() > 0.95 and found[12:28, 28:48].mean() < 0.05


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
