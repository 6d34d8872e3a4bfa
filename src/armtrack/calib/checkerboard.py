"""The checkerboard target: its geometry, corner detection and a canonical corner order.

A board is named by its *inner* corners, ``cols x rows`` (a board of 10 x 7 squares has
9 x 6 inner corners). Board coordinates, metres: the first inner corner is the origin,
x runs along a row of ``cols`` corners, y along a column of ``rows`` corners, and
z = x cross y points into the board (away from a viewer of the printed face). The board's
corner square next to the first inner corner is black, as in OpenCV's printed pattern
(its top-left square). Corners are listed row by row: index ``k`` is column ``k % cols``,
row ``k // cols``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Board:
    """A checkerboard of ``cols x rows`` inner corners with squares ``square_m`` on a side."""

    cols: int
    rows: int
    square_m: float

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise ValueError(f"a board needs at least 2x2 inner corners, got {self.cols}x{self.rows}")
        if not np.isfinite(self.square_m) or self.square_m <= 0:
            raise ValueError(f"the square size must be positive (metres), got {self.square_m}")

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV's ``patternSize``: (corners per row, corners per column)."""
        return (self.cols, self.rows)

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    @property
    def grid(self) -> NDArray[np.int_]:
        """(N, 2) integer (column, row) of each corner, row by row."""
        col, row = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        return np.stack([col.ravel(), row.ravel()], axis=1)

    @property
    def pts_board(self) -> FloatArray:
        """(N, 3) corner positions in board coordinates, metres (z = 0)."""
        pts = np.zeros((self.n_corners, 3))
        pts[:, :2] = self.grid * self.square_m
        return pts

    def __str__(self) -> str:
        return f"{self.cols}x{self.rows}"


def parse_board(text: str, square_m: float) -> Board:
    """A board from ``"COLSxROWS"`` (inner corners) and the square size in metres.

    Raises
    ------
    UserError
        With one line saying what was expected.
    """
    match = re.fullmatch(r"\s*(\d+)\s*[xX*,]\s*(\d+)\s*", text or "")
    if match is None:
        raise UserError(f"--board must be COLSxROWS inner corners, e.g. 9x6, got {text!r}")
    cols, rows = int(match.group(1)), int(match.group(2))
    if cols < 2 or rows < 2:
        raise UserError(f"--board needs at least 2x2 inner corners, got {cols}x{rows}")
    if not np.isfinite(square_m) or square_m <= 0:
        raise UserError(f"--square must be a positive length in metres, got {square_m}")
    if square_m > 1.0:
        raise UserError(f"--square is in metres (e.g. 0.025 for 25 mm), got {square_m}")
    return Board(cols, rows, float(square_m))


