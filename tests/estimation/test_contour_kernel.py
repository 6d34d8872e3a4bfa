"""The compiled contour against the NumPy building blocks it repeats, and against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.estimation import contour_kernel
from armtrack.estimation.measurements import MeasurementOptions, contour_geometry
from armtrack.geometry import camera as camera_module
from armtrack.geometry.arm import ArmChart, ArmPose, ArmShape, joint_positions_with_jacobian
from armtrack.geometry.camera import Camera
from armtrack.geometry.outline import (
    cone_silhouette,
    contact_point_jacobian,
    ruling_points,
    silhouette_jacobian,
)
from armtrack.io.setup import paper_camera


def _distorted_camera() -> Camera:
    cam = paper_camera()
    return Camera(
        cam.width,
        cam.height,
        cam.fx,
        cam.fy,
        cam.cx,
        cam.cy,
        distortion=np.array([-0.25, 0.08, 0.001, -0.002, -0.01]),
        world2cam=cam.world2cam,
        position=cam.position,
    )


def _reference_edges(
    camera: Camera, shape: ArmShape, chart: ArmChart, angles: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """Edge points (4K, 2) and their Jacobian (4K, 2, 4) from the NumPy functions."""
    joints, d_joints = joint_positions_with_jacobian(shape, chart, angles)
    opts = MeasurementOptions(points_per_edge=k)
    uv_rows, d_rows = [], []
    fixed = np.zeros((3, 4))
    for start, end, diam, d_start, d_end, span in (
        (joints.shoulder, joints.elbow, shape.upper_arm_diameter, fixed, d_joints[0], opts.upper_span),
        (joints.elbow, joints.wrist, shape.forearm_diameter, d_joints[0], d_joints[1], opts.fore_span),
    ):
        r0, r1 = diam[0] / 2.0, diam[1] / 2.0
        t = np.linspace(span[0], span[1], k)
        sil = cone_silhouette(camera.position, start, end, r0, r1)
        assert sil.ok
        pts = ruling_points(start, end, r0, r1, sil.w, t).reshape(-1, 3)
        d_w = silhouette_jacobian(sil, d_start, d_end)
        radius = r0 + t * (r1 - r0)
        d_pts = np.concatenate([contact_point_jacobian(t, radius, d_w[s], d_start, d_end) for s in (0, 1)])
        uv, d_uv_d_world, _ = camera.project_with_jacobian(pts)
        uv_rows.append(uv)
        d_rows.append(np.einsum("nij,njp->nip", d_uv_d_world, d_pts))
    return np.concatenate(uv_rows), np.concatenate(d_rows)


@pytest.mark.parametrize("seed", range(5))
def test_kernel_matches_the_numpy_building_blocks(seed: int) -> None:
    rng = np.random.default_rng(seed)
    camera = _distorted_camera()
    shape = ArmShape(shoulder=(0.0, -0.2, 1.4))
    up = np.array([0.3, -0.5, -0.8]) + rng.normal(0.0, 0.2, 3)
    fo = np.array([0.8, -0.1, -0.2]) + rng.normal(0.0, 0.2, 3)
    chart = ArmChart.at(ArmPose(up / np.linalg.norm(up), fo / np.linalg.norm(fo)))
    angles = rng.normal(0.0, 0.1, 4)
    k = 6
    geom = contour_geometry(camera, shape, chart, angles, MeasurementOptions(points_per_edge=k))
    uv_ref, d_ref = _reference_edges(camera, shape, chart, angles, k)
    assert geom.valid[: 4 * k].all()
    np.testing.assert_allclose(geom.uv_px[: 4 * k], uv_ref, atol=1e-9)
    np.testing.assert_allclose(geom.d_uv_d_angles[: 4 * k], d_ref, atol=1e-7)
    # the hand tip: projected on the forearm's axis, with the hand's own Jacobian
    joints, d_joints = joint_positions_with_jacobian(shape, chart, angles)
    uv_tip, d_tip, _ = camera.project_with_jacobian(joints.hand[None])
    np.testing.assert_allclose(geom.uv_px[-1], uv_tip[0], atol=1e-9)
    np.testing.assert_allclose(geom.d_uv_d_angles[-1], d_tip[0] @ d_joints[2], atol=1e-7)


def test_kernel_jacobian_matches_finite_differences() -> None:
    camera = _distorted_camera()
    shape = ArmShape(shoulder=(0.0, -0.2, 1.4))
    up, fo = np.array([0.2, -0.6, -0.75]), np.array([0.9, -0.2, 0.1])
    chart = ArmChart.at(ArmPose(up / np.linalg.norm(up), fo / np.linalg.norm(fo)))
    opts = MeasurementOptions()
    angles = np.array([0.05, -0.03, 0.02, 0.04])
    geom = contour_geometry(camera, shape, chart, angles, opts)
    eps = 1e-6
    numeric = np.empty_like(geom.d_uv_d_angles)
    for p in range(4):
        step = np.zeros(4)
        step[p] = eps
        plus = contour_geometry(camera, shape, chart, angles + step, opts).uv_px
        minus = contour_geometry(camera, shape, chart, angles - step, opts).uv_px
        numeric[:, :, p] = (plus - minus) / (2 * eps)
    assert geom.valid.all()
    # pixels per radian are in the hundreds: 1e-4 px/rad is far below any error that matters
    np.testing.assert_allclose(geom.d_uv_d_angles, numeric, atol=1e-4)


def test_kernel_outward_normals_and_widths() -> None:
    camera = paper_camera()
    shape = ArmShape(shoulder=(0.0, -0.2, 1.4))
    chart = ArmChart.at(ArmPose(np.array([0.0, -1.0, 0.0]), np.array([0.0, -1.0, 0.0])))
    k = 4
    geom = contour_geometry(camera, shape, chart, np.zeros(4), MeasurementOptions(points_per_edge=k))
    for seg in range(2):
        a = slice(2 * k * seg, 2 * k * seg + k)
        b = slice(2 * k * seg + k, 2 * k * (seg + 1))
        # the two edges' normals point away from each other (the taper tilts them a little),
        # and the width is their distance across
        assert np.all((geom.normal_px[a] * geom.normal_px[b]).sum(axis=1) < -0.9)
        across = ((geom.uv_px[a] - geom.uv_px[b]) * geom.normal_px[a]).sum(axis=1)
        assert np.all(across > 0)
        np.testing.assert_allclose(geom.width_px[a], across, atol=1e-9)
    # the hand tip's normal points from the wrist to the tip
    along = geom.uv_px[-1] - geom.wrist_uv_px
    np.testing.assert_allclose(geom.normal_px[-1], along / np.linalg.norm(along), atol=1e-12)


def test_rows_behind_the_camera_are_invalid() -> None:
    """A camera between the shoulder and the hand: the upper arm lies behind it (its rows are not
    valid and carry NaN), the hand tip in front of it is valid, and every valid row is finite."""
    # camera axes in world terms: x_cam = -y, y_cam = -z, z_cam = +x (it looks along +x)
    world2cam = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    camera = Camera(
        640, 480, 500.0, 500.0, 320.0, 240.0, world2cam=world2cam, position=np.array([0.35, 0.3, 0.0])
    )
    shape = ArmShape(shoulder=(0.0, 0.0, 0.0))
    forward = np.array([1.0, 0.0, 0.0])
    k = 6
    geom = contour_geometry(
        camera, shape, ArmChart.at(ArmPose(forward, forward)), np.zeros(4), MeasurementOptions()
    )
    assert not geom.valid[: 2 * k].any()
    assert np.isnan(geom.uv_px[: 2 * k]).all()
    assert geom.valid[-1]
    assert geom.valid[2 * k : 4 * k].any()  # the forearm's far end is in front
    v = geom.valid
    assert np.isfinite(geom.uv_px[v]).all() and np.isfinite(geom.d_uv_d_angles[v]).all()
    np.testing.assert_allclose(np.linalg.norm(geom.normal_px[v], axis=1), 1.0, atol=1e-12)
    # the kernel's depth limit is the camera module's
    assert contour_kernel._MIN_DEPTH_M == camera_module.MIN_DEPTH_M


def _inside_limb(pts: np.ndarray, start: np.ndarray, end: np.ndarray, r0: float, r1: float) -> np.ndarray:
    """Whether points (M, 3) lie inside the truncated cone from ``start`` (radius r0) to ``end``."""
    axis = end - start
    s = (pts - start) @ axis / (axis @ axis)
    radial = np.linalg.norm(pts - start - s[:, None] * axis, axis=1)
    return (s > 0) & (s < 1) & (radial < r0 + s * (r1 - r0))


def _hidden_by_ray_marching(
    camera: Camera, shape: ArmShape, chart: ArmChart, angles: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per limb edge point (4K,): does the camera's ray to its contact point pass through the
    other limb (the hand a cylinder as wide as the wrist) before reaching it, and is the point
    inside the other limb (the cones run into each other by the elbow)? Marched in 4000 steps,
    from the arm's geometry alone."""
    joints, _ = joint_positions_with_jacobian(shape, chart, angles)
    opts = MeasurementOptions(points_per_edge=k)
    (u0, u1), (f0, f1) = (np.asarray(d) / 2.0 for d in (shape.upper_arm_diameter, shape.forearm_diameter))
    solids = [
        [(joints.shoulder, joints.elbow, u0, u1)],
        [(joints.elbow, joints.wrist, f0, f1), (joints.wrist, joints.hand, f1, f1)],
    ]
    steps = np.linspace(0.0, 0.999, 4000)[:, None]
    hidden, buried = [], []
    for seg, (start, end, diam, span) in enumerate(
        (
            (joints.shoulder, joints.elbow, shape.upper_arm_diameter, opts.upper_span),
            (joints.elbow, joints.wrist, shape.forearm_diameter, opts.fore_span),
        )
    ):
        r0, r1 = diam[0] / 2.0, diam[1] / 2.0
        sil = cone_silhouette(camera.position, start, end, r0, r1)
        pts = ruling_points(start, end, r0, r1, sil.w, np.linspace(span[0], span[1], k)).reshape(-1, 3)
        for p in pts:
            ray = camera.position + steps * (p - camera.position)
            hidden.append(any(_inside_limb(ray, *solid).any() for solid in solids[1 - seg]))
            buried.append(any(_inside_limb(p[None], *solid)[0] for solid in solids[1 - seg]))
    return np.array(hidden), np.array(buried)


