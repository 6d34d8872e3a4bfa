"""Exact images of a checkerboard seen by a known camera, for tests and self-checks.

Each pixel is cut into ``supersample x supersample`` sub-pixels; each sub-pixel's ray (with
the camera's distortion undone exactly) is cut with the board plane and takes the colour
of the square it hits, so the image is right under any distortion. Rays are computed once
per camera and reused for every board pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.calib.checkerboard import Board
from armtrack.geometry.camera import Camera

FloatArray = NDArray[np.float64]

#: Grey levels (0..1) of the board's squares, its white margin and the scene behind it.
BLACK = 0.08
WHITE = 0.92
BACKGROUND = 0.45


@dataclass(frozen=True, eq=False)
class BoardRenderer:
    """Renders ``board`` (with a white margin of ``margin_squares``) through ``camera``.

    Parameters
    ----------
    camera : Camera
        Intrinsics and distortion; its pose is the default viewpoint for world poses.
    board : Board
    supersample : int
        Sub-pixels per pixel side (anti-aliasing).
    margin_squares : float
        Width of the white border around the outer squares, in squares.
    """

    camera: Camera
    board: Board
    supersample: int = 3
    margin_squares: float = 0.75
    _rays_cam: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = self.supersample
        offsets = (np.arange(s) + 0.5) / s - 0.5
        xs = (np.arange(self.camera.width)[:, None] + offsets[None, :]).ravel()
        ys = (np.arange(self.camera.height)[:, None] + offsets[None, :]).ravel()
        gx, gy = np.meshgrid(xs, ys)
        uv = np.stack([gx.ravel(), gy.ravel()], axis=1)
        xy = self.camera.undistort_normalised(uv)
        rays_cam = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
        object.__setattr__(self, "_rays_cam", rays_cam)

    def render_cam(
        self,
        board2cam: FloatArray,
        board_origin_cam: FloatArray,
        *,
        rng: np.random.Generator | None = None,
        blur_sigma_px: float = 0.7,
        noise_sigma: float = 2.0,
    ) -> NDArray[np.uint8]:
        """An (H, W) uint8 image of the board at a pose given in camera coordinates.

        Parameters
        ----------
        board2cam : (3, 3) array
            Rotation from board to camera axes.
        board_origin_cam : (3,) array
            The first inner corner in camera coordinates, metres.
        rng : numpy.random.Generator or None
            Source of the Gaussian grey-level noise (none without it).
        blur_sigma_px : float
            Gaussian blur (optics), pixels; 0 for none.
        noise_sigma : float
            Noise standard deviation in grey levels (0..255).
        """
        rot = np.asarray(board2cam, dtype=float)
        origin = np.asarray(board_origin_cam, dtype=float)
        rays = self._rays_cam
        # A ray X = lam * d meets the plane n . (X - origin) = 0 at lam = (n . origin) / (n . d);
        # the board coordinates of the hit are its projections on the board's x and y axes.
        along_n = rays @ rot[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (origin @ rot[:, 2]) / along_n
        hit = np.isfinite(lam) & (lam > 0)
        sq = self.board.square_m
        bx = (lam * (rays @ rot[:, 0]) - origin @ rot[:, 0]) / sq
        by = (lam * (rays @ rot[:, 1]) - origin @ rot[:, 1]) / sq
        # Squares span [-1, cols] x [-1, rows] in square units; index 0 is the corner square.
        ix = np.floor(bx).astype(np.int64) + 1
        iy = np.floor(by).astype(np.int64) + 1
        on_squares = hit & (ix >= 0) & (ix <= self.board.cols) & (iy >= 0) & (iy <= self.board.rows)
        m = self.margin_squares
        on_board = (
            hit & (bx >= -1 - m) & (bx <= self.board.cols + m) & (by >= -1 - m) & (by <= self.board.rows + m)
        )
        grey = np.full(len(rays), BACKGROUND, dtype=np.float32)
        grey[on_board] = WHITE
        black = on_squares & ((ix + iy) % 2 == 0)
        grey[black] = BLACK
        s = self.supersample
        h, w = self.camera.height, self.camera.width
        img = grey.reshape(h, s, w, s).mean(axis=(1, 3)) * 255.0
        if blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), blur_sigma_px)
        if rng is not None and noise_sigma > 0:
            img = img + rng.normal(0.0, noise_sigma, img.shape)
        return np.clip(img, 0, 255).round().astype(np.uint8)

    def render_world(
        self,
        board2world: FloatArray,
        board_origin_world: FloatArray,
        *,
        camera: Camera | None = None,
        **kwargs: object,
    ) -> NDArray[np.uint8]:
        """As :meth:`render_cam` for a board pose in the world, seen by ``camera`` (default: own)."""
        cam = self.camera if camera is None else camera
        board2cam = cam.world2cam @ np.asarray(board2world, dtype=float)
        origin_cam = cam.world2cam @ (np.asarray(board_origin_world, dtype=float) - cam.position)
        return self.render_cam(board2cam, origin_cam, **kwargs)  # type: ignore[arg-type]
