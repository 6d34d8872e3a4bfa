"""Known cameras, board poses and board placements of the calibration tests."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from armtrack.calib.checkerboard import Board
from armtrack.calib.pose import TABLE_X_WORLD, TABLE_Y_WORLD, BoardPlacement
from armtrack.calib.render import BoardRenderer
from armtrack.geometry.camera import Camera
from armtrack.io.setup import paper_camera

#: A webcam-like camera: 640x480, fx = fy = 600 px, barrel distortion, centre off the middle.
WEBCAM = Camera(640, 480, 600.0, 600.0, 322.0, 236.5, np.array([-0.15, 0.05, 0.0, 0.0, 0.0]))
INTRINSICS_BOARD = Board(9, 6, 0.03)
POSE_BOARD = Board(9, 6, 0.04)

#: Board views for intrinsics: (u, v) pixel of the board centre, depth (m), tilt about the
#: camera's x and y axes and turn about the board normal (radians).
VIEWS = (
    (320, 240, 0.45, 0.0, 0.0, 0.0),
    (175, 135, 0.55, 0.4, -0.3, 0.1),
    (465, 135, 0.55, 0.4, 0.3, -0.1),
    (175, 345, 0.55, -0.4, -0.3, 0.05),
    (465, 345, 0.55, -0.4, 0.3, 0.0),
    (320, 240, 0.60, 0.6, 0.0, 0.3),
    (320, 240, 0.60, 0.0, 0.6, -0.3),
    (200, 240, 0.40, 0.2, -0.5, 1.57),
    (450, 240, 0.40, -0.2, 0.5, 1.57),
    (320, 120, 0.50, 0.5, 0.1, 0.0),
    (320, 360, 0.50, -0.5, -0.1, 0.0),
    (320, 240, 0.35, 0.15, 0.15, 0.2),
)


def _rot(rvec: tuple[float, float, float]) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, dtype=float))[0]


@dataclass(frozen=True, eq=False)
class RenderedView:
    image: np.ndarray  # (H, W) uint8
    uv_true_px: np.ndarray  # (N, 2) true corners in canonical order


def board_pose_cam(u: float, v: float, depth: float, ax: float, ay: float, az: float, board: Board):
    """Board-to-camera rotation and first-corner position putting the board centre at pixel (u, v)."""
    rot = _rot((ax, ay, 0.0)) @ _rot((0.0, 0.0, az))
    xy = WEBCAM.undistort_normalised(np.array([[u, v]], dtype=float))[0]
    centre_cam = np.array([xy[0], xy[1], 1.0]) * depth
    centre_board = np.array([(board.cols - 1) / 2, (board.rows - 1) / 2, 0.0]) * board.square_m
    return rot, centre_cam - rot @ centre_board


#: Where the pose board lies: face up on a table 0.30 m below the shoulder, in front of the person.
TABLE_PLACEMENT = BoardPlacement(
    np.array([0.30, 0.16, -0.30]), np.array(TABLE_X_WORLD), np.array(TABLE_Y_WORLD)
)
#: The same board turned 90 degrees on the table (rows toward the person), on a higher table.
TURNED_PLACEMENT = BoardPlacement(
    np.array([0.22, -0.10, -0.25]), np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
)


@dataclass(frozen=True, eq=False)
class PoseScene:
    camera: Camera
    placement: BoardPlacement
    image: np.ndarray


def render_intrinsic_views() -> list[RenderedView]:
    """The :data:`VIEWS` of :data:`INTRINSICS_BOARD` through :data:`WEBCAM`, with their true corners."""
    renderer = BoardRenderer(WEBCAM, INTRINSICS_BOARD, supersample=3)
    rng = np.random.default_rng(20240605)
    out = []
    for view in VIEWS:
        rot, origin = board_pose_cam(*view, board=INTRINSICS_BOARD)
        image = renderer.render_cam(rot, origin, rng=rng, blur_sigma_px=0.7, noise_sigma=2.0)
        pts_cam = INTRINSICS_BOARD.pts_board @ rot.T + origin
        uv_true, _ = WEBCAM.project(pts_cam)  # WEBCAM sits at the origin with identity rotation
        out.append(RenderedView(image, uv_true))
    return out


def render_pose_scenes() -> dict[str, PoseScene]:
    """The pose board on a table seen by the paper's camera, and turned, seen from the side."""
    rng = np.random.default_rng(7)
    scenes = {}
    for name, camera, placement in (
        ("paper", paper_camera(), TABLE_PLACEMENT),
        ("turned", paper_camera(azimuth_deg=20.0, distance_m=1.2, tilt_deg=35.0), TURNED_PLACEMENT),
    ):
        renderer = BoardRenderer(camera, POSE_BOARD, supersample=3)
        image = renderer.render_world(placement.board2world, placement.origin_world, rng=rng)
        scenes[name] = PoseScene(camera, placement, image)
    return scenes
