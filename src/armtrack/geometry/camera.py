"""Pinhole camera with OpenCV's radial-tangential distortion.

World points map to camera coordinates as ``pts_cam = world2cam @ (pts_world - position)``
(camera axes are OpenCV's: x right, y down, z forward), then to pixels with OpenCV's
distortion model. Pixel ``(0, 0)`` is the centre of the top-left pixel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Points closer than this in front of the camera (metres) are treated as behind it.
MIN_DEPTH_M = 1e-6


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy, cx, cy : float
        Intrinsics in pixels.
    distortion : (8,) array
        OpenCV coefficients k1, k2, p1, p2, k3, k4, k5, k6 (missing ones are zero).
    world2cam : (3, 3) array
        Rotation from world to camera axes (rows are the camera axes in world coordinates).
    position : (3,) array
        Camera centre in the world frame, metres.
    fps : float or None
        Frame rate if the setup gives one.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: FloatArray = field(default_factory=lambda: np.zeros(8))
    world2cam: FloatArray = field(default_factory=lambda: np.eye(3))
    position: FloatArray = field(default_factory=lambda: np.zeros(3))
    fps: float | None = None

    def __post_init__(self) -> None:
        dist = np.zeros(8)
        given = np.asarray(self.distortion, dtype=float).ravel()
        if given.size not in (0, 4, 5, 8):
            raise ValueError(f"distortion must have 4, 5 or 8 values, got {given.size}")
        dist[: given.size] = given
        object.__setattr__(self, "distortion", dist)
        rot = np.asarray(self.world2cam, dtype=float).reshape(3, 3)
        object.__setattr__(self, "world2cam", rot)
        object.__setattr__(self, "position", np.asarray(self.position, dtype=float).reshape(3))

    # ------------------------------------------------------------------ conveniences
    @property
    def matrix(self) -> FloatArray:
        """(3, 3) intrinsic matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def cam2world(self) -> FloatArray:
        """(3, 3) rotation from camera to world axes."""
        return self.world2cam.T

    @property
    def optical_axis_world(self) -> FloatArray:
        """(3,) unit vector of the optical axis in the world frame."""
        return self.world2cam[2].copy()

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.distortion != 0.0))

    def world_to_camera(self, pts_world: FloatArray) -> FloatArray:
        """(N, 3) world points to (N, 3) camera coordinates."""
        pts_world = np.asarray(pts_world, dtype=float)
        result: FloatArray = (pts_world - self.position) @ self.world2cam.T
        return result

    # ------------------------------------------------------------------ projection
    def distort(self, xy_norm: FloatArray) -> FloatArray:
        """(N, 2) ideal normalised coordinates to (N, 2) pixels."""
        uv, _ = self._distort_with_jacobian(np.asarray(xy_norm, dtype=float), jacobian=False)
        return uv

    def _distort_with_jacobian(
        self, xy: FloatArray, *, jacobian: bool
    ) -> tuple[FloatArray, FloatArray | None]:
        k1, k2, p1, p2, k3, k4, k5, k6 = self.distortion
        x = xy[..., 0]
        y = xy[..., 1]
        r2 = x * x + y * y
        r4 = r2 * r2
        r6 = r4 * r2
        num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6
        den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6
        radial = num / den
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        uv = np.stack([self.fx * xd + self.cx, self.fy * yd + self.cy], axis=-1)
        if not jacobian:
            return uv, None
        dnum = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4  # d num / d r2
        dden = k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4
        drad = (dnum * den - num * dden) / (den * den)  # d radial / d r2
        # d r2/dx = 2x, d r2/dy = 2y
        dxd_dx = radial + x * drad * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x
        dxd_dy = x * drad * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y
        dyd_dx = y * drad * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y
        dyd_dy = radial + y * drad * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x
        jac = np.empty(xy.shape[:-1] + (2, 2))
        jac[..., 0, 0] = self.fx * dxd_dx
        jac[..., 0, 1] = self.fx * dxd_dy
        jac[..., 1, 0] = self.fy * dyd_dx
        jac[..., 1, 1] = self.fy * dyd_dy
        return uv, jac

    def project(self, pts_world: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Project world points to pixels.

        Parameters
        ----------
        pts_world : (N, 3) array
            Points in the world frame, metres.

        Returns
        -------
        uv_px : (N, 2) array
            Pixel coordinates ``(x, y) = (column, row)``; NaN for points behind the camera.
        in_front : (N,) bool array
            False where a point is behind (or on) the camera plane.
        """
        uv, _, in_front = self.project_with_jacobian(pts_world, jacobian=False)
        return uv, in_front

    def in_image(self, pts_world: FloatArray) -> NDArray[np.bool_]:
        """(N,) whether each world point (N, 3) is seen: in front of the camera and imaged inside
        the image (pixel centres 0 .. width - 1, 0 .. height - 1, half a pixel either side).

        A lens model's polynomial folds back far outside its calibrated field (a barrel lens'
        distorted radius rises, then falls), so a point well outside the view can land inside
        the image; a point counts only where undistorting its pixel gives its own ray back.
        """
        pts_world = np.asarray(pts_world, dtype=float).reshape(-1, 3)
        uv, in_front = self.project(pts_world)
        with np.errstate(invalid="ignore"):
            inside = in_front & (uv[:, 0] >= -0.5) & (uv[:, 0] < self.width - 0.5)
            inside &= (uv[:, 1] >= -0.5) & (uv[:, 1] < self.height - 0.5)
        if self.has_distortion and inside.any():
            cam = self.world_to_camera(pts_world[inside])
            ideal = cam[:, :2] / cam[:, 2:3]
            back = self.undistort_normalised(uv[inside])
            # within a hundredth of a pixel: the iteration converges far tighter than that
            err_px = np.hypot(self.fx * (back[:, 0] - ideal[:, 0]), self.fy * (back[:, 1] - ideal[:, 1]))
            inside[np.flatnonzero(inside)[~(err_px < 0.01)]] = False
        return inside

    def project_with_jacobian(
        self, pts_world: FloatArray, *, jacobian: bool = True
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """Project world points and give d(uv)/d(pts_world).

        Returns
        -------
        uv_px : (N, 2) array
            Pixels, NaN behind the camera.
        d_uv_d_world : (N, 2, 3) array
            Jacobian of each pixel with respect to its world point (NaN behind the camera);
            an empty (N, 0, 0) array when ``jacobian`` is False.
        in_front : (N,) bool array
        """
        pts_cam = self.world_to_camera(np.atleast_2d(pts_world))
        z = pts_cam[:, 2]
        in_front = z > MIN_DEPTH_M
        safe_z = np.where(in_front, z, np.nan)
        inv_z = 1.0 / safe_z
        xy = pts_cam[:, :2] * inv_z[:, None]
        uv, d_uv_d_xy = self._distort_with_jacobian(xy, jacobian=jacobian)
        if not jacobian or d_uv_d_xy is None:
            return uv, np.empty((len(uv), 0, 0)), in_front
        # d(xy)/d(pts_cam) = [[1/z, 0, -x/z], [0, 1/z, -y/z]]
        d_xy_d_cam = np.zeros((len(uv), 2, 3))
        d_xy_d_cam[:, 0, 0] = inv_z
        d_xy_d_cam[:, 1, 1] = inv_z
        d_xy_d_cam[:, 0, 2] = -xy[:, 0] * inv_z
        d_xy_d_cam[:, 1, 2] = -xy[:, 1] * inv_z
        d_uv_d_world = d_uv_d_xy @ d_xy_d_cam @ self.world2cam
        return uv, d_uv_d_world, in_front

    # ------------------------------------------------------------------ back-projection
    def undistort_normalised(self, uv_px: FloatArray) -> FloatArray:
        """(N, 2) pixels to (N, 2) ideal normalised coordinates (iterated to convergence)."""
        pts = np.asarray(uv_px, dtype=np.float64).reshape(-1, 1, 2)
        if not self.has_distortion:
            out = (pts.reshape(-1, 2) - [self.cx, self.cy]) / [self.fx, self.fy]
            return np.asarray(out, dtype=float)
        criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        und = cv2.undistortPoints(pts, self.matrix, self.distortion, criteria=criteria)
        return np.asarray(und, dtype=float).reshape(-1, 2)

    def rays_world(self, uv_px: FloatArray) -> FloatArray:
        """(N, 2) pixels to (N, 3) unit ray directions in the world frame (from ``position``)."""
        xy = self.undistort_normalised(uv_px)
        rays_cam = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
        rays_cam /= np.linalg.norm(rays_cam, axis=1, keepdims=True)
        result: FloatArray = rays_cam @ self.world2cam
        return result

    def scaled(self, factor: float) -> Camera:
        """The same camera at an image scaled by ``factor`` (pixel centres kept consistent)."""
        return Camera(
            width=int(round(self.width * factor)),
            height=int(round(self.height * factor)),
            fx=self.fx * factor,
            fy=self.fy * factor,
            cx=(self.cx + 0.5) * factor - 0.5,
            cy=(self.cy + 0.5) * factor - 0.5,
            distortion=self.distortion,
            world2cam=self.world2cam,
            position=self.position,
            fps=self.fps,
        )


def world2cam_from_look_at(
    position: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)
) -> FloatArray:
    """World-to-camera rotation for a camera at ``position`` looking at ``target``.

    Camera axes are OpenCV's (x right, y down, z forward); ``up`` (world) points up in the image.

    Raises
    ------
    ValueError
        If the target equals the position or ``up`` is parallel to the viewing direction.
    """
    position_world = np.asarray(position, dtype=float)
    forward = np.asarray(target, dtype=float) - position_world
    norm = np.linalg.norm(forward)
    if norm < 1e-12:
        raise ValueError("look_at must differ from the camera position")
    forward /= norm
    up_vec = np.asarray(up, dtype=float)
    right = np.cross(forward, up_vec)
    rnorm = np.linalg.norm(right)
    if rnorm < 1e-9:
        raise ValueError("up must not be parallel to the viewing direction")
    right /= rnorm
    down = np.cross(forward, right)
    return np.stack([right, down, forward])


def check_rotation(matrix: FloatArray, *, tol: float = 1e-3) -> str | None:
    """Return why ``matrix`` is not a proper rotation, or None if it is one."""
    mat = np.asarray(matrix, dtype=float)
    if mat.shape != (3, 3):
        return f"a 3x3 matrix, got shape {mat.shape}"
    if not np.isfinite(mat).all():
        # NaN compares false with every tolerance below, so it must be caught first
        return "a matrix of finite numbers, got a NaN or infinite entry"
    err = np.abs(mat @ mat.T - np.eye(3)).max()
    if err > tol:
        return f"an orthonormal matrix (R @ R.T = I), got deviation {err:.3g}"
    det = np.linalg.det(mat)
    if det < 0:
        return f"a rotation with determinant +1, got {det:.3g}"
    return None
