"""Colour models that tell each limb from the rest of the foreground.

The paper's mask marks the whole body as foreground, so a limb in front of the torso lies in a
flat region and gives no measurement; the paper names colour segmentation as the remedy. At the
start pose armtrack learns, for each limb, a histogram of its pixels' chrominance (Cr, Cb) and
one of the rest of the foreground. A limb's mask keeps the foreground pixels whose colour is
not clearly the rest's: a bare forearm in front of a shirt stands out; a sleeve of the shirt's
own colour stays as the paper had it (flat, carrying no weight), never worse. Chrominance is
used without luminance, so that a colour a little brighter or darker (shading, the camera's
gain) stays in or near its bins, which are smoothed over their neighbours. But shading scales a
colour's chrominance (its offset from grey) with its luminance, so every colour in deep shade
looks alike, near grey: a sleeve's shaded rim would pass for a rare colour, and so for the
forearm's. A limb's mask therefore also leaves out pixels far darker than the limb's own were
when it was learned.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

U8Array = NDArray[np.uint8]
F32Array = NDArray[np.float32]

BINS = 32
_RANGES = [0, 256, 0, 256]
#: An 8-bit value's bin is ``value >> _SHIFT`` (BINS a power of two, as the lookup assumes).
_SHIFT = 8 - (BINS.bit_length() - 1)
assert 256 >> _SHIFT == BINS, "BINS must be a power of two up to 256"


@dataclass(frozen=True)
class ColourOptions:
    """How a limb's colours are told from the rest.

    Attributes
    ----------
    ratio : float
        A colour is removed from a limb's mask where the rest of the foreground shows it at
        least this many times more often than the limb does.
    min_share : float
        ... and where it makes at least this share of the rest's pixels (rare colours stay).
    smooth_bins : float
        Gaussian smoothing of the histograms, in bins, so that nearby shades generalise.
    dark_floor : float or None
        A limb's mask leaves out pixels darker than this fraction of the luminance below which
        5 % of the limb's own pixels lay when it was learned (None: no floor, as before).
    """

    ratio: float = 4.0
    min_share: float = 0.002
    smooth_bins: float = 1.0
    dark_floor: float | None = 0.5


@dataclass(frozen=True, eq=False)
class LimbColours:
    """A limb's keep-table over (Cr, Cb) bins: (BINS, BINS) float32 of 0 and 1; and the
    luminance below which a pixel's chrominance cannot be the limb's (0: none), which applies
    where the table removes a colour."""

    keep: F32Array
    min_luma: int = 0

    @cached_property
    def removes_anything(self) -> bool:
        """Whether the table removes any colour (asked for every limb on every frame)."""
        return bool((self.keep == 0).any())

    @cached_property
    def table(self) -> U8Array:
        """The keep-table as the back projection reads it: rounded to the nearest 8-bit value."""
        return np.clip(np.rint(self.keep), 0, 255).astype(np.uint8)


def _histogram(ycc: U8Array, mask: U8Array, smooth: float) -> F32Array:
    hist = cv2.calcHist([ycc], [1, 2], mask, [BINS, BINS], _RANGES)
    if smooth > 0:
        hist = cv2.GaussianBlur(hist, (0, 0), smooth, borderType=cv2.BORDER_CONSTANT)
    total = float(hist.sum())
    result: F32Array = (hist / total).astype(np.float32) if total > 0 else hist.astype(np.float32)
    return result


def learn_limb_colours(
    frame_bgr: U8Array,
    foreground: U8Array,
    limb_masks: list[U8Array],
    options: ColourOptions | None = None,
) -> list[LimbColours]:
    """Learn one keep-table per limb.

    Parameters
    ----------
    frame_bgr : (H, W, 3) uint8 array
    foreground : (H, W) uint8 array of 0/1
        The frame's foreground mask.
    limb_masks : list of (H, W) uint8 arrays of 0/1
        Where each limb is (the model's silhouette at a known pose, shrunk a little).
    """
    opts = options or ColourOptions()
    ycc = np.asarray(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2YCrCb), dtype=np.uint8)
    fg = foreground.astype(bool)
    any_limb = np.zeros_like(fg)
    for m in limb_masks:
        any_limb |= m.astype(bool)
    out = []
    for m in limb_masks:
        limb = (m.astype(bool) & fg).astype(np.uint8)
        # the rest: foreground that is not this limb (nor, within a margin, any limb)
        grown = cv2.dilate(any_limb.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
        rest = (fg & ~grown).astype(np.uint8)
        if limb.sum() < 20 or rest.sum() < 20:
            out.append(LimbColours(np.ones((BINS, BINS), np.float32)))
            continue
        p_limb = _histogram(ycc, limb, opts.smooth_bins)
        p_rest = _histogram(ycc, rest, opts.smooth_bins)
        remove = (p_rest > opts.ratio * p_limb) & (p_rest > opts.min_share)
        floor = 0
        if opts.dark_floor is not None:
            floor = int(opts.dark_floor * float(np.percentile(ycc[..., 0][limb == 1], 5.0)))
        out.append(LimbColours(np.where(remove, 0.0, 1.0).astype(np.float32), floor))
    return out


def limb_mask(ycc: U8Array, foreground: U8Array, colours: LimbColours) -> U8Array:
    """Foreground pixels (0/1) of ``ycc`` (an (h, w, 3) YCrCb image) whose colour the limb keeps."""
    return limb_masks(ycc, foreground, (colours,))[0]


def limb_masks(ycc: U8Array, foreground: U8Array, colours: Sequence[LimbColours]) -> list[U8Array]:
    """:func:`limb_mask` for several limbs at once, looking each pixel's colour up once.

    A limb whose table keeps every colour gets ``foreground`` itself (the same object), so
    that callers can tell two limbs' masks are the same without comparing their pixels.
    """
    if ycc.shape[:2] != foreground.shape:
        raise ValueError(f"limb_masks: colours of {ycc.shape[:2]}, foreground of {foreground.shape}")
    removing = [i for i, c in enumerate(colours) if c.removes_anything]
    out = [foreground] * len(colours)
    if not removing:
        return out
    # OpenCV's back projection (calcBackProject over _RANGES) with a table of 0 and 1, ANDed
    # with the foreground: the same pixels, with one pass over them for all the limbs
    tables = np.stack([colours[i].table for i in removing])
    floors = np.array([colours[i].min_luma for i in removing], dtype=np.uint8)
    kept = _keep_lookup(ycc, foreground, tables, floors, _SHIFT)
    for slot, i in enumerate(removing):
        # a closing fills the speckle where a limb's shaded side strays into the rest's colours
        out[i] = np.asarray(cv2.morphologyEx(kept[slot], cv2.MORPH_CLOSE, _CLOSE_KERNEL), dtype=np.uint8)
    return out


@njit(cache=True, nogil=True)
def _keep_lookup(ycc: U8Array, foreground: U8Array, tables: U8Array, floors: U8Array, shift: int) -> U8Array:
    """Per table (k, BINS, BINS): the foreground pixels (h, w) ANDed with their (Cr, Cb) bin's
    entry, and with their luminance being at least the table's floor (k,), (k, h, w); a value's
    bin is ``value >> shift`` (BINS = 256 >> shift)."""
    h, w = foreground.shape
    k = tables.shape[0]
    out = np.zeros((k, h, w), dtype=np.uint8)
    for r in range(h):
        for c in range(w):
            f = foreground[r, c]
            if f == 0:
                continue
            y = ycc[r, c, 0]
            i = ycc[r, c, 1] >> shift
            j = ycc[r, c, 2] >> shift
            for t in range(k):
                if y >= floors[t]:
                    out[t, r, c] = f & tables[t, i, j]
    return out


_CLOSE_KERNEL = np.ones((3, 3), np.uint8)


#: The chrominance box of human skin under ordinary light (OpenCV's 8-bit Cr and Cb), from the
#: skin-detection literature (Chai and Ngan, 1999: Cr 133-173, Cb 77-127), widened a little.
SKIN_CR = (133, 180)
SKIN_CB = (77, 135)


def skin_colours() -> LimbColours:
    """A generic keep-table for a bare forearm and hand, for when no colours were learned yet."""
    edges = np.arange(BINS) * (256 // BINS) + (256 // BINS) / 2.0  # bin centres
    cr_ok = (edges >= SKIN_CR[0]) & (edges <= SKIN_CR[1])
    cb_ok = (edges >= SKIN_CB[0]) & (edges <= SKIN_CB[1])
    return LimbColours(np.outer(cr_ok, cb_ok).astype(np.float32))
