"""Per-pixel background model of luminance and chrominance (after Russell, Starner and Pentland).

The model learns the mean and standard deviation of Y, Cr and Cb at every pixel from frames of
the empty scene. A pixel of a new frame is foreground where any channel departs from its mean by
more than its threshold times its standard deviation (``T_l`` for Y, ``T_c`` for Cr and Cb).
The test is precomputed into per-pixel integer bounds, so classifying a frame is one colour
conversion and one ``cv2.inRange``.

Two additions for real cameras, both optional: global gains estimated per frame (auto exposure
and flicker scale every pixel alike, and auto white balance each colour channel alike, so the
frame is divided by the channels' gains before it is classified), and shadow suppression (a
shadow darkens a pixel but keeps its chromaticity, so a darker pixel whose chroma offsets
shrink by the same factor is background). The shadow test averages the chroma departures over
a few pixels, which shrinks the camera's noise, and allows a departure in proportion to the
pixel's brightness (the ambient light that lights a shadow is seldom quite the lamp's colour):
a fixed tolerance wide enough for the noise took a dark, grey or skin-coloured arm for a shadow.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

U8Array = NDArray[np.uint8]
F32Array = NDArray[np.float32]
F64Array = NDArray[np.float64]


@dataclass(frozen=True)
class BackgroundOptions:
    """Thresholds in standard deviations and noise floors in grey levels."""

    t_luma: float = 4.0
    t_chroma: float = 4.0
    #: Standard deviations below this (grey levels) are raised to it: a perfectly still pixel
    #: in the learning frames must not turn every later flicker into foreground.
    min_sigma_luma: float = 2.5
    min_sigma_chroma: float = 1.5
    #: Whether the frames come from a compressed stream (JPEG, MJPEG, H.264): ``auto``, where
    #: the learning frames show it (the luminance's noise alive but the chroma frozen at more
    #: than ``chroma_frozen_share`` of the pixels: a codec quantises the chroma's small changes
    #: away); ``yes``; ``no``. A foreground re-codes the blocks it enters, and that shifts the
    #: chroma of the background around it by more than the stream's still frames show (at JPEG
    #: quality 40, 7 to 11 levels, past the default 4 x 1.5): there the chroma's floor is
    #: ``compressed_min_sigma_chroma``.
    compressed: str = "auto"
    compressed_min_sigma_chroma: float = 3.0
    #: Synthetic JPEG over a textured scene: 0 uncompressed, 0.05 at quality 90, 0.25 at 75, 0.5
    #: at 40 (a flat wall at quality 40 loses the luminance's noise too, and says nothing).
    chroma_frozen_share: float = 0.1
    #: Estimate and undo a global gain per frame.
    gain_compensation: bool = True
    #: ... one per colour channel (B, G, R: auto white balance as well as auto exposure), undone
    #: on the frame before it is classified where the white balance or the exposure has moved
    #: (by more than 1.5 % and 5 %); elsewhere, and with False always, one gain undone on the
    #: luminance alone (as until the thirtieth session). A white balance 6 % warmer than the
    #: learning frames' (red up, blue down) made 16 to 40 % of an empty frame foreground with one gain.
    white_balance: bool = True
    #: Treat darker pixels of unchanged chromaticity as background (shadows).
    shadow_suppression: bool = True
    #: Luminance ratios (frame / background) that a shadow can have.
    shadow_ratio: tuple[float, float] = (0.35, 0.97)
    #: Allowed chroma departure of a shadow pixel, grey levels after scaling by the ratio, on
    #: top of ``t_chroma`` times the (averaged) departure's noise ...
    shadow_chroma_tol: float = 0.0
    #: ... and this much more per grey level of the pixel's luminance: a shadow is lit by the
    #: room's ambient light alone, whose colour is seldom the lamp's, and that shifts its chroma
    #: in proportion to its brightness (a fixed tolerance, 6 levels until the nineteenth
    #: session, took a dark sleeve whole for shadow).
    shadow_chroma_rel: float = 0.04
    #: Side of the square window over which the chroma departures are averaged before they are
    #: tested (1: per pixel). Shadows are wide and smooth, so averaging shrinks the pixels'
    #: noise (and with it the tolerance) while a limb's own colour stays as far off as it was.
    shadow_window_px: int = 5
    #: Where the departures are averaged: ``always``, everywhere; ``noisy``, only where the
    #: camera's chroma is noisy (its spread above 1.5 times the floor, over whole regions), as
    #: until the nineteenth session (per pixel elsewhere, with a wide ``shadow_chroma_tol``).
    shadow_average: str = "always"

    def __post_init__(self) -> None:
        if self.shadow_window_px < 1 or self.shadow_window_px % 2 == 0:
            raise ValueError(f"shadow_window_px must be an odd number >= 1, got {self.shadow_window_px}")
        if self.shadow_average not in ("noisy", "always"):
            raise ValueError(f"shadow_average must be 'noisy' or 'always', got {self.shadow_average!r}")
        if self.compressed not in ("auto", "yes", "no"):
            raise ValueError(f"compressed must be 'auto', 'yes' or 'no', got {self.compressed!r}")
        if not self.compressed_min_sigma_chroma > 0:
            raise ValueError(
                f"compressed_min_sigma_chroma must be positive, got {self.compressed_min_sigma_chroma}"
            )
        if not 0.0 <= self.chroma_frozen_share < 1.0:
            raise ValueError(f"chroma_frozen_share must be from 0 to below 1, got {self.chroma_frozen_share}")


@dataclass(frozen=True, eq=False)
class BackgroundModel:
    """Learned statistics of the empty scene.

    Attributes
    ----------
    mean : (H, W, 3) float32 array
        Mean of Y, Cr, Cb.
    sigma : (H, W, 3) float32 array
        Standard deviation (after the noise floors).
    frames : int
        How many frames it was learned from.
    """

    mean: F32Array
    sigma: F32Array
    frames: int
    options: BackgroundOptions
    _lo: U8Array
    _hi: U8Array
    _grid: NDArray[np.intp]
    _grid_luma: NDArray[np.float64]
    #: The background's mean B, G, R at the grid's pixels, (N, 3).
    _grid_bgr: NDArray[np.float64]
    _inv_luma: F32Array
    _chroma_offset: F32Array
    _shadow_tol: F32Array
    #: Where the shadow test averages the chroma departures, with ``shadow_average="noisy"``
    #: (None: nowhere; with ``"always"`` the options say it: everywhere for a window above 1).
    _shadow_averaged: NDArray[np.bool_] | None = None
    #: The chroma's standard deviation (the larger of Cr's and Cb's), (H, W).
    _chroma_sigma: F32Array | None = None
    #: Whether the frames count as a compressed stream's (``options.compressed``; the chroma's
    #: floor then ``options.compressed_min_sigma_chroma``).
    chroma_compressed: bool = False
    #: Where the picture changed while it was learned (:func:`moved_while_learning`), (H, W)
    #: bool; None: nowhere.
    moved: NDArray[np.bool_] | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.mean.shape[0]), int(self.mean.shape[1])


class BackgroundLearner:
    """Accumulates frames of the empty scene (Welford's running mean and variance)."""

    def __init__(self) -> None:
        self._n = 0
        self._mean: NDArray[np.float64] | None = None
        self._m2: NDArray[np.float64] | None = None

    @property
    def count(self) -> int:
        return self._n

    def add(self, frame_bgr: U8Array) -> None:
        ycc = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2YCrCb).astype(np.float64)
        if self._mean is None or self._m2 is None:
            self._mean = np.zeros_like(ycc)
            self._m2 = np.zeros_like(ycc)
        elif ycc.shape != self._mean.shape:
            raise ValueError(f"frame of shape {ycc.shape} after frames of shape {self._mean.shape}")
        self._n += 1
        delta = ycc - self._mean
        self._mean += delta / self._n
        self._m2 += delta * (ycc - self._mean)

    def model(self, options: BackgroundOptions | None = None) -> BackgroundModel:
        """The learned model; raises ValueError when no frame was added."""
        if self._mean is None or self._m2 is None or self._n == 0:
            raise ValueError("no background frames were given")
        return build_model(
            self._mean, self._m2 / max(self._n - 1, 1), self._n, options or BackgroundOptions()
        )


