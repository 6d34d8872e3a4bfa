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
from numba import njit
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
    x0, y0 = level.origin_px
    return _bilinear(level.image, float(level.factor), float(x0), float(y0), np.asarray(uv_px, dtype=float))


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
