"""Intrinsics recovered from rendered checkerboard views of a known webcam-like camera."""

from __future__ import annotations

import numpy as np
import pytest
from calib_scenes import INTRINSICS_BOARD, WEBCAM, RenderedView

from armtrack.calib.checkerboard import find_corners
from armtrack.calib.intrinsics import (
    IntrinsicsResult,
    View,
    calibrate_intrinsics,
    select_views,
    write_opencv_yaml,
)
from armtrack.errors import UserError
from armtrack.io.setup import setup_from_dict


@pytest.fixture(scope="module")
def views(intrinsic_views: list[RenderedView]) -> list[View]:
    out = []
    for i, rendered in enumerate(intrinsic_views):
        uv = find_corners(rendered.image, INTRINSICS_BOARD)
        assert uv is not None, f"board not found in view {i}"
        out.append(View(f"view{i}", uv))
    return out


@pytest.fixture(scope="module")
def result(views: list[View]) -> IntrinsicsResult:
    return calibrate_intrinsics(views, INTRINSICS_BOARD, (640, 480))


def test_focal_lengths_within_one_percent(result: IntrinsicsResult) -> None:
    cam = result.camera
    # Measured: fx 600.27, fy 600.21 (true 600).
    assert abs(cam.fx / WEBCAM.fx - 1) < 0.01
    assert abs(cam.fy / WEBCAM.fy - 1) < 0.01


def test_principal_point_within_three_pixels(result: IntrinsicsResult) -> None:
    cam = result.camera
    # Measured: cx 321.84 (true 322.0), cy 236.66 (true 236.5).
    assert abs(cam.cx - WEBCAM.cx) < 3.0
    assert abs(cam.cy - WEBCAM.cy) < 3.0


def test_radial_distortion_and_reprojection(result: IntrinsicsResult) -> None:
    # Measured: k1 -0.144 (true -0.15); RMS 0.081 px over 12 views, worst view 0.16 px.
    assert abs(result.camera.distortion[0] - WEBCAM.distortion[0]) < 0.03
    assert result.rms_px < 0.3
    assert result.per_view_rms_px.shape == (12,)
    assert result.per_view_rms_px.max() < 0.3
    assert result.coverage > 0.9


def test_calibrated_camera_maps_pixels_like_the_true_one(result: IntrinsicsResult) -> None:
    # k1, k2 and k3 trade against each other; what matters is the pixel-to-ray mapping.
    xs, ys = np.meshgrid(np.linspace(20, 620, 16), np.linspace(20, 460, 12))
    uv = np.stack([xs.ravel(), ys.ravel()], axis=1)
    xy_true = WEBCAM.undistort_normalised(uv)
    uv_back = result.camera.distort(xy_true)
    err = np.linalg.norm(uv_back - uv, axis=1)
    # Measured: 0.30 px RMS, max 0.84 px at the image corners (beyond the outermost views).
    assert np.sqrt(np.mean(err**2)) < 0.6
    assert err.max() < 1.5


def test_fixed_k3_keeps_k1(views: list[View]) -> None:
    res = calibrate_intrinsics(views, INTRINSICS_BOARD, (640, 480), fix_k3=True)
    assert res.camera.distortion[4] == 0.0
    # Measured: k1 -0.1495, k2 0.0489 (true -0.15, 0.05).
    assert abs(res.camera.distortion[0] - WEBCAM.distortion[0]) < 0.01
    assert abs(res.camera.distortion[1] - WEBCAM.distortion[1]) < 0.01
    assert abs(res.camera.fx / WEBCAM.fx - 1) < 0.01


def test_too_few_views_is_a_user_error(views: list[View]) -> None:
    with pytest.raises(UserError, match="at least 3"):
        calibrate_intrinsics(views[:2], INTRINSICS_BOARD, (640, 480))


def test_select_views_spreads_evenly(views: list[View]) -> None:
    chosen = select_views(views, 4)
    assert [v.name for v in chosen] == ["view0", "view4", "view7", "view11"]
    assert len(select_views(views, 40)) == 12


def test_opencv_yaml_is_read_back_by_the_setup_loader(result: IntrinsicsResult, tmp_path) -> None:
    write_opencv_yaml(result.camera, tmp_path / "cam.yaml", rms_px=result.rms_px)
    data = {
        "camera": {"intrinsics": "cam.yaml", "position": [1.0, 0.0, 0.5], "look_at": [0.0, 0.0, 0.0]},
        "arm": {
            "upper_arm_length": 0.3,
            "forearm_length": 0.26,
            "hand_length": 0.18,
            "upper_arm_diameter": [0.1, 0.08],
            "forearm_diameter": [0.08, 0.05],
        },
    }
    cam = setup_from_dict(data, tmp_path / "setup.toml").camera
    assert (cam.width, cam.height) == (640, 480)
    np.testing.assert_allclose(cam.matrix, result.camera.matrix, rtol=1e-12)
    np.testing.assert_allclose(cam.distortion, result.camera.distortion, rtol=1e-12, atol=1e-15)