def build_model(
    mean: NDArray[np.float64], var: NDArray[np.float64], frames: int, options: BackgroundOptions
) -> BackgroundModel:
    """A model from per-pixel mean and variance of Y, Cr, Cb ((H, W, 3) arrays)."""
    compressed = options.compressed == "yes" or (
        options.compressed == "auto"
        and frames >= _MIN_FRAMES_FROZEN
        and frozen_chroma_share(mean, var) > options.chroma_frozen_share
    )
    chroma_floor = options.min_sigma_chroma
    if compressed:
        chroma_floor = max(chroma_floor, options.compressed_min_sigma_chroma)
    floors = np.array([options.min_sigma_luma, chroma_floor, chroma_floor])
    spread = np.sqrt(np.maximum(var, 0.0))
    sigma = np.maximum(spread, floors)
    thresholds = np.array([options.t_luma, options.t_chroma, options.t_chroma])
    # |v - mean| <= T sigma  <=>  ceil(mean - T sigma) <= v <= floor(mean + T sigma) for integer v
    lo = np.clip(np.ceil(mean - thresholds * sigma), 0, 255).astype(np.uint8)
    hi = np.clip(np.floor(mean + thresholds * sigma), 0, 255).astype(np.uint8)
    h, w = mean.shape[:2]
    step = int(np.clip(min(h, w) // 20, 4, 24))  # a few hundred pixels at any image size
    gy, gx = np.mgrid[4 : h - 4 : step, 4 : w - 4 : step]
    grid = np.stack([gy.ravel(), gx.ravel()], axis=1)
    # the gain is read off bright enough background pixels only
    grid = grid[mean[grid[:, 0], grid[:, 1], 0] > 20.0]
    grid_luma = mean[grid[:, 0], grid[:, 1], 0].astype(np.float64)
    # OpenCV's own conversion back, on floats: its float YCrCb is on a scale of 0 to 1 with the
    # chroma's zero at 0.5 (the 8-bit one's at 128, not 127.5)
    grid_ycc = (mean[grid[:, 0], grid[:, 1]] - [0.0, 128.0, 128.0]) / 255.0 + [0.0, 0.5, 0.5]
    grid_ycc = grid_ycc.astype(np.float32)[None]
    grid_bgr = np.zeros((0, 3))
    if len(grid):
        grid_bgr = 255.0 * np.asarray(cv2.cvtColor(grid_ycc, cv2.COLOR_YCrCb2BGR), dtype=np.float64)[0]
    mean32 = mean.astype(np.float32)
    sigma32 = sigma.astype(np.float32)
    inv_luma = (1.0 / np.maximum(mean32[..., 0], 1.0)).astype(np.float32)
    chroma_offset = np.ascontiguousarray(mean32[..., 1:] - 128.0)
    # the departures are averaged over the window, and their noise falls with its side: everywhere
    # (``always``; :func:`_clear_similar` then takes the noise from the count it averaged), or only
    # where the camera is noisy, the chroma's spread well above its floor (``noisy``; elsewhere
    # they stay per pixel)
    window = options.shadow_window_px
    chroma_sigma = np.maximum(sigma32[..., 1], sigma32[..., 2])
    averaged: NDArray[np.bool_] | None = None
    if options.shadow_average == "always":
        noise = chroma_sigma / window  # no map to keep: :func:`_suppress_shadows` reads the options
    else:
        noisy = chroma_sigma > _NOISY * chroma_floor
        # a noisy camera is noisy over whole regions: a stray pixel (a flickering edge) is not one
        kernel = np.ones((window, window), np.uint8)
        noisy = np.asarray(cv2.morphologyEx(noisy.astype(np.uint8), cv2.MORPH_OPEN, kernel), dtype=bool)
        noise = np.where(noisy, chroma_sigma / window, chroma_sigma)
        averaged = noisy if window > 1 and noisy.any() else None
    shadow_tol = options.shadow_chroma_tol + options.t_chroma * noise
    return BackgroundModel(
        mean32,
        sigma32,
        frames,
        options,
        lo,
        hi,
        grid,
        grid_luma,
        grid_bgr,
        inv_luma,
        chroma_offset,
        shadow_tol.astype(np.float32),
        averaged,
        chroma_sigma,
        bool(compressed),
        moved_while_learning(spread),
    )


#: A learning frame's pixel changed (a person, a screen, the camera's exposure settling) where its
#: luminance's spread over the frames is above this many grey levels or its chroma's above the
#: next. A still scene's spread stays below about 12 (the 99th percentile of its pixels with a
#: gain flicker of 5 % per frame; 5.5 with sensor noise of 6 grey levels, 3 under JPEG at
#: quality 40); an arm moving at natural speed over the learning frames leaves 2.5 to 5 % of the
#: 640x480 image above both (a development script, thirty-first session).
_MOVED_LUMA = 15.0
_MOVED_CHROMA = 6.0


def moved_while_learning(spread: NDArray[np.float64]) -> NDArray[np.bool_] | None:
    """Where the picture changed while the background was learned, from the learning frames'
    per-pixel standard deviation of Y, Cr, Cb ((H, W, 3), before the noise floors): pixels
    whose spread is far above a still scene's, in regions of 5x5 pixels at least (an opening
    drops a stray flickering edge). There the model's spread is the change's, wide enough to
    take an arm for background. None where nothing moved."""
    moved = (spread[..., 0] > _MOVED_LUMA) | (np.maximum(spread[..., 1], spread[..., 2]) > _MOVED_CHROMA)
    opened = cv2.morphologyEx(moved.astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    return opened.astype(bool) if opened.any() else None


#: Fewer learning frames than this say nothing of frozen chroma (a few equal values by chance).
_MIN_FRAMES_FROZEN = 10


def frozen_chroma_share(mean: NDArray[np.float64], var: NDArray[np.float64]) -> float:
    """Of the pixels whose luminance varied over the learning frames (and is neither black nor
    saturated), the share whose chroma did not change at all: 0 for a camera's raw frames,
    whose noise reaches every channel, and a good share for a compressed stream's, whose codec
    quantises the chroma's small changes away while the luminance's survive. 0 where too few
    pixels vary to tell (a still picture, a black frame)."""
    luma = mean[..., 0]
    live = (var[..., 0] > 0.25) & (luma > 16.0) & (luma < 240.0)
    n_live = int(np.count_nonzero(live))
    if n_live < 0.1 * live.size:
        return 0.0
    frozen = (var[..., 1] < 1e-9) & (var[..., 2] < 1e-9) & live
    return int(np.count_nonzero(frozen)) / n_live


_LUMA_BGR = np.array([0.114, 0.587, 0.299])

#: A pixel's chroma counts as noisy where its spread exceeds this many times the floor.
_NOISY = 1.5


def estimate_gain(model: BackgroundModel, frame_bgr: U8Array) -> float:
    """Global luminance gain of a frame relative to the background (robust median over a grid)."""
    if len(model._grid) < 10:
        return 1.0
    return _luma_gain(model, _grid_pixels(model, frame_bgr))[0]


def _luma_gain(model: BackgroundModel, pixels: F64Array) -> tuple[float, NDArray[np.bool_]]:
    """The luminance's gain from the grid's pixels (N, 3), and which of them it was read off."""
    # luminance of the grid's pixels with OpenCV's BGR-to-Y weights (ITU-R BT.601)
    ratio = (pixels @ _LUMA_BGR) / model._grid_luma
    # the person covers part of the grid: the median of the ratios near 1 is the scene's gain
    near = np.abs(ratio - _median(ratio)) < 0.15
    return (_median(ratio[near]) if near.any() else 1.0), near


#: A grid pixel's channel says nothing of its gain where the background's is this dark, or the
#: frame's this near saturation.
_DARK, _SATURATED = 20.0, 250.0


def estimate_gains(model: BackgroundModel, frame_bgr: U8Array) -> tuple[float, NDArray[np.float64]]:
    """Global gains of a frame relative to the background: the luminance's
    (:func:`estimate_gain`'s, to the bit) and B's, G's and R's, (3,) (auto exposure scales the
    three alike, auto white balance each its own way). The channels' are the medians of their
    ratios over the grid's pixels that look like the background: those whose luminance ratio is
    near the frame's (the person covers part of the grid), then those whose three ratios are all
    near the three medians (a person's pixel as bright as the wall it covers), of the pixels
    neither too dark in the background nor saturated in the frame in any channel; with fewer than
    10 of them, the luminance's gain for all three."""
    if len(model._grid) < 10:
        return 1.0, np.ones(3)
    pixels = _grid_pixels(model, frame_bgr)
    luma_gain, near = _luma_gain(model, pixels)
    return luma_gain, _channel_gains(pixels, model._grid_bgr, near, luma_gain)


@njit(cache=True, nogil=True)
def _channel_gains(
    pixels: F64Array, grid_bgr: F64Array, near: NDArray[np.bool_], luma_gain: float
) -> F64Array:
    """:func:`estimate_gains`' channel gains from the grid's pixels (N, 3), the background's
    there (N, 3) and the pixels near the luminance's gain (N,) (a NumPy formulation of these few
    hundred values costs 5 times :func:`estimate_gain`, bound by its calls' overhead)."""
    n = pixels.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    ratios = np.empty((n, 3))
    for i in range(n):
        ok = near[i]
        for c in range(3):
            ok = ok and grid_bgr[i, c] > _DARK and pixels[i, c] < _SATURATED
        keep[i] = ok
        if ok:
            for c in range(3):
                ratios[i, c] = pixels[i, c] / grid_bgr[i, c]
    gains = np.full(3, luma_gain)
    chosen = np.empty(n)
    for _ in range(2):
        if keep.sum() < 10:
            break
        for c in range(3):
            k = 0
            for i in range(n):
                if keep[i]:
                    chosen[k] = ratios[i, c]
                    k += 1
            gains[c] = np.median(chosen[:k])
        for i in range(n):
            if keep[i]:
                for c in range(3):
                    if abs(ratios[i, c] - gains[c]) >= 0.05:
                        keep[i] = False
    return gains


#: The channels' gains are undone one by one where they part from their mean by more than this
#: (the white balance has moved), or their mean from 1 by more than ``_EXPOSURE_MOVED`` (the
#: exposure has, and with it every colour's chroma); elsewhere one gain is undone on the
#: luminance alone. Below these the chroma would move by no more than 1 and 2 grey levels (a
#: saturated colour's offset of 40, at mid-grey), and re-rounding all three channels of every
#: pixel for it cost more than it mended: the development set's whole sequences at 1/3 speed
#: tracked 76.0 % with the gains undone one by one every frame, 81.0 % with one gain.
_WHITE_BALANCE_MOVED, _EXPOSURE_MOVED = 0.015, 0.05


def _per_channel(gains: NDArray[np.float64]) -> bool:
    """Whether the channels' ``gains`` (B, G, R) are to be undone one by one."""
    mean = float(gains @ _LUMA_BGR)
    return bool(np.abs(gains - mean).max() > _WHITE_BALANCE_MOVED or abs(mean - 1.0) > _EXPOSURE_MOVED)


def _grid_pixels(model: BackgroundModel, frame_bgr: U8Array) -> NDArray[np.float64]:
    """The frame's B, G, R at the grid's pixels, (N, 3) floats."""
    rows, cols = model._grid[:, 0], model._grid[:, 1]
    if frame_bgr.flags.c_contiguous:
        # one gather along the flat frame: a fifth of the two index arrays' fancy indexing
        pixels = np.take(frame_bgr.reshape(-1, 3), rows * frame_bgr.shape[1] + cols, axis=0)
    else:
        pixels = frame_bgr[rows, cols]
    return pixels.astype(np.float64)


def _median(values: NDArray[np.float64]) -> float:
    """``np.median`` of a non-empty 1-D array, to the bit, without its generality's cost (50
    against 6 µs for 540 values): NaN where any value is; else the middle value, or the mean of
    the middle two for an even count, summed from +0 as ``np.mean`` sums (so that -0 becomes +0)."""
    if np.isnan(values).any():
        return float("nan")
    n = len(values)
    k = n // 2
    if n % 2:
        return 0.0 + float(np.partition(values, k)[k])
    part = np.partition(values, (k - 1, k))
    return (0.0 + float(part[k - 1]) + float(part[k])) / 2.0


@dataclass(frozen=True, eq=False)
class Foreground:
    """A classified rectangle of a frame: ``mask`` (h, w) 0/1, its ``ycc`` (h, w, 3) with the
    gains undone, and the ``gains`` of B, G, R (3,) that were (all three alike with one gain)."""

    mask: U8Array
    ycc: U8Array
    gains: NDArray[np.float64]

    @property
    def gain(self) -> float:
        """The luminance's gain."""
        return float(self.gains @ _LUMA_BGR)


def foreground_mask(
    model: BackgroundModel,
    frame_bgr: U8Array,
    *,
    roi: tuple[int, int, int, int] | None = None,
) -> tuple[U8Array, float]:
    """Classify a frame into foreground (1) and background (0); see :func:`classify`.

    Returns
    -------
    mask : uint8 array of 0 and 1
        The whole frame, or only the ROI's rectangle when one is given.
    gain : float
        The luminance gain that was undone (1.0 without compensation).
    """
    fg = classify(model, frame_bgr, roi=roi)
    return fg.mask, fg.gain


def classify(
    model: BackgroundModel,
    frame_bgr: U8Array,
    *,
    roi: tuple[int, int, int, int] | None = None,
    gain: float | NDArray[np.float64] | None = None,
) -> Foreground:
    """Classify a frame into foreground (1) and background (0).

    Parameters
    ----------
    model : BackgroundModel
    frame_bgr : (H, W, 3) uint8 array
    roi : (x0, y0, x1, y1) or None
        Only this pixel rectangle is classified; the results cover just that rectangle.
    gain : float, (3,) array or None
        The gain to undo, one for all channels or one each for B, G, R (as ``Foreground.gains``
        gives them); None estimates it from this frame (:func:`estimate_gains`, or with
        ``white_balance`` off :func:`estimate_gain`).

    Returns
    -------
    Foreground
        The mask and the YCrCb pixels (gains undone) over the ROI, and the gains.
    """
    if frame_bgr.shape[:2] != model.shape:
        raise ValueError(
            f"frame of size {frame_bgr.shape[1]}x{frame_bgr.shape[0]}, background model of "
            f"{model.shape[1]}x{model.shape[0]}"
        )
    x0, y0, x1, y1 = roi if roi is not None else (0, 0, model.shape[1], model.shape[0])
    opts = model.options
    pixels = frame_bgr[y0:y1, x0:x1]
    if not opts.gain_compensation:
        gains = np.ones(3)
    elif gain is None and not opts.white_balance:
        gains = np.full(3, estimate_gain(model, frame_bgr))
    elif gain is None:
        luma_gain, gains = estimate_gains(model, frame_bgr)
        if not _per_channel(gains):
            gains = np.full(3, luma_gain)
    else:
        gains = np.broadcast_to(np.asarray(gain, dtype=np.float64), (3,)).copy()
    per_channel = opts.white_balance and _per_channel(gains)
    undo = bool(np.any(np.abs(gains - 1.0) > 0.004))
    if undo and per_channel:
        pixels = np.asarray(cv2.multiply(pixels, tuple(float(g) for g in 1.0 / gains) + (0.0,)), np.uint8)
    ycc = np.asarray(cv2.cvtColor(pixels, cv2.COLOR_BGR2YCrCb), dtype=np.uint8)
    if undo and not per_channel:
        # one gain, undone on the luminance only
        ycc = ycc.copy()
        ycc[..., 0] = cv2.convertScaleAbs(ycc[..., 0], alpha=1.0 / float(gains[0]))
    inside = cv2.inRange(ycc, model._lo[y0:y1, x0:x1], model._hi[y0:y1, x0:x1])
    mask = (inside == 0).astype(np.uint8)
    if opts.shadow_suppression:
        _suppress_shadows(model, ycc, (x0, y0, x1, y1), mask)
    return Foreground(mask, ycc, gains)


def _suppress_shadows(
    model: BackgroundModel, ycc: U8Array, roi: tuple[int, int, int, int], mask: U8Array
) -> None:
    """Set to 0 the foreground pixels of ``mask`` (in place) that are explained as a shadow."""
    x0, y0, x1, y1 = roi
    opts = model.options
    lo, hi = float(opts.shadow_ratio[0]), float(opts.shadow_ratio[1])
    rel = float(opts.shadow_chroma_rel)
    inv_luma, offset = model._inv_luma[y0:y1, x0:x1], model._chroma_offset[y0:y1, x0:x1]
    window = opts.shadow_window_px
    averaged = model._shadow_averaged
    if opts.shadow_average == "always" and window > 1:
        if not mask.any():
            return
        assert model._chroma_sigma is not None
        sigma = model._chroma_sigma[y0:y1, x0:x1]
        tol0, t_c = float(opts.shadow_chroma_tol), float(opts.t_chroma)
        vals = _shadow_candidates(mask, ycc, inv_luma, offset, sigma, tol0, t_c, rel, lo, hi)
        # the window's departures, count and summed squared departures (a box filter's means:
        # the box's area cancels in every ratio of them)
        box = (window, window)
        means = np.asarray(cv2.blur(vals, box, borderType=cv2.BORDER_CONSTANT), dtype=np.float32)
        _clear_similar(mask, ycc, vals, means, sigma, tol0, t_c, rel, window // 2)
    elif averaged is None or not averaged[y0:y1, x0:x1].any():
        # per pixel, in one pass over the foreground pixels only
        tol = model._shadow_tol[y0:y1, x0:x1]
        _clear_shadows(mask, ycc, inv_luma, offset, tol, rel, lo, hi)
    elif mask.any():
        tol, where = model._shadow_tol[y0:y1, x0:x1], averaged[y0:y1, x0:x1]
        _clear_shadows_averaged(mask, ycc, inv_luma, offset, tol, where, rel, lo, hi, window)


@njit(cache=True, nogil=True)
def _ratio(ycc: U8Array, inv_luma: F32Array, r: int, c: int) -> float:
    """One pixel's luminance over the background's (a float32, as are the departures)."""
    return np.float32(ycc[r, c, 0]) * inv_luma[r, c]


@njit(cache=True, nogil=True)
def _departures(ycc: U8Array, chroma_offset: F32Array, r: int, c: int, q: float) -> tuple[float, float]:
    """One pixel's chroma departures from the background's chroma scaled by the ratio ``q``."""
    e0 = np.float32(ycc[r, c, 1]) - np.float32(128.0) - chroma_offset[r, c, 0] * q
    e1 = np.float32(ycc[r, c, 2]) - np.float32(128.0) - chroma_offset[r, c, 1] * q
    return e0, e1


@njit(cache=True, nogil=True)
def _is_shadow(q: float, e0: float, e1: float, tol: float, lo: float, hi: float) -> bool:
    """A foreground pixel darker than the background within the shadow's ratios, whose chroma
    departures are within the tolerance."""
    return lo <= q <= hi and abs(e0) <= tol and abs(e1) <= tol


@njit(cache=True, nogil=True)
def _clear_shadows(
    mask: U8Array,
    ycc: U8Array,
    inv_luma: F32Array,
    chroma_offset: F32Array,
    tol: F32Array,
    rel: float,
    lo: float,
    hi: float,
) -> None:
    """The shadow test per pixel, on the foreground pixels only: clears in ``mask`` (in place)
    those darker than the background within the shadow's ratios whose chroma departures are
    within the tolerance (``tol`` plus ``rel`` times the pixel's luminance)."""
    h, w = mask.shape
    for r in range(h):
        for c in range(w):
            if mask[r, c] != 1:
                continue
            q = _ratio(ycc, inv_luma, r, c)
            if not lo <= q <= hi:  # the departures are read only where the ratio can be a shadow's
                continue
            e0, e1 = _departures(ycc, chroma_offset, r, c, q)
            if _is_shadow(q, e0, e1, tol[r, c] + rel * np.float32(ycc[r, c, 0]), lo, hi):
                mask[r, c] = 0


@njit(cache=True, nogil=True)
def _clear_averaged(
    mask: U8Array,
    ycc: U8Array,
    inv_luma: F32Array,
    vals: F32Array,
    means: F32Array,
    tol: F32Array,
    averaged: NDArray[np.bool_],
    rel: float,
    lo: float,
    hi: float,
) -> None:
    """The shadow test on the candidates ``vals`` (:func:`_shadow_candidates`, all of them), with their
    departures averaged over the window (``means``: ``vals`` box-filtered) where ``averaged``;
    clears the shadows in ``mask`` in place."""
    h, w = mask.shape
    for r in range(h):
        for c in range(w):
            if vals[r, c, 2] == 0.0:
                continue  # not a candidate: nothing to clear
            if averaged[r, c]:
                # the mean over the window's candidates: sums over count, the box's area cancels
                e0, e1 = means[r, c, 0] / means[r, c, 2], means[r, c, 1] / means[r, c, 2]
            else:
                e0, e1 = vals[r, c, 0], vals[r, c, 1]
            q = _ratio(ycc, inv_luma, r, c)
            if _is_shadow(q, e0, e1, tol[r, c] + rel * np.float32(ycc[r, c, 0]), lo, hi):
                mask[r, c] = 0


def _clear_shadows_averaged(
    mask: U8Array,
    ycc: U8Array,
    inv_luma: F32Array,
    chroma_offset: F32Array,
    tol: F32Array,
    averaged: NDArray[np.bool_],
    rel: float,
    lo: float,
    hi: float,
    window: int,
) -> None:
    """The shadow test with the chroma departures averaged, where ``averaged``, over the square
    window of side ``window`` around each pixel: the mean over the window's shadow candidates
    only, within the rectangle, so that a limb's pixel beside the plain background keeps its
    full departure rather than one diluted by the background's zeros. Clears the shadows in
    ``mask`` in place."""
    # every candidate (an infinite reach), whatever its departure
    no_sigma = np.zeros(mask.shape, np.float32)
    vals = _shadow_candidates(mask, ycc, inv_luma, chroma_offset, no_sigma, np.inf, 0.0, 0.0, lo, hi)
    means = np.asarray(cv2.blur(vals, (window, window), borderType=cv2.BORDER_CONSTANT), dtype=np.float32)
    _clear_averaged(mask, ycc, inv_luma, vals, means, tol, averaged, rel, lo, hi)


#: Neighbours whose departures differ from a pixel's by more than this many of its chroma's
#: standard deviations (in either channel) are left out of its mean: so that, where the arm lies
#: against its own shadow, neither's pixels are averaged into the other's.
_SIMILAR = 3.0
#: A window whose candidates' departures vary by more than this many times the noise's
#: variance holds two kinds of pixel (their variance is the noise's where they are alike).
_SPREAD = 2.0


@njit(cache=True, nogil=True)
def _shadow_candidates(
    mask: U8Array,
    ycc: U8Array,
    inv_luma: F32Array,
    chroma_offset: F32Array,
    sigma: F32Array,
    tol: float,
    t_chroma: float,
    rel: float,
    lo: float,
    hi: float,
) -> F32Array:
    """The shadow candidates, (h, w, 4): each one's chroma departures, a 1 and the departures'
    summed squares; zeros elsewhere. A candidate is a foreground pixel whose ratio can be a
    shadow's and whose own departure is not so far off that no mean over neighbours like it
    (within ``_SIMILAR`` standard deviations) could be within :func:`_clear_similar`'s tolerance
    (a coloured shirt: most of the body's pixels, which then cost nothing more); with ``tol``
    infinite, every foreground pixel of a shadow's ratio."""
    h, w = mask.shape
    vals = np.zeros((h, w, 4), dtype=np.float32)
    for r in range(h):
        for c in range(w):
            if mask[r, c] != 1:
                continue
            q = _ratio(ycc, inv_luma, r, c)
            if not lo <= q <= hi:
                continue
            e0, e1 = _departures(ycc, chroma_offset, r, c, q)
            reach = tol + (t_chroma + _SIMILAR) * sigma[r, c] + rel * np.float32(ycc[r, c, 0])
            if abs(e0) <= reach and abs(e1) <= reach:
                vals[r, c, 0], vals[r, c, 1], vals[r, c, 2], vals[r, c, 3] = e0, e1, 1.0, e0 * e0 + e1 * e1
    return vals


@njit(cache=True, nogil=True)
def _clear_similar(
    mask: U8Array,
    ycc: U8Array,
    vals: F32Array,
    means: F32Array,
    sigma: F32Array,
    tol: float,
    t_chroma: float,
    rel: float,
    half: int,
) -> None:
    """The shadow test with each candidate's departures (``vals``, :func:`_shadow_candidates`)
    averaged over the candidates of the square window of side ``2 half + 1`` around it whose
    departures are like its own (a sigma filter: within ``_SIMILAR`` standard deviations); the
    tolerance is ``tol`` plus ``t_chroma`` times the mean's noise (``sigma`` over the root of the
    count) plus ``rel`` times the pixel's luminance. Where the window's candidates spread no more
    than noise does (``means``, ``vals`` box-filtered, tells), all of them are alike and their
    plain mean is taken; the neighbours are looked at one by one only where they spread more
    (an edge between two kinds of pixel). A candidate's ratio is a shadow's already.
    Clears the shadows in ``mask`` in place.

    The roots of the counts are looked up (the chain of divisions and a root was half of this
    kernel's time); the float32 arithmetic of the means and their spread is the box filter's,
    so that a spread at the threshold goes the same way as before."""
    h, w = mask.shape
    area = (2 * half + 1) ** 2
    # the noise term's factor for each count a window can hold
    allowance = np.empty(area + 1, dtype=np.float64)
    allowance[0] = t_chroma
    for k in range(1, area + 1):
        allowance[k] = t_chroma / np.sqrt(k)
    for r in range(h):
        for c in range(w):
            if vals[r, c, 2] == 0.0:
                continue  # not a candidate: nothing to clear
            s = sigma[r, c]
            # the window's means, in float32 as the box filter gives them (count: the window's
            # candidates over its area)
            count = means[r, c, 2]
            m0, m1 = means[r, c, 0] / count, means[r, c, 1] / count
            spread = means[r, c, 3] / count - m0 * m0 - m1 * m1  # both channels' variances summed
            n = int(count * area + 0.5)
            if spread > 2.0 * _SPREAD * (s * s):
                r0, r1 = max(r - half, 0), min(r + half + 1, h)
                c0, c1 = max(c - half, 0), min(c + half + 1, w)
                e0, e1 = vals[r, c, 0], vals[r, c, 1]
                near = _SIMILAR * s
                s0 = s1 = 0.0
                k = 0
                for rr in range(r0, r1):
                    for cc in range(c0, c1):
                        if vals[rr, cc, 2] == 0.0:
                            continue
                        d0, d1 = vals[rr, cc, 0], vals[rr, cc, 1]
                        if abs(d0 - e0) <= near and abs(d1 - e1) <= near:
                            s0 += d0
                            s1 += d1
                            k += 1
                m0, m1, n = s0 / k, s1 / k, k
            allowed = tol + allowance[n] * s + rel * np.float32(ycc[r, c, 0])
            # the means rounded to float32 as the departures are
            if abs(np.float32(m0)) <= allowed and abs(np.float32(m1)) <= allowed:
                mask[r, c] = 0