def to_gray(image: NDArray[np.generic]) -> NDArray[np.uint8]:
    """An 8-bit single-channel copy of a BGR, BGRA or grey image."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    elif img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    elif img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    elif img.ndim != 2:
        raise ValueError(f"expected an (H, W) or (H, W, 3) image, got shape {img.shape}")
    if img.dtype != np.uint8:
        scale = 255.0 if np.issubdtype(img.dtype, np.floating) and img.max() <= 1.0 else 1.0
        img = np.clip(img.astype(np.float64) * scale, 0, 255).round().astype(np.uint8)
    return np.ascontiguousarray(img)


def find_corners(image: NDArray[np.generic], board: Board) -> FloatArray | None:
    """Inner corners of ``board`` in an image, to sub-pixel accuracy, or None if not found.

    Uses OpenCV's sector-based detector (``findChessboardCornersSB``), which is robust to
    blur, falling back to the classic ``findChessboardCorners``; either way the corners are
    refined by ``cornerSubPix``.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        Grey or BGR image.

    Returns
    -------
    uv_px : (N, 2) array or None
        Corners in OpenCV's order (row by row), ``(x, y)`` pixels; not yet put in the
        board's canonical order (see :func:`canonical_order`).
    """
    gray = to_gray(image)
    flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    found, corners = cv2.findChessboardCornersSB(gray, board.pattern_size, flags=flags)
    if not found or corners is None:
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags=flags)
        if not found or corners is None:
            return None
    corners = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
    if corners.shape[0] != board.n_corners:
        return None
    # cornerSubPix on top of the SB detector's corners: on rendered boards with known
    # corners it brings the RMS error from 0.14 px to 0.08 px. The window (2 * half + 1
    # pixels) stays within 0.35 of the closest corner spacing so no neighbour falls in it.
    grid = corners.reshape(board.rows, board.cols, 2)
    spacing = min(
        float(np.linalg.norm(np.diff(grid, axis=1), axis=2).min()),
        float(np.linalg.norm(np.diff(grid, axis=0), axis=2).min()),
    )
    half = int(np.clip(round(0.35 * spacing), 2, 12))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-3)
    corners = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria)
    uv_px = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    if uv_px.shape[0] != board.n_corners:
        return None
    return uv_px


def _square_means(gray: NDArray[np.uint8], uv_px: FloatArray, board: Board) -> tuple[float, float]:
    """Mean grey of the interior squares of even and of odd (column + row) parity."""
    grid_uv = uv_px.reshape(board.rows, board.cols, 2)
    # Square centres as the mean of their four corners (good under perspective and distortion).
    centres = 0.25 * (grid_uv[:-1, :-1] + grid_uv[1:, :-1] + grid_uv[:-1, 1:] + grid_uv[1:, 1:])
    col, row = np.meshgrid(np.arange(board.cols - 1), np.arange(board.rows - 1))
    even = ((col + row) % 2 == 0).ravel()
    pts = centres.reshape(-1, 2).astype(np.float32)
    blurred = cv2.blur(gray, (3, 3))
    values = (
        cv2.remap(
            blurred,
            pts[:, None, 0].copy(),
            pts[:, None, 1].copy(),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        .ravel()
        .astype(np.float64)
    )
    return float(values[even].mean()), float(values[~even].mean()) if (~even).any() else float("nan")


def canonical_order(image: NDArray[np.generic], uv_px: FloatArray, board: Board) -> tuple[FloatArray, bool]:
    """Put detected corners in the board's canonical order (see the module docstring).

    A detector may list the corners starting from either end of the board, and mirrored.
    The mirrored orders are those in which the board's z axis would point toward the
    camera (a board seen through its back); the remaining 180-degree ambiguity is settled
    by colour: the squares of even (column + row) parity between inner corners are black,
    like the corner square at the first corner. That needs ``cols + rows`` odd (e.g. 9x6);
    for other boards the order is kept as the detector gave it and ``False`` is returned.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
    uv_px : (N, 2) array
        Corners as :func:`find_corners` gives them.

    Returns
    -------
    uv_px : (N, 2) array
        The corners in canonical order.
    certain : bool
        Whether the order is fixed by the board's colours.
    """
    grid_uv = np.asarray(uv_px, dtype=np.float64).reshape(board.rows, board.cols, 2)
    # Handedness: in the image (x right, y down), board x cross board y must be positive
    # for the printed face to be the one seen (z into the board, away from the camera).
    dx = grid_uv[0, -1] - grid_uv[0, 0]
    dy = grid_uv[-1, 0] - grid_uv[0, 0]
    if dx[0] * dy[1] - dx[1] * dy[0] < 0:
        grid_uv = grid_uv[::-1]  # flip the rows: now seen from the front
    uv = grid_uv.reshape(-1, 2)
    if (board.cols + board.rows) % 2 == 0:
        return uv.copy(), False
    even_mean, odd_mean = _square_means(to_gray(image), uv, board)
    if even_mean > odd_mean:
        uv = uv[::-1]  # a 180-degree turn of the board swaps the parities when cols + rows is odd
    return uv.copy(), True