def test_covered_points_are_those_the_other_limb_hides() -> None:
    """Over random poses, the edge points the kernel marks covered (the other limb's band in
    the image, nearer the camera) are those whose ray passes through the other limb; a forearm
    folded up in front of the upper arm hides the upper arm's outer edge and nothing of itself.
    Points inside the other limb (where the cones run into each other by the elbow) are left out."""
    camera = paper_camera()
    shape = ArmShape()
    k = 6
    rng = np.random.default_rng(3)
    agree = total = hidden_count = 0
    while total < 2000:
        up = rng.normal(size=3) + np.array([0.5, 0.0, -1.0])
        fo = rng.normal(size=3)
        pose = ArmPose(up / np.linalg.norm(up), fo / np.linalg.norm(fo))
        if not pose.flexion_within(np.radians(160.0)):
            continue
        chart = ArmChart.at(pose)
        geom = contour_geometry(
            camera, shape, chart, np.zeros(4), MeasurementOptions(points_per_edge=k, hidden_points=True)
        )
        hidden, buried = _hidden_by_ray_marching(camera, shape, chart, np.zeros(4), k)
        judged = geom.valid[: 4 * k] & ~buried
        agree += int((geom.covered[: 4 * k] == hidden)[judged].sum())
        total += int(judged.sum())
        hidden_count += int(hidden[judged].sum())
        assert not geom.covered[-1]
    assert hidden_count > 0.05 * total  # the poses fold the arm often enough to test something
    assert agree > 0.99 * total
    # the upper arm hanging a little forward, the forearm folded up toward the face
    up, fo = np.array([0.25, 0.0, -1.0]), np.array([0.45, 0.15, 1.0])
    chart = ArmChart.at(ArmPose(up / np.linalg.norm(up), fo / np.linalg.norm(fo)))
    geom = contour_geometry(
        camera, shape, chart, np.zeros(4), MeasurementOptions(points_per_edge=k, hidden_points=True)
    )
    reference, _ = _hidden_by_ray_marching(camera, shape, chart, np.zeros(4), k)
    assert geom.covered[: 2 * k].sum() >= 3 and not geom.covered[2 * k :].any()
    # (by the elbow, where the two cones run into each other, the forearm's first point is
    # inside the upper arm's cone: no edge of either is seen there, and the kernel does not say)
    np.testing.assert_array_equal(geom.covered[: 2 * k], reference[: 2 * k])
