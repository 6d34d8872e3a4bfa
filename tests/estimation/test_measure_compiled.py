"""The compiled measure() against its array formulation, to the bit, on a rendered frame."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.typing import NDArray

from armtrack.estimation.measurements import (
    ContourGeometry,
    MeasurementOptions,
    Measurements,
    contour_geometry,
    expected_profile,
    measure,
)
from armtrack.geometry.arm import ArmChart, pose_from_positions
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.vision.background import BackgroundLearner, foreground_mask
from armtrack.vision.sampling import BlurLevel, PyramidLevel, blur_level, sample


def _reference(
    geometry: ContourGeometry,
    level: BlurLevel,
    options: MeasurementOptions,
    bias_px: float | NDArray[np.float64],
    other: tuple[BlurLevel, NDArray[np.bool_]] | None,
) -> Measurements:
    """measure() and its edge test as the fourth to eleventh sessions wrote them, in arrays, and the
    twenty-sixth session's hidden points."""
    offsets = np.asarray(options.offsets, dtype=float) * level.sigma_px
    n = len(geometry.uv_px)
    s_count = len(offsets)
    pts = (geometry.uv_px[:, None, :] + offsets[None, :, None] * geometry.normal_px[:, None, :]).reshape(
        -1, 2
    )
    idx = np.repeat(np.arange(n), s_count)
    if other is None:
        value, grad, inside = sample(level, pts)
    else:
        level_b, points_b = other
        in_b = points_b[idx]
        value, grad, inside = np.empty(len(pts)), np.empty((len(pts), 2)), np.empty(len(pts), dtype=bool)
        for where, lev in ((~in_b, level), (in_b, level_b)):
            value[where], grad[where], inside[where] = sample(lev, pts[where])
    bias = np.broadcast_to(np.asarray(bias_px, dtype=float), (n,))[idx]
    expected, d_bias = expected_profile(np.tile(offsets, n), geometry.width_px[idx], level.sigma_px, bias)
    jac = np.einsum("mi,mip->mp", grad, geometry.d_uv_d_angles[idx])
    valid = inside & geometry.valid[idx]
    informative = valid & (np.linalg.norm(grad, axis=1) * level.sigma_px > 0.04)
    residual = np.where(valid, expected - value, 0.0)
    # the edge test: one shift along the normal per contour point, and what is left after it
    g_n = np.where(informative, (grad * geometry.normal_px[idx]).sum(axis=1), 0.0)
    sgg = np.bincount(idx, weights=g_n * g_n, minlength=n)
    sgr = np.bincount(idx, weights=g_n * residual, minlength=n)
    shift = np.where(sgg > 0, sgr / np.maximum(sgg, 1e-12), 0.0)
    left = np.where(informative, residual - g_n * shift[idx], 0.0)
    count = np.bincount(idx, weights=informative.astype(float), minlength=n)
    rms = np.sqrt(np.bincount(idx, weights=left * left, minlength=n) / np.maximum(count, 1.0))
    ok = (rms < options.edge_fit_tol) & (np.abs(shift) < options.max_shift_sigma * level.sigma_px)
    jac[~valid] = 0.0
    d_bias = np.where(valid, d_bias, 0.0)
    # a covered point is hidden where the hiding limb's mask (the other one's, or the one mask)
    # is at least half full over its valid samples
    hider = np.array(value)
    if other is not None:
        for where, lev in ((~in_b, other[0]), (in_b, level)):
            hider[where] = sample(lev, pts[where])[0]
    rows = geometry.covered[idx] & valid
    full = np.bincount(idx[rows], weights=hider[rows], minlength=n) / np.maximum(
        np.bincount(idx[rows], minlength=n), 1
    )
    hidden = geometry.covered & (full >= 0.5)
    return Measurements(
        pts, residual, jac, d_bias, expected, value, informative & ok[idx], valid, idx, hidden
    )


@pytest.fixture(scope="module")
def frame_mask() -> tuple[object, np.ndarray]:
    seq = make_sequence(SynthOptions(motion="reach", seconds=1.0, seed=2, width=320, height=240))
    learner = BackgroundLearner()
    for i in range(seq.setup.background_frames):
        learner.add(seq.render(i))
    mask, _ = foreground_mask(learner.model(), seq.render(seq.setup.background_frames + 10))
    return seq, mask


@pytest.mark.parametrize("factor", [1, 2, 4])
def test_compiled_measure_is_the_array_formulation_to_the_bit(frame_mask: tuple, factor: int) -> None:
    seq, mask = frame_mask
    truth = seq.truth
    k = seq.setup.background_frames + 10
    pose = pose_from_positions(seq.setup.arm, truth.elbow[k], truth.hand[k])
    chart = ArmChart.at(pose)
    opts = MeasurementOptions()
    rng = np.random.default_rng(factor)
    level = blur_level(mask, PyramidLevel(factor))
    # another limb's level: the mask with its upper rows cleared, over a shifted rectangle
    part = mask[10:, 6:].copy()
    part[: part.shape[0] // 3] = 0
    level_b = blur_level(part, PyramidLevel(factor), origin_px=(6, 10))
    informative = hidden = shown = 0
    for trial in range(40):
        angles = rng.normal(0.0, 0.08, 4)
        geom = contour_geometry(seq.setup.camera, seq.setup.arm, chart, angles, opts)
        n = len(geom.uv_px)
        if trial % 4 == 1:  # some points hidden by the other limb
            geom = replace(geom, covered=np.r_[rng.random(n - 1) < 0.3, False])
        bias: float | np.ndarray = float(rng.normal(0, 0.5)) if trial % 2 else rng.normal(0, 0.5, n)
        other = (level_b, rng.random(n) < 0.5) if trial % 3 else None
        want = _reference(geom, level, opts, bias, other)
        got = measure(geom, level, opts, bias_px=bias, other=other)
        for name in Measurements.__dataclass_fields__:
            a, b = getattr(want, name), getattr(got, name)
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
        informative += int(got.informative.sum())
        hidden += int(got.hidden.sum())
        shown += int((geom.covered & ~got.hidden).sum())
    # the frames' edges are seen: the comparison covers the edge test's both outcomes, and the
    # hidden test's
    assert informative > 400
    assert hidden > 10 and shown > 10
