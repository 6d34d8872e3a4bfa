"""The blurred foreground mask and its gradient, sampled at sub-pixel points.

The paper blurs the binary foreground mask with a Gaussian (sigma 1.66 px) so that its profile
across an edge matches the model's. Coarser levels (the paper's proposed multi-resolution
measurements) area-average the mask by an integer factor and blur it again, widening the range
over which an edge is seen. All coordinates in and out are full-resolution pixels
``(x, y) = (column, row)``; the conversion to a level's ``[row, col]`` indexing is here only.

The compiled kernels that sample a level for other modules (the samples across the contour for
``estimation.measurements.measure``, the hand tip's rays for its ``blob_end``, the samples on
the rest of the body for the tracker) live here too, beside the bilinear sampler they call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

F32Array = NDArray[np.float32]
BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]

#: The paper's blur of the foreground mask, pixels.
PAPER_SIGMA_PX = 1.66


@dataclass(frozen=True, eq=False)
class BlurLevel:
    """One level of the blurred mask over a rectangle of the frame.

    Attributes
    ----------
    image : (h, w) float32 array
        Blurred mask in [0, 1] at the level's resolution.
    factor : int
        Full-resolution pixels per level pixel.
    origin_px : (2,) tuple of int
        Full-resolution pixel ``(x, y)`` of the rectangle's top-left pixel.
    sigma_px : float
        The level's effective blur, in full-resolution pixels.
    """

    image: F32Array
    factor: int
    origin_px: tuple[int, int]
    sigma_px: float

    @property
    def kernel_args(self) -> tuple[F32Array, float, float, float]:
        """``(image, factor, x0, y0)`` as the compiled samplers take them (floats for the rest)."""
        return self.image, float(self.factor), float(self.origin_px[0]), float(self.origin_px[1])


def effective_sigma(factor: int, sigma_px: float = PAPER_SIGMA_PX) -> float:
    """Blur of a level in full-resolution pixels: the Gaussian plus the box of the area average."""
    return math.sqrt((sigma_px * factor) ** 2 + (factor * factor - 1) / 12.0)


@dataclass(frozen=True)
class PyramidLevel:
    """How one level of the blur pyramid is made: the mask area-averaged by ``factor``, then
    blurred with a Gaussian of ``sigma_px`` of the level's own pixels."""

    factor: int
    sigma_px: float = PAPER_SIGMA_PX

    @property
    def effective_sigma_px(self) -> float:
        """The level's blur in full-resolution pixels."""
        return effective_sigma(self.factor, self.sigma_px)


def scaled_pyramid(factors: tuple[int, ...], scale: float) -> tuple[PyramidLevel, ...]:
    """The pyramid of ``factors`` (coarse to fine) for an image ``scale`` times as large as the
    one they were chosen for: every level's blur is ``scale`` times as wide, so that it keeps its
    size against the limbs' images, but none is finer than the paper's 1.66 px, and a level no
    more than 10 % wider than the next finer one is left out. At scale 1 the levels are the
    factors' with the paper's blur."""
    if scale == 1.0:
        return tuple(PyramidLevel(f) for f in factors)
    out: list[PyramidLevel] = []
    for f in sorted(factors):  # fine to coarse
        target = max(effective_sigma(f) * scale, PAPER_SIGMA_PX)
        if out and target <= 1.1 * out[-1].effective_sigma_px:
            continue
        # the largest area average whose own blur stays at least the paper's
        n = max(1, int(math.floor(target / PAPER_SIGMA_PX)))
        sigma = math.sqrt(max(target**2 - (n * n - 1) / 12.0, 0.0)) / n
        out.append(PyramidLevel(n, sigma))
    return tuple(reversed(out))


