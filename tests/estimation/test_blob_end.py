"""The compiled blob_end against its array formulation, on random blobs, rays and bodies; a hand
with a hole where the rays start."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from armtrack.estimation.measurements import blob_end
from armtrack.vision.sampling import BlurLevel, PyramidLevel, blur_level, sample


def _reference(
    level: BlurLevel,
    origin_px: NDArray[np.float64],
    dirs: NDArray[np.float64],
    start_px: float,
    far_px: float,
    body: BlurLevel | None,
) -> NDArray[np.float64] | None:
    """blob_end as the sixth to eleventh sessions wrote it, in whole-array operations, with the
    twenty-fifth's rays reached from a neighbouring ray (connected components of the ray grid)."""
    step = max(1.0, level.sigma_px / 2.0)
    dist = np.arange(start_px, far_px, step)
    if len(dist) < 2 or len(dirs) == 0:
        return None
    rays = len(dirs)
    pts = origin_px[None, None, :] + dist[None, :, None] * dirs[:, None, :]
    value, _, ok = sample(level, pts.reshape(-1, 2))
    if body is not None:
        on_body, _, _ = sample(body, pts.reshape(-1, 2))
        ok = ok & (on_body <= 0.25)
    prof = np.where(ok, value, np.nan).reshape(rays, len(dist))
    seen = ~np.isnan(prof)
    inside = prof >= 0.5
    # the blob's cells: those joined to the rays' first samples, along rays and across neighbours
    _, labels = cv2.connectedComponents(inside.astype(np.uint8), connectivity=4)
    seeds = np.unique(labels[inside[:, 0], 0])
    joined = inside & np.isin(labels, seeds)
    starts_in = joined.any(axis=1)
    j0 = np.where(starts_in, np.argmax(joined, axis=1), 0)
    after = np.arange(len(dist))[None, :-1] >= j0[:, None]
    falls = ~inside[:, 1:] & inside[:, :-1] & seen[:, 1:] & after
    n_steps = falls.shape[1]
    last_fall = np.where(falls.any(axis=1), n_steps - 1 - np.argmax(falls[:, ::-1], axis=1), -1)
    upto = np.maximum(last_fall, j0)
    counts = np.cumsum(inside, axis=1)
    before = np.where(j0 > 0, counts[np.arange(rays), np.maximum(j0 - 1, 0)], 0)
    filled = (counts[np.arange(rays), upto] - before) / (upto - j0 + 1.0)
    all_seen = seen.all(axis=1)
    last_seen = np.where(all_seen, len(dist) - 1, np.maximum(np.argmin(seen, axis=1) - 1, 0))
    in_at_last = inside[np.arange(rays), last_seen]
    exits = ~all_seen & in_at_last
    good = starts_in & (last_fall >= 0) & (filled >= 0.8) & ~exits
    if not good.any():
        return None
    reach = np.where(good, dist[np.maximum(last_fall, 0)], -np.inf)
    best = int(np.argmax(reach))
    still_in = starts_in & in_at_last
    runs_to = np.where(still_in, dist[last_seen], -np.inf)
    if float(runs_to.max()) > reach[best]:
        return None
    k = int(last_fall[best])
    a, b = prof[best, k], prof[best, k + 1]
    frac = (a - 0.5) / max(a - b, 1e-6)
    d = dist[k] + frac * step
    if d >= dist[-1] - step:
        return None
    result: NDArray[np.float64] = origin_px + d * dirs[best]
    return result


def _blobs(rng: np.random.Generator, h: int, w: int) -> NDArray[np.uint8]:
    """A few filled ellipses and holes, so that rays meet ends, gaps and the image's border."""
    mask = np.zeros((h, w), np.uint8)
    for value in (1, 1, 0, 1):
        centre = (int(rng.integers(w // 5, w - w // 5)), int(rng.integers(h // 5, h - h // 5)))
        axes = (int(rng.integers(3, w // 4)), int(rng.integers(3, h // 4)))
        cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, value, -1)
    return mask


@pytest.mark.parametrize("factor", [1, 2])
def test_compiled_blob_end_is_the_array_formulation_to_the_bit(factor: int) -> None:
    rng = np.random.default_rng(7)
    found = 0
    for trial in range(1500):
        h, w = int(rng.integers(40, 90)), int(rng.integers(40, 90))
        origin = (int(rng.integers(-20, 20)), int(rng.integers(-20, 20)))
        mask = _blobs(rng, h, w)
        spec = PyramidLevel(factor)
        level = blur_level(mask, spec, origin_px=origin)
        body = blur_level(_blobs(rng, h, w), spec, origin_px=origin) if trial % 2 == 0 else None
        # most rays leave from inside a blob, as the tracker's do
        rows, cols = np.nonzero(mask if trial % 4 and mask.any() else np.ones_like(mask))
        pick = int(rng.integers(0, len(rows)))
        start = np.array([origin[0] + cols[pick], origin[1] + rows[pick]], dtype=float)
        start = start + rng.uniform(0, 1, 2)
        ang = rng.uniform(0, 2 * np.pi) + np.linspace(-0.5, 0.5, int(rng.integers(1, 12)))
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        near, far = float(rng.uniform(0, 4)), float(rng.uniform(20, 80))
        want = _reference(level, start, dirs, near, far, body)
        got = blob_end(level, start, dirs, near, far, body=body)
        if want is None:
            assert got is None
        else:
            assert got is not None and got.tobytes() == want.tobytes()
            found += 1
    # enough ends are found for the comparison to say something, and not every ray finds one
    assert 300 <= found <= 1200, found


def _shaded_hand(end_row: int) -> tuple[BlurLevel, NDArray[np.float64], NDArray[np.float64]]:
    """A hand 10 px wide running down from the wrist to ``end_row`` (60: out of the image), with a
    hole at its root where the rays start (shaded over a floor of its colours); the level, the
    rays' origin and their directions, fanned +-30 degrees about the hand's axis."""
    mask = np.zeros((60, 40), np.uint8)
    mask[0:end_row, 15:25] = 1
    mask[10:20, 18:23] = 0
    level = blur_level(mask, PyramidLevel(1), origin_px=(0, 0))
    ang = np.radians(np.linspace(-30.0, 30.0, 9)) + np.pi / 2
    return level, np.array([20.0, 2.0]), np.stack([np.cos(ang), np.sin(ang)], axis=1)


def test_a_hole_at_the_rays_start_does_not_hide_the_hand_beyond_it() -> None:
    # the rays along the axis start in the hole; the blob reaches them from their neighbours,
    # so the hand's end is its tip, not the side where the neighbours leave it (14.5, 22.5)
    level, origin, dirs = _shaded_hand(45)
    found = blob_end(level, origin, dirs, 9.0, 80.0)
    assert found is not None and np.hypot(*(found - [20.0, 44.5])) < 1.0, found
    # and a hand that runs on out of the image has no end in view
    level, origin, dirs = _shaded_hand(60)
    assert blob_end(level, origin, dirs, 9.0, 80.0) is None
