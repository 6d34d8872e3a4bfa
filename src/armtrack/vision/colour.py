"""Colour models that tell each limb from the rest of the foreground.

The paper's mask marks the whole body as foreground, so a limb in front of the torso lies in a
flat region and gives no measurement; the paper names colour segmentation as the remedy. At the
start pose armtrack learns, for each limb, a histogram of its pixels' colours and one of the
rest of the foreground. A limb's mask keeps the foreground pixels whose colour is not clearly
the rest's: a bare forearm in front of a shirt stands out; a sleeve of the shirt's own colour
stays as the paper had it (flat, carrying no weight), never worse.

A colour can be its chrominance (Cr, Cb) without luminance, so that a colour a little brighter
or darker (the camera's gain, mild shading) stays in or near its bins, which are smoothed over
their neighbours. Shading scales a colour's chrominance offsets from grey with its luminance,
though, so a shaded side drifts toward grey and toward other colours' shades, each shade rare
enough to pass for the limb's. Its chromaticity (the offsets divided by the luminance) stays the
lit side's, before the camera's gamma and after it; but it drops what luminance tells of a
colour (dark brown hair has skin's chromaticity). So both tables are learned, and chromaticity's
are taken where they tell the limbs from the rest of the foreground clearly better than
chrominance's on the frame they are learned from (``ColourOptions.chromaticity`` None, the
default; True or False fixes the space). Deep shade leaves too little of a colour to tell either
way: its offsets drown in the camera's noise, and a sleeve's shaded rim would pass for a rare
colour, and so for the forearm's. A limb's mask therefore also leaves out pixels far darker than
the limb's own were when it was learned.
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
#: The chromaticity's bins span offsets of this share of the luminance either side of grey
#: (skin's are about 0.1 to 0.3); more saturated colours, rarer, share the edge bins.
CHROMA_SPAN = 0.5
#: Added to the luminance that the offsets are divided by, so that the noise of dark pixels
#: does not scatter their chromaticity over the whole table.
CHROMA_Y0 = 16.0


def _bin_table(chromaticity: bool) -> U8Array:
    """(256, 256) uint8: the bin of a chrominance value (column) at a luminance (row)."""
    y = np.arange(256, dtype=float)[:, None]
    c = np.arange(256, dtype=float)[None, :]
    if chromaticity:
        ratio = (c - 128.0) / (y + CHROMA_Y0)
        bins = np.floor((ratio / CHROMA_SPAN + 1.0) * (BINS / 2))
    else:
        bins = np.broadcast_to(np.floor(c * BINS / 256.0), (256, 256))
    return np.clip(bins, 0, BINS - 1).astype(np.uint8)


_BIN_TABLES = {space: _bin_table(space) for space in (False, True)}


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
    chromaticity : bool or None
        Colours are chromaticities (chrominance over luminance), which shading leaves alone; False:
        the chrominance itself; None (the default): chromaticity where its tables tell the limbs
        from the rest of the foreground better than chrominance's by at least ``space_margin``,
        on the frame they are learned from: the share of a limb's own pixels its table keeps
        less the share of the rest's, averaged over the limbs.
    space_margin : float
        See ``chromaticity``.
    """

    ratio: float = 4.0
    min_share: float = 0.002
    smooth_bins: float = 1.0
    dark_floor: float | None = 0.5
    chromaticity: bool | None = None
    space_margin: float = 0.05


@dataclass(frozen=True, eq=False)
class LimbColours:
    """A limb's keep-table over colour bins, (BINS, BINS) float32 of 0 and 1, indexed by Cr's and
    Cb's bins: of their chromaticity, or with ``chromaticity`` False of their values; and the
    luminance below which a pixel's colour cannot be the limb's (0: none), which applies where
    the table removes a colour."""

    keep: F32Array
    min_luma: int = 0
    chromaticity: bool = False

    @cached_property
    def removes_anything(self) -> bool:
        """Whether the table removes any colour (asked for every limb on every frame)."""
        return bool((self.keep == 0).any())

    @cached_property
    def table(self) -> U8Array:
        """The keep-table as the lookup reads it: rounded to the nearest 8-bit value."""
        return np.clip(np.rint(self.keep), 0, 255).astype(np.uint8)