def blur_level(
    mask: NDArray[np.uint8],
    level: PyramidLevel = PyramidLevel(1),
    *,
    origin_px: tuple[int, int] = (0, 0),
) -> BlurLevel:
    """Blur a 0/1 mask (a rectangle of the frame starting at ``origin_px``) at one ``level`` of
    the pyramid (default: the paper's, full resolution and 1.66 px)."""
    factor, sigma_px = level.factor, level.sigma_px
    img = mask.astype(np.float32)
    if factor > 1:
        h, w = img.shape
        img = np.asarray(
            cv2.resize(img, (max(1, w // factor), max(1, h // factor)), interpolation=cv2.INTER_AREA),
            dtype=np.float32,
        )
    radius = max(1, int(math.ceil(3.0 * sigma_px)))
    blurred = np.asarray(
        cv2.GaussianBlur(img, (2 * radius + 1, 2 * radius + 1), sigma_px, borderType=cv2.BORDER_REPLICATE),
        dtype=np.float32,
    )
    return BlurLevel(blurred, factor, origin_px, effective_sigma(factor, sigma_px))


def sample(level: BlurLevel, uv_px: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Bilinear samples of a level's value and gradient.

    Parameters
    ----------
    level : BlurLevel
    uv_px : (M, 2) array
        Full-resolution pixel coordinates.

    Returns
    -------
    value : (M,) array
        Blurred mask value (0 outside the level's rectangle).
    grad_px : (M, 2) array
        Gradient with respect to full-resolution ``(x, y)`` (0 outside).
    inside : (M,) bool array
    """
    return _bilinear(*level.kernel_args, np.asarray(uv_px, dtype=float))


@njit(cache=True, nogil=True)
def _bilinear(
    img: F32Array, f: float, x0: float, y0: float, uv_px: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """:func:`sample`'s loop, compiled (it runs a few hundred points, several times a frame)."""
    h, w = img.shape
    m = uv_px.shape[0]
    value = np.zeros(m)
    grad = np.zeros((m, 2))
    inside = np.zeros(m, dtype=np.bool_)
    for i in range(m):
        x = (uv_px[i, 0] - x0 + 0.5) / f - 0.5
        y = (uv_px[i, 1] - y0 + 0.5) / f - 0.5
        # NaN fails every comparison, so a point behind the camera is outside
        if not (x >= 0.0 and y >= 0.0 and x <= w - 1 and y <= h - 1):
            continue
        inside[i] = True
        c0 = min(int(x), w - 2) if w > 1 else 0
        r0 = min(int(y), h - 2) if h > 1 else 0
        c1 = min(c0 + 1, w - 1)
        r1 = min(r0 + 1, h - 1)
        ax = x - c0
        ay = y - r0
        i00 = float(img[r0, c0])
        i01 = float(img[r0, c1])
        i10 = float(img[r1, c0])
        i11 = float(img[r1, c1])
        value[i] = (1 - ax) * (1 - ay) * i00 + ax * (1 - ay) * i01 + (1 - ax) * ay * i10 + ax * ay * i11
        # the exact derivative of the bilinear interpolant, so that values and gradients agree
        grad[i, 0] = ((1 - ay) * (i01 - i00) + ay * (i11 - i10)) / f
        grad[i, 1] = ((1 - ax) * (i10 - i00) + ax * (i11 - i01)) / f
    return value, grad, inside


# The compiled kernels below call ``_bilinear`` and so live in its file: numba's on-disk cache is
# invalidated only when a kernel's own file changes, not a file it calls into (numba/numba#8396),
# so a kernel elsewhere calling ``_bilinear`` would keep a stale copy of it after an edit here.

#: What :func:`sample_across` gives: points, contour index, value, gradient, inside, and per
#: sample its offset, limb width and bias.
Samples = tuple[
    FloatArray, NDArray[np.intp], FloatArray, FloatArray, BoolArray, FloatArray, FloatArray, FloatArray
]


@njit(cache=True, nogil=True)
def sample_across(
    uv: FloatArray,
    normal: FloatArray,
    width_px: FloatArray,
    offsets: FloatArray,
    bias_px: FloatArray,
    img: F32Array,
    f: float,
    x0: float,
    y0: float,
    img_b: F32Array,
    f_b: float,
    x0_b: float,
    y0_b: float,
    points_b: BoolArray,
    has_b: bool,
) -> Samples:
    """The samples of ``armtrack.estimation.measurements.measure``, compiled: the points at
    ``offsets`` across each contour point, the level's value, gradient and inside flag there
    (``img_b``'s where ``has_b`` and ``points_b`` hold), and per sample its contour point,
    offset, limb width and bias."""
    n = uv.shape[0]
    s_count = offsets.shape[0]
    m = n * s_count
    pts = np.empty((m, 2))
    idx = np.empty(m, dtype=np.intp)
    tiled = np.empty(m)
    width = np.empty(m)
    bias = np.empty(m)
    for p in range(n):
        for s in range(s_count):
            k = p * s_count + s
            pts[k, 0] = uv[p, 0] + offsets[s] * normal[p, 0]
            pts[k, 1] = uv[p, 1] + offsets[s] * normal[p, 1]
            idx[k] = p
            tiled[k] = offsets[s]
            width[k] = width_px[p]
            bias[k] = bias_px[p]
    value, grad, inside = _bilinear(img, f, x0, y0, pts)
    if has_b:
        # the samples are independent: those of the other level's points are taken from it
        value_b, grad_b, inside_b = _bilinear(img_b, f_b, x0_b, y0_b, pts)
        for k in range(m):
            if points_b[idx[k]]:
                value[k] = value_b[k]
                grad[k, 0] = grad_b[k, 0]
                grad[k, 1] = grad_b[k, 1]
                inside[k] = inside_b[k]
    return pts, idx, value, grad, inside, tiled, width, bias


@njit(cache=True, nogil=True)
def _first_reached(inside: NDArray[np.bool_], rays: int, n: int) -> NDArray[np.intp]:
    """On the grid of ``rays`` rays by ``n`` samples (``inside``, ray-major), the cells joined to
    the rays' first samples through inside cells, a step along a ray or to the same sample of a
    neighbouring ray at a time: per ray, the first such sample, or -1 where there is none."""
    joined = np.zeros(rays * n, np.bool_)
    stack = np.empty(rays * n, np.intp)
    top = 0
    for i in range(rays):
        if inside[i * n]:
            joined[i * n] = True
            stack[top] = i * n
            top += 1
    while top > 0:
        top -= 1
        m = stack[top]
        i, j = m // n, m % n
        for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            ii, jj = i + di, j + dj
            if 0 <= ii < rays and 0 <= jj < n:
                k = ii * n + jj
                if inside[k] and not joined[k]:
                    joined[k] = True
                    stack[top] = k
                    top += 1
    first = np.full(rays, -1, np.intp)
    for i in range(rays):
        for j in range(n):
            if joined[i * n + j]:
                first[i] = j
                break
    return first


@njit(cache=True, nogil=True)
def blob_end_kernel(
    img: F32Array,
    f: float,
    x0: float,
    y0: float,
    body_img: F32Array,
    body_f: float,
    body_x0: float,
    body_y0: float,
    has_body: bool,
    origin: FloatArray,
    dirs: FloatArray,
    dist: FloatArray,
    step: float,
) -> tuple[bool, float, float]:
    """``armtrack.estimation.measurements.blob_end``'s rays, compiled: (found, x, y).

    Along each ray the samples inside the blob (0.5 and above, seen) are followed; the blob's end
    is the ray's last fall onto a seen sample, where the blob reaches the ray (from its start, or
    from a neighbouring ray it reaches: :func:`_first_reached`), the ray is at least 80 % inside
    from there up to that fall, and it does not run out of view while still inside. The farthest
    such end wins, unless a ray the blob reaches, still inside where it stops being seen, runs on
    farther (the blob goes on out of view: the end found is its side). The end lies between the
    fall's two samples, where the profile crosses 0.5.
    """
    rays = dirs.shape[0]
    n = dist.shape[0]
    pts = np.empty((rays * n, 2))
    for i in range(rays):
        for j in range(n):
            pts[i * n + j, 0] = origin[0] + dist[j] * dirs[i, 0]
            pts[i * n + j, 1] = origin[1] + dist[j] * dirs[i, 1]
    value, _, seen = _bilinear(img, f, x0, y0, pts)
    if has_body:
        on_body, _, _ = _bilinear(body_img, body_f, body_x0, body_y0, pts)
        for m in range(rays * n):
            seen[m] = seen[m] and on_body[m] <= 0.25
    inside = np.empty(rays * n, np.bool_)
    for m in range(rays * n):
        inside[m] = seen[m] and value[m] >= 0.5
    first = _first_reached(inside, rays, n)
    best = -1
    best_reach = -np.inf
    best_fall = -1
    runs_to = -np.inf
    for i in range(rays):
        o = i * n
        # the blob must reach the ray from its start, or from a neighbouring ray that it does
        # (a hole at the start, the hand shaded where the floor has its colours, is no other
        # blob); its end is the last fall, so that a hole in the mask (a shaded side, a watch)
        # does not cut the hand short, as long as most of the ray from where the blob reaches it
        # up to that fall lies inside; a fall counts only onto a seen sample: leaving the image is
        # not the hand's end
        reached = first[i] >= 0
        j0 = max(first[i], 0)
        last_fall = -1
        for j in range(j0, n - 1):
            if inside[o + j] and seen[o + j + 1] and not value[o + j + 1] >= 0.5:
                last_fall = j
        upto = max(last_fall, j0)
        count = 0
        for j in range(j0, upto + 1):
            if inside[o + j]:
                count += 1
        filled = count / (upto - j0 + 1.0)
        # the last sample the ray sees, and whether the blob is still there
        last_seen = n - 1
        all_seen = True
        for j in range(n):
            if not seen[o + j]:
                all_seen = False
                last_seen = max(j - 1, 0)
                break
        in_at_last = inside[o + last_seen]
        # a ray whose blob runs out of the image has no end in view: the tip may be beyond
        exits = not all_seen and in_at_last
        if reached and last_fall >= 0 and filled >= 0.8 and not exits and dist[upto] > best_reach:
            best, best_reach, best_fall = i, dist[upto], last_fall
        # a ray still inside the blob where it leaves the image or the search, farther out than
        # the best end, says that the hand goes on: the end found is the blob's side, not its tip
        # (a ray that crosses a gap into another blob running out of view counts too: then no
        # tip is found, where one might be; asking the ray to stay mostly inside lost more than
        # it won, 69 % against 74 % of frames tracked on docs/figures.py)
        if reached and in_at_last:
            runs_to = max(runs_to, dist[last_seen])
    if best < 0 or runs_to > best_reach:
        return False, 0.0, 0.0
    a = value[best * n + best_fall]
    b = value[best * n + best_fall + 1]
    frac = (a - 0.5) / max(a - b, 1e-6)
    d = dist[best_fall] + frac * step
    if d >= dist[n - 1] - step:
        return False, 0.0, 0.0  # no end within reach
    return True, origin[0] + d * dirs[best, 0], origin[1] + d * dirs[best, 1]


@njit(cache=True, nogil=True)
def mark_on_level(
    bad: NDArray[np.bool_],
    uv: FloatArray,
    index: NDArray[np.intp],
    upper_points: NDArray[np.bool_],
    upper: bool,
    img: NDArray[np.float32],
    f: float,
    x0: float,
    y0: float,
    bx0: float,
    by0: float,
    bx1: float,
    by1: float,
) -> None:
    """Mark in ``bad`` the samples of one limb's points (the upper arm's where ``upper``) that lie
    within the box and on its blurred body pixels (above 0.25)."""
    m = uv.shape[0]
    near = np.zeros(m, dtype=np.bool_)
    for k in range(m):
        u, v = uv[k, 0], uv[k, 1]
        near[k] = upper_points[index[k]] == upper and u >= bx0 and u <= bx1 and v >= by0 and v <= by1
    if not near.any():
        return
    where = np.nonzero(near)[0]
    pts = np.empty((where.shape[0], 2))
    for j in range(where.shape[0]):
        pts[j, 0] = uv[where[j], 0]
        pts[j, 1] = uv[where[j], 1]
    value, _, _ = _bilinear(img, f, x0, y0, pts)
    for j in range(where.shape[0]):
        bad[where[j]] = value[j] > 0.25
