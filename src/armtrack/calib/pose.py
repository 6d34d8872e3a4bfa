"""The camera's pose in the world (shoulder) frame from a checkerboard laid at a measured place.

The board's first inner corner is at ``origin_world`` and its x (along a row of corners)
and y (along a column) axes are given as world directions; see
:mod:`armtrack.calib.checkerboard` for the board's own conventions. With the camera's
intrinsics known, ``solvePnP`` gives the board's pose in the camera, and composing the two
gives the camera's world pose.

Default placement (:data:`TABLE_X_WORLD`, :data:`TABLE_Y_WORLD`): the board lies face up
on a table in front of the person, the right way up *for the person*: its rows run to the
person's right (world -y) and its columns toward the person (world -x), so its first inner
corner (next to the black corner square, the top-left as printed) is the one farthest from
the person on their left.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.calib.checkerboard import Board
from armtrack.geometry.camera import Camera

FloatArray = NDArray[np.float64]

#: Board x axis for a board lying face up in front of the person, read by the person.
TABLE_X_WORLD = (0.0, -1.0, 0.0)
#: Board y axis of the same placement (x cross y = down: the printed face looks up).
TABLE_Y_WORLD = (-1.0, 0.0, 0.0)

#: Largest angle (degrees) between the given board axes and a right angle.
MAX_AXIS_SKEW_DEG = 5.0


@dataclass(frozen=True, eq=False)
class BoardPlacement:
    """Where the board lies in the world.

    Parameters
    ----------
    origin_world : (3,) array
        The board's first inner corner, world frame, metres.
    x_world, y_world : (3,) array
        World directions of the board's x and y axes (any length; y is made exactly
        perpendicular to x).
    """

    origin_world: FloatArray
    x_world: FloatArray
    y_world: FloatArray

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin_world, dtype=float).reshape(3)
        bx = np.asarray(self.x_world, dtype=float).reshape(3)
        by = np.asarray(self.y_world, dtype=float).reshape(3)
        if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(bx)) and np.all(np.isfinite(by))):
            raise ValueError("the board origin and axes must be finite")
        nx, ny = np.linalg.norm(bx), np.linalg.norm(by)
        if nx < 1e-9 or ny < 1e-9:
            raise ValueError("the board axes must be non-zero vectors")
        bx, by = bx / nx, by / ny
        skew = abs(90.0 - np.degrees(np.arccos(np.clip(bx @ by, -1.0, 1.0))))
        if skew > MAX_AXIS_SKEW_DEG:
            angle = 90.0 - skew
            raise ValueError(
                f"the board's x and y axes must be perpendicular, they are {angle:.1f} deg apart"
            )
        by = by - (by @ bx) * bx
        by /= np.linalg.norm(by)
        object.__setattr__(self, "origin_world", origin)
        object.__setattr__(self, "x_world", bx)
        object.__setattr__(self, "y_world", by)

    @property
    def board2world(self) -> FloatArray:
        """(3, 3) rotation from board to world axes (columns are the board axes in the world)."""
        return np.stack([self.x_world, self.y_world, np.cross(self.x_world, self.y_world)], axis=1)

    def pts_world(self, board: Board) -> FloatArray:
        """(N, 3) the board's corners in the world frame, metres."""
        result: FloatArray = board.pts_board @ self.board2world.T + self.origin_world
        return result


@dataclass(frozen=True, eq=False)
class PoseResult:
    """The camera's pose from a board view.

    Attributes
    ----------
    camera : Camera
        The input intrinsics with the solved ``world2cam`` and ``position``.
    rms_px : float
        RMS reprojection error of the corners, pixels.
    max_px : float
        Largest corner reprojection error, pixels.
    distance_m : float
        Camera centre to the shoulder (the world origin), metres.
    board_distance_m : float
        Camera centre to the board's centre, metres.
    """

    camera: Camera
    rms_px: float
    max_px: float
    distance_m: float
    board_distance_m: float


def pose_from_board(
    camera: Camera,
    uv_px: FloatArray,
    board: Board,
    placement: BoardPlacement,
    *,
    shoulder_world: ArrayLike = (0.0, 0.0, 0.0),
) -> PoseResult:
    """Solve the camera's world pose from one view of a board at a known place.

    Parameters
    ----------
    camera : Camera
        Intrinsics and distortion (its pose is ignored).
    uv_px : (N, 2) array
        The board's corners in canonical order (:func:`~armtrack.calib.checkerboard.canonical_order`).
    board : Board
    placement : BoardPlacement
    shoulder_world : (3,) array
        Where the shoulder is, for the reported distance.

    Returns
    -------
    PoseResult
    """
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    if uv.shape[0] != board.n_corners:
        raise ValueError(f"expected {board.n_corners} corners for a {board} board, got {uv.shape[0]}")
    obj = board.pts_board
    # IPPE is made for planar targets (no 4-fold pose flip of the general solvers); then
    # Levenberg-Marquardt polishes the reprojection error over all corners.
    img = uv.reshape(-1, 1, 2)
    k, dist = camera.matrix, camera.distortion
    ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise ValueError("solvePnP found no pose for the board")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec, tvec)
    board2cam = cv2.Rodrigues(rvec)[0]
    board_origin_cam = np.asarray(tvec, dtype=float).reshape(3)
    # X_cam = board2cam @ X_board + t and X_board = board2world.T @ (X_world - origin), so
    # world2cam = board2cam @ board2world.T and the camera centre (X_cam = 0) is
    # origin - board2world @ board2cam.T @ t.
    board2world = placement.board2world
    world2cam = board2cam @ board2world.T
    position = placement.origin_world - board2world @ (board2cam.T @ board_origin_cam)
    solved = Camera(
        camera.width,
        camera.height,
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        camera.distortion,
        world2cam,
        position,
        camera.fps,
    )
    pts_world = placement.pts_world(board)
    uv_hat, _ = solved.project(pts_world)
    err = np.linalg.norm(uv_hat - uv, axis=1)
    centre_world = pts_world.mean(axis=0)
    return PoseResult(
        camera=solved,
        rms_px=float(np.sqrt(np.mean(err**2))),
        max_px=float(err.max()),
        distance_m=float(np.linalg.norm(position - np.asarray(shoulder_world, dtype=float))),
        board_distance_m=float(np.linalg.norm(position - centre_world)),
    )


def rotation_angle_deg(rot_a: FloatArray, rot_b: FloatArray) -> float:
    """The angle (degrees) of the rotation taking ``rot_b`` to ``rot_a``."""
    rel = np.asarray(rot_a, dtype=float) @ np.asarray(rot_b, dtype=float).T
    cos = np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos)))
