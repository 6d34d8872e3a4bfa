"""Camera: projection against OpenCV, analytic Jacobian, back-projection, scaling, look-at."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from armtrack.geometry.camera import Camera, check_rotation, world2cam_from_look_at
from armtrack.io.setup import paper_camera

#: The distortion of FORMATS.md's example setup.
FORMATS_DISTORTION = (-0.12, 0.03, 0.0, 0.0, 0.0)

DISTORTIONS = {
    4: (-0.21, 0.07, 0.0012, -0.0008),
    5: (-0.12, 0.03, 0.0007, -0.0011, -0.004),
    8: (0.35, -0.12, 0.0009, 0.0013, 0.02, 0.41, -0.09, 0.03),
}


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _camera(distortion: tuple[float, ...], rng: np.random.Generator) -> Camera:
    return Camera(
        width=640,
        height=480,
        fx=502.3,
        fy=498.7,
        cx=322.5,
        cy=237.5,
        distortion=np.array(distortion),
        world2cam=_random_rotation(rng),
        position=rng.normal(scale=0.5, size=3),
    )


def _points_in_front(cam: Camera, n: int, rng: np.random.Generator, *, half_fov: float = 0.7) -> np.ndarray:
    """(n, 3) world points in front of ``cam`` with |x/z|, |y/z| < half_fov."""
    z = rng.uniform(0.3, 4.0, size=n)
    xy = rng.uniform(-half_fov, half_fov, size=(n, 2)) * z[:, None]
    pts_cam = np.column_stack([xy, z])
    pts_world: np.ndarray = pts_cam @ cam.world2cam + cam.position
    return pts_world


@pytest.mark.parametrize("n_coeffs", [4, 5, 8])
def test_project_agrees_with_opencv(n_coeffs: int) -> None:
    rng = np.random.default_rng(100 + n_coeffs)
    cam = _camera(DISTORTIONS[n_coeffs], rng)
    pts_world = _points_in_front(cam, 2000, rng)
    uv_px, in_front = cam.project(pts_world)
    rvec, _ = cv2.Rodrigues(cam.world2cam)
    tvec = -cam.world2cam @ cam.position
    uv_cv, _ = cv2.projectPoints(
        pts_world.reshape(-1, 1, 3), rvec, tvec, cam.matrix, np.array(DISTORTIONS[n_coeffs])
    )
    err = np.abs(uv_px - uv_cv.reshape(-1, 2)).max()
    assert in_front.all()
    assert uv_px.shape == (2000, 2)
    assert err < 1e-6
    # the distortion matters here: an undistorted projection is pixels away
    ideal = Camera(640, 480, cam.fx, cam.fy, cam.cx, cam.cy, world2cam=cam.world2cam, position=cam.position)
    assert np.abs(ideal.project(pts_world)[0] - uv_px).max() > 5.0


@pytest.mark.parametrize("n_coeffs", [0, 4, 5, 8])
def test_jacobian_matches_central_differences(n_coeffs: int) -> None:
    rng = np.random.default_rng(200 + n_coeffs)
    cam = _camera(DISTORTIONS.get(n_coeffs, ()), rng)
    pts_world = _points_in_front(cam, 200, rng)
    uv_px, jac, in_front = cam.project_with_jacobian(pts_world)
    assert jac.shape == (200, 2, 3)
    assert in_front.all()
    step = 1e-6
    fd = np.empty_like(jac)
    for k in range(3):
        delta = np.zeros(3)
        delta[k] = step
        plus, _ = cam.project(pts_world + delta)
        minus, _ = cam.project(pts_world - delta)
        fd[:, :, k] = (plus - minus) / (2.0 * step)
    rel = np.abs(jac - fd).max(axis=(1, 2)) / np.abs(fd).max(axis=(1, 2))
    assert rel.max() < 1e-6
    # the same pixels as project()
    np.testing.assert_array_equal(uv_px, cam.project(pts_world)[0])


def test_points_behind_camera_are_nan_and_flagged() -> None:
    rng = np.random.default_rng(3)
    cam = _camera(DISTORTIONS[5], rng)
    pts_front = _points_in_front(cam, 50, rng)
    # mirror through the camera centre: the same rays, behind the camera
    pts_behind = 2.0 * cam.position - pts_front
    on_plane = cam.position + cam.world2cam[0] * 0.4  # on the camera's own x axis: depth 0
    pts = np.vstack([pts_front, pts_behind, on_plane])
    uv_px, jac, in_front = cam.project_with_jacobian(pts)
    assert in_front.tolist() == [True] * 50 + [False] * 51
    assert np.isfinite(uv_px[:50]).all()
    assert np.isnan(uv_px[50:]).all()
    assert np.isnan(jac[50:]).all()
    assert np.isfinite(jac[:50]).all()
    uv_only, flags = cam.project(pts)
    assert np.isnan(uv_only[50:]).all() and flags.sum() == 50


def _grid_px(cam: Camera, n: int) -> np.ndarray:
    """An n x n grid of pixels covering the whole image, corners included."""
    u = np.linspace(0.0, cam.width - 1.0, n)
    v = np.linspace(0.0, cam.height - 1.0, n)
    uu, vv = np.meshgrid(u, v)
    return np.column_stack([uu.ravel(), vv.ravel()])


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) angles in radians between rows of a and b (robust near zero)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    angle: np.ndarray = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))
    return angle


def test_rays_round_trip_across_whole_image() -> None:
    cam = paper_camera(distortion=FORMATS_DISTORTION)
    rng = np.random.default_rng(4)
    # pixels -> rays -> project gives the pixels back, corners included
    uv_px = _grid_px(cam, 41)
    corners = np.array([[0.0, 0.0], [cam.width - 1.0, 0.0], [0.0, cam.height - 1.0], [639.0, 479.0]])
    uv_px = np.vstack([uv_px, corners])
    rays = cam.rays_world(uv_px)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0, atol=1e-12)
    depth = rng.uniform(0.5, 3.0, size=len(rays))
    pts_world = cam.position + rays * depth[:, None]
    uv_back, in_front = cam.project(pts_world)
    assert in_front.all()
    px_err = np.linalg.norm(uv_back - uv_px, axis=1)
    assert px_err.max() < 1e-6
    # points -> pixels -> rays point at the points
    rays_back = cam.rays_world(cam.project(pts_world)[0])
    assert _angle_between(rays_back, pts_world - cam.position).max() < 1e-9
    # distortion is strong at the corners: an ideal back-projection would be far off there
    ideal = Camera(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, world2cam=cam.world2cam)
    corner_err = _angle_between(ideal.rays_world(corners), cam.rays_world(corners))
    assert corner_err.min() > 0.02


def test_rays_point_at_projected_points() -> None:
    cam = paper_camera(distortion=FORMATS_DISTORTION)
    rng = np.random.default_rng(5)
    # points whose pixels cover the image and beyond its corners a little
    pts_world = _points_in_front(cam, 3000, rng, half_fov=0.8)
    uv_px, in_front = cam.project(pts_world)
    assert in_front.all()
    assert uv_px[:, 0].min() < 0 and uv_px[:, 0].max() > cam.width - 1
    rays = cam.rays_world(uv_px)
    assert _angle_between(rays, pts_world - cam.position).max() < 1e-9


def test_in_image_across_the_image_and_just_outside() -> None:
    cam = paper_camera(distortion=FORMATS_DISTORTION)
    rng = np.random.default_rng(6)
    inside_px = np.vstack([_grid_px(cam, 21), [[-0.45, -0.45], [cam.width - 0.55, cam.height - 0.55]]])
    outside_px = np.array(
        [[-0.55, 100.0], [cam.width - 0.45, 100.0], [300.0, -0.55], [300.0, cam.height - 0.45]]
    )
    px = np.vstack([inside_px, outside_px])
    pts = cam.position + cam.rays_world(px) * rng.uniform(0.5, 3.0, size=(len(px), 1))
    behind = 2.0 * cam.position - pts[:5]
    seen = cam.in_image(np.vstack([pts, behind]))
    assert seen.tolist() == [True] * len(inside_px) + [False] * (len(outside_px) + 5)


def test_in_image_refuses_a_point_the_lens_model_folds_back_into_the_image() -> None:
    # a strong barrel lens: the distorted radius r (1 - 0.3 r^2) peaks at r = 1.05 and falls back
    # to 0 at r = 1.83, so a point 61 degrees off the axis images at the principal point
    cam = Camera(640, 480, 500.0, 500.0, 319.5, 239.5, distortion=np.array([-0.3, 0.0, 0.0, 0.0, 0.0]))
    far_off = np.array([[1.826, 0.0, 1.0]])
    near = np.array([[0.2, 0.1, 1.0], [-0.5, 0.35, 2.0]])
    uv, in_front = cam.project(np.vstack([far_off, near]))
    assert in_front.all() and abs(uv[0, 0] - 319.5) < 2.0 and abs(uv[0, 1] - 239.5) < 1e-9
    assert cam.in_image(np.vstack([far_off, near])).tolist() == [False, True, True]


def test_undistort_normalised_without_distortion_is_exact() -> None:
    cam = Camera(640, 480, 500.0, 510.0, 320.0, 240.0)
    uv_px = np.array([[320.0, 240.0], [820.0, 750.0]])
    np.testing.assert_allclose(cam.undistort_normalised(uv_px), [[0.0, 0.0], [1.0, 1.0]], atol=1e-15)


def test_scaled_camera_is_consistent() -> None:
    rng = np.random.default_rng(6)
    cam = _camera(DISTORTIONS[5], rng)
    half = cam.scaled(0.5)
    assert (half.width, half.height) == (320, 240)
    pts_world = _points_in_front(cam, 500, rng)
    uv_full, _ = cam.project(pts_world)
    uv_half, _ = half.project(pts_world)
    np.testing.assert_allclose(uv_half, (uv_full + 0.5) * 0.5 - 0.5, atol=1e-9)
    # pixel-centre convention: the full image's top-left corner (-0.5, -0.5) maps to (-0.5, -0.5)
    corner_ray = cam.rays_world(np.array([[-0.5, -0.5]]))
    np.testing.assert_allclose(half.project(cam.position + corner_ray)[0], [[-0.5, -0.5]], atol=1e-6)
    np.testing.assert_array_equal(half.distortion, cam.distortion)
    np.testing.assert_array_equal(half.world2cam, cam.world2cam)


@pytest.mark.parametrize(
    "position, target",
    [
        ((1.1258, 0.0, 0.65), (0.0, 0.0, 0.0)),
        ((2.0, 1.0, 0.3), (0.1, -0.2, 0.0)),
        ((-1.0, -2.0, -0.5), (0.3, 0.4, 0.2)),
        ((0.0, 3.0, 0.0), (0.0, 0.0, 0.0)),
    ],
)
def test_look_at_gives_rotation_aimed_at_target_with_world_up(position: tuple, target: tuple) -> None:
    rot = world2cam_from_look_at(np.array(position), np.array(target))
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)
    assert check_rotation(rot) is None
    forward = np.subtract(target, position)
    forward /= np.linalg.norm(forward)
    np.testing.assert_allclose(rot[2], forward, atol=1e-12)
    # image x (right) is horizontal; image y (down) has a negative world z: up is up in the image
    assert abs(rot[0, 2]) < 1e-12
    assert rot[1, 2] < 0
    # the target projects to the principal point, a point above it to a smaller row
    cam = Camera(640, 480, 500.0, 500.0, 319.5, 239.5, world2cam=rot, position=np.array(position))
    uv_px, _ = cam.project(np.array([target, np.add(target, (0.0, 0.0, 0.1))]))
    np.testing.assert_allclose(uv_px[0], [319.5, 239.5], atol=1e-9)
    assert uv_px[1, 1] < uv_px[0, 1] - 1.0
    assert abs(uv_px[1, 0] - uv_px[0, 0]) < 1e-9


def test_look_at_rejects_degenerate_cases() -> None:
    with pytest.raises(ValueError, match="differ"):
        world2cam_from_look_at(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="parallel"):
        world2cam_from_look_at(np.array([0.0, 0.0, 2.0]), np.zeros(3))


def test_paper_camera_reproduces_formats_example() -> None:
    cam = paper_camera()
    np.testing.assert_allclose(cam.position, [1.1258, 0.0, 0.65], atol=1e-4)
    np.testing.assert_allclose(
        cam.world2cam, [[0.0, 1.0, 0.0], [0.5, 0.0, -0.866], [-0.866, 0.0, -0.5]], atol=1e-3
    )
    assert cam.fx == pytest.approx(502.3, abs=0.05)
    assert cam.fy == cam.fx
    assert (cam.width, cam.height) == (640, 480)
    np.testing.assert_allclose(cam.distortion, [-0.12, 0.03, 0, 0, 0, 0, 0, 0])
    assert np.linalg.norm(cam.position) == pytest.approx(1.3, abs=1e-12)
    # the shoulder (origin) is at the principal point, 1.3 m down the optical axis
    uv_px, _ = cam.project(np.zeros((1, 3)))
    np.testing.assert_allclose(uv_px, [[cam.cx, cam.cy]], atol=1e-9)
    # 65 degrees horizontal field of view: the image edges of the undistorted model
    half = np.radians(32.5)
    assert (cam.width / 2.0) / cam.fx == pytest.approx(np.tan(half), rel=1e-12)


def test_check_rotation_reasons() -> None:
    rot = world2cam_from_look_at(np.array([1.0, 0.5, 0.3]), np.zeros(3))
    assert check_rotation(rot) is None
    assert "orthonormal" in str(check_rotation(1.1 * rot))
    assert "determinant" in str(check_rotation(-rot))
    assert "3x3" in str(check_rotation(np.eye(2)))
    bad = rot.copy()
    bad[0, 0] = np.nan
    assert check_rotation(bad) is not None


def test_camera_rejects_bad_distortion_length() -> None:
    with pytest.raises(ValueError, match="4, 5 or 8"):
        Camera(640, 480, 500.0, 500.0, 320.0, 240.0, distortion=np.zeros(3))
