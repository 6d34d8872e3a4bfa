"""The blurred foreground mask and its gradient, sampled at sub-pixel points.

The paper blurs the binary foreground mask with a Gaussian (sigma 1.66 px) so that its profile
across an edge matches the model's. Coarser levels (the paper's proposed multi-resolution
measurements) area-average the mask by an integer factor and blur it again, widening the range
over which an edge is seen. All coordinates in and out are full-resolution pixels
``(x, y) = (column, row)``; the conversion to a level's ``[row, col]`` indexing is here only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

F32Array = NDArray[np.float32]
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


def effective_sigma(factor: int, sigma_px: float = PAPER_SIGMA_PX) -> float:
    """Blur of a level in full-resolution pixels: the Gaussian plus the box of the area average."""
    return math.sqrt((sigma_px * factor) ** 2 + (factor * factor - 1) / 12.0)


def blur_level(
    mask: NDArray[np.uint8],
    *,
    factor: int = 1,
    sigma_px: float = PAPER_SIGMA_PX,
    origin_px: tuple[int, int] = (0, 0),
) -> BlurLevel:
    """Blur a 0/1 mask (a rectangle of the frame starting at ``origin_px``) at one level."""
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
    f = float(level.factor)
    x = (uv_px[:, 0] - level.origin_px[0] + 0.5) / f - 0.5
    y = (uv_px[:, 1] - level.origin_px[1] + 0.5) / f - 0.5
    h, w = level.image.shape
    inside = np.isfinite(x) & np.isfinite(y) & (x >= 0) & (y >= 0) & (x <= w - 1) & (y <= h - 1)
    xs = np.where(inside, x, 0.0)
    ys = np.where(inside, y, 0.0)
    c0 = np.minimum(xs.astype(np.intp), w - 2) if w > 1 else np.zeros(len(xs), np.intp)
    r0 = np.minimum(ys.astype(np.intp), h - 2) if h > 1 else np.zeros(len(ys), np.intp)
    ax = xs - c0
    ay = ys - r0
    w00 = (1 - ax) * (1 - ay)
    w01 = ax * (1 - ay)
    w10 = (1 - ax) * ay
    w11 = ax * ay
    c1 = np.minimum(c0 + 1, w - 1)
    r1 = np.minimum(r0 + 1, h - 1)

    img = level.image
    i00, i01, i10, i11 = img[r0, c0], img[r0, c1], img[r1, c0], img[r1, c1]
    value = np.where(inside, w00 * i00 + w01 * i01 + w10 * i10 + w11 * i11, 0.0)
    # the exact derivative of the bilinear interpolant, so that values and gradients agree
    gx = (1 - ay) * (i01 - i00) + ay * (i11 - i10)
    gy = (1 - ax) * (i10 - i00) + ax * (i11 - i01)
    grad = np.stack([gx, gy], axis=1) / f
    grad[~inside] = 0.0
    return value, grad, inside
