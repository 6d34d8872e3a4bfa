"""The camera's world pose from a board lying at a known place, seen by the paper's camera."""

from __future__ import annotations

import numpy as np
import pytest
from calib_scenes import POSE_BOARD, TABLE_PLACEMENT, PoseScene

from armtrack.calib.checkerboard import canonical_order, find_corners
from armtrack.calib.pose import (
    TABLE_X_WORLD,
    TABLE_Y_WORLD,
    BoardPlacement,
    pose_from_board,
    rotation_angle_deg,
)
from armtrack.io.setup import paper_camera


def test_table_default_axes_put_the_printed_face_up() -> None:
    placement = BoardPlacement(np.zeros(3), np.array(TABLE_X_WORLD), np.array(TABLE_Y_WORLD))
    np.testing.assert_allclose(placement.board2world[:, 2], [0.0, 0.0, -1.0])  # z into the board = down
    assert np.linalg.det(placement.board2world) == pytest.approx(1.0)


def test_exact_corners_give_the_exact_pose() -> None:
    camera = paper_camera(azimuth_deg=-15.0)
    uv, _ = camera.project(TABLE_PLACEMENT.pts_world(POSE_BOARD))
    res = pose_from_board(camera, uv, POSE_BOARD, TABLE_PLACEMENT)
    assert np.abs(res.camera.position - camera.position).max() < 1e-6
    assert rotation_angle_deg(res.camera.world2cam, camera.world2cam) < 1e-5
    assert res.rms_px < 1e-6
    assert res.distance_m == pytest.approx(1.3, abs=1e-6)


@pytest.mark.parametrize("name", ["paper", "turned"])
def test_rendered_board_gives_camera_within_a_centimetre(
    pose_scenes: dict[str, PoseScene], name: str
) -> None:
    scene = pose_scenes[name]
    uv = find_corners(scene.image, POSE_BOARD)
    assert uv is not None
    uv, certain = canonical_order(scene.image, uv, POSE_BOARD)
    assert certain
    res = pose_from_board(scene.camera, uv, POSE_BOARD, scene.placement)
    # Measured (paper / turned): position off by 2.2 / 0.2 mm, rotation by 0.09 / 0.02 deg,
    # RMS reprojection 0.13 / 0.05 px.
    assert np.linalg.norm(res.camera.position - scene.camera.position) < 0.01
    assert rotation_angle_deg(res.camera.world2cam, scene.camera.world2cam) < 0.5
    assert res.rms_px < 0.3
    assert res.distance_m == pytest.approx(np.linalg.norm(scene.camera.position), abs=0.01)


def test_wrong_first_corner_would_move_the_camera(pose_scenes: dict[str, PoseScene]) -> None:
    # Why the canonical order matters: the detector's order turned 180 degrees puts the camera
    # far from where it is.
    scene = pose_scenes["paper"]
    uv = find_corners(scene.image, POSE_BOARD)
    assert uv is not None
    uv, _ = canonical_order(scene.image, uv, POSE_BOARD)
    res = pose_from_board(scene.camera, uv[::-1], POSE_BOARD, scene.placement)
    assert np.linalg.norm(res.camera.position - scene.camera.position) > 0.2


@pytest.mark.parametrize(
    ("x_world", "y_world", "message"),
    [
        ((1.0, 0.0, 0.0), (0.5, 1.0, 0.0), "perpendicular"),
        ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), "non-zero"),
        ((np.nan, 0.0, 0.0), (0.0, 1.0, 0.0), "finite"),
    ],
)
def test_bad_placement_axes_are_rejected(x_world, y_world, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BoardPlacement(np.zeros(3), np.array(x_world), np.array(y_world))


def test_nearly_perpendicular_axes_are_squared_up() -> None:
    placement = BoardPlacement(np.zeros(3), np.array([2.0, 0.0, 0.0]), np.array([0.02, 1.0, 0.0]))
    rot = placement.board2world
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rot[:, 0], [1.0, 0.0, 0.0])