def _colour_bins(ycc: U8Array, chromaticity: bool) -> tuple[U8Array, U8Array]:
    """The Cr and Cb bins of each pixel of an (..., 3) YCrCb image."""
    table = _BIN_TABLES[chromaticity]
    y = ycc[..., 0]
    return table[y, ycc[..., 1]], table[y, ycc[..., 2]]


def _histogram(ycc: U8Array, mask: U8Array, smooth: float, chromaticity: bool) -> F32Array:
    i, j = _colour_bins(ycc[mask == 1], chromaticity)
    flat = np.bincount(i.astype(np.intp) * BINS + j, minlength=BINS * BINS)
    hist: F32Array = flat.reshape(BINS, BINS).astype(np.float32)
    if smooth > 0:
        hist = np.asarray(cv2.GaussianBlur(hist, (0, 0), smooth, borderType=cv2.BORDER_CONSTANT), np.float32)
    total = float(hist.sum())
    result: F32Array = (hist / total).astype(np.float32) if total > 0 else hist.astype(np.float32)
    return result


#: A limb (or the rest of the foreground) of fewer pixels has no table learned: it keeps every colour.
_MIN_PIXELS = 20


def learn_limb_colours(
    ycc: U8Array,
    foreground: U8Array,
    limb_masks: list[U8Array],
    options: ColourOptions | None = None,
) -> list[LimbColours]:
    """Learn one keep-table per limb.

    Parameters
    ----------
    ycc : (H, W, 3) uint8 array
        The frame in YCrCb, as :func:`armtrack.vision.background.classify` gives it (the
        camera's gains undone), so that the tables hold the colours they will be looked up with.
    foreground : (H, W) uint8 array of 0/1
        The frame's foreground mask.
    limb_masks : list of (H, W) uint8 arrays of 0/1
        Where each limb is (the model's silhouette at a known pose, shrunk a little).

    Returns
    -------
    list of LimbColours
        One per limb, all in one colour space (``options.chromaticity``, or chosen as it says).
    """
    opts = options or ColourOptions()
    fg = foreground.astype(bool)
    any_limb = np.zeros_like(fg)
    for m in limb_masks:
        any_limb |= m.astype(bool)
    # the rest: foreground that is not any limb, within a margin
    grown = cv2.dilate(any_limb.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    rest = (fg & ~grown).astype(np.uint8)
    limbs = [(m.astype(bool) & fg).astype(np.uint8) for m in limb_masks]
    if opts.chromaticity is not None or not limbs:
        return _limb_tables(ycc, limbs, rest, opts, bool(opts.chromaticity))
    by_value = _limb_tables(ycc, limbs, rest, opts, False)
    by_ratio = _limb_tables(ycc, limbs, rest, opts, True)
    # judged over the limbs whose tables were learned (a limb of too few pixels keeps everything)
    judged = (
        [k for k, limb in enumerate(limbs) if limb.sum() >= _MIN_PIXELS] if rest.sum() >= _MIN_PIXELS else []
    )
    if not judged:
        return by_value
    gain = _separation(ycc, limbs, rest, by_ratio, judged) - _separation(ycc, limbs, rest, by_value, judged)
    return by_ratio if gain >= opts.space_margin else by_value


def _limb_tables(
    ycc: U8Array, limbs: list[U8Array], rest: U8Array, opts: ColourOptions, chromaticity: bool
) -> list[LimbColours]:
    """Each limb's table (its pixels ``limbs``) against ``rest``, in one colour space."""
    out = []
    p_rest = _histogram(ycc, rest, opts.smooth_bins, chromaticity)
    for limb in limbs:
        if limb.sum() < _MIN_PIXELS or rest.sum() < _MIN_PIXELS:
            out.append(LimbColours(np.ones((BINS, BINS), np.float32), chromaticity=chromaticity))
            continue
        p_limb = _histogram(ycc, limb, opts.smooth_bins, chromaticity)
        remove = (p_rest > opts.ratio * p_limb) & (p_rest > opts.min_share)
        floor = 0
        if opts.dark_floor is not None:
            floor = int(opts.dark_floor * float(np.percentile(ycc[..., 0][limb == 1], 5.0)))
        out.append(LimbColours(np.where(remove, 0.0, 1.0).astype(np.float32), floor, chromaticity))
    return out


def _separation(
    ycc: U8Array, limbs: list[U8Array], rest: U8Array, colours: list[LimbColours], judged: list[int]
) -> float:
    """How well the tables tell their limbs from the rest: the share of each limb's own pixels
    that its mask keeps less the share of the rest's, averaged over the limbs ``judged`` (each,
    and the rest, of at least ``_MIN_PIXELS``). The masks are looked up as ``limb_masks`` does,
    less its closing; a table that removes no colour keeps the whole foreground (0)."""
    removing = [k for k in judged if colours[k].removes_anything]
    if not removing:
        return 0.0
    where = rest.copy()
    for k in removing:
        where |= limbs[k]
    tables = np.stack([colours[k].table for k in removing])
    floors = np.array([colours[k].min_luma for k in removing], dtype=np.uint8)
    kept = _keep_lookup(ycc, where, tables, floors, _BIN_TABLES[colours[removing[0]].chromaticity])
    gains = dict.fromkeys(judged, 0.0)
    for slot, k in enumerate(removing):
        gains[k] = float(kept[slot][limbs[k] == 1].mean()) - float(kept[slot][rest == 1].mean())
    return float(np.mean(list(gains.values())))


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
    # each pixel's bins looked up in the tables of 0 and 1 and ANDed with the foreground, with
    # one pass over the pixels for all the limbs (of chrominance bins, OpenCV's back projection)
    chromaticity = colours[removing[0]].chromaticity
    if any(colours[i].chromaticity != chromaticity for i in removing):
        raise ValueError("limb_masks: tables of chromaticity and of chrominance at once")
    tables = np.stack([colours[i].table for i in removing])
    floors = np.array([colours[i].min_luma for i in removing], dtype=np.uint8)
    kept = _keep_lookup(ycc, foreground, tables, floors, _BIN_TABLES[chromaticity])
    for slot, i in enumerate(removing):
        # a closing fills the speckle where a limb's shaded side strays into the rest's colours
        out[i] = np.asarray(cv2.morphologyEx(kept[slot], cv2.MORPH_CLOSE, _CLOSE_KERNEL), dtype=np.uint8)
    return out


@njit(cache=True, nogil=True)
def _keep_lookup(
    ycc: U8Array, foreground: U8Array, tables: U8Array, floors: U8Array, bins: U8Array
) -> U8Array:
    """Per table (k, BINS, BINS): the foreground pixels (h, w) ANDed with their (Cr, Cb) bins'
    entry, and with their luminance being at least the table's floor (k,), (k, h, w); a value's
    bin at a luminance is ``bins[luminance, value]``."""
    h, w = foreground.shape
    k = tables.shape[0]
    out = np.zeros((k, h, w), dtype=np.uint8)
    for r in range(h):
        for c in range(w):
            f = foreground[r, c]
            if f == 0:
                continue
            y = ycc[r, c, 0]
            i = bins[y, ycc[r, c, 1]]
            j = bins[y, ycc[r, c, 2]]
            for t in range(k):
                if y >= floors[t]:
                    out[t, r, c] = f & tables[t, i, j]
    return out


_CLOSE_KERNEL = np.ones((3, 3), np.uint8)


#: The chrominance box of human skin under ordinary light (OpenCV's 8-bit Cr and Cb), from the
#: skin-detection literature (Chai and Ngan, 1999: Cr 133-173, Cb 77-127), widened a little.
SKIN_CR = (133, 180)
SKIN_CB = (77, 135)


#: ... at this luminance, where the box is taken to hold for chromaticity (its colours shaded
#: darker or lit brighter keep their chromaticity).
SKIN_Y = 128


def skin_colours(chromaticity: bool = False) -> LimbColours:
    """A generic keep-table for a bare forearm and hand, for when no colours were learned yet:
    the bins of the skin box's chrominance at ``SKIN_Y`` (by chrominance, at any luminance)."""
    row = _BIN_TABLES[chromaticity][SKIN_Y]
    # each bin's centre: the middle of the values it holds (none: NaN, in no box)
    with np.errstate(invalid="ignore"):
        centre = np.bincount(row, np.arange(256.0), BINS) / np.bincount(row, minlength=BINS)
    cr_ok, cb_ok = ((centre >= lo) & (centre <= hi) for lo, hi in (SKIN_CR, SKIN_CB))
    return LimbColours(np.outer(cr_ok, cb_ok).astype(np.float32), chromaticity=chromaticity)
