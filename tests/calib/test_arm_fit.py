"""The arm's calibration: the model's blurred silhouette, the body, the fit, the recentred setup."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from armtrack.calib.arm import SUSPECT_DEPTH_MOVE_M, depth_move, recentred
from armtrack.calib.arm_fit import (
    ArmFit,
    ArmFitOptions,
    PoseView,
    blurred_silhouette,
    body_mask,
    fit_arm,
    grouped_jacobian,
    limb_hulls,
)
from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.geometry.camera import Camera
from armtrack.geometry.setup import Setup, StartPose
from armtrack.synth.motion import CALIBRATION_POSES, solve_arm


def test_blurred_silhouette_is_a_blurred_fill() -> None:
    # a tilted bar 80 x 24 px, filled at 8 times the resolution, averaged down and blurred
    c, s = math.cos(0.3), math.sin(0.3)
    corners = np.array([[-40, -12], [40, -12], [40, 12], [-40, 12]], dtype=float) @ np.array(
        [[c, s], [-s, c]]
    )
    hull = corners + [64.3, 48.7]
    ss = 8
    fine = np.zeros((96 * ss, 128 * ss), np.uint8)
    cv2.fillPoly(fine, [np.round((hull + 0.5) * ss - 0.5).astype(np.int32)], 1)
    filled = cv2.resize(fine.astype(np.float32), (128, 96), interpolation=cv2.INTER_AREA)
    sigma = 2.0
    blurred = cv2.GaussianBlur(filled, (0, 0), sigma)
    v, u = np.mgrid[0:96, 0:128]
    model = blurred_silhouette(
        [hull], u.ravel().astype(float), v.ravel().astype(float), math.hypot(sigma, 0.29)
    )
    diff = np.abs(model.reshape(96, 128) - blurred)
    assert float(diff.mean()) < 0.005
    # but near the corners, where the blurred square corner is a quarter and the model's a half
    far = np.min(np.hypot(u[..., None] - hull[:, 0], v[..., None] - hull[:, 1]), axis=-1) > 3 * sigma
    assert float(diff[far].max()) < 0.02
    assert 0.2 < float(diff.max()) < 0.26
    # the union of two shapes is the nearer one's
    other = hull + [0.0, 30.0]
    both = blurred_silhouette([hull, other], np.array([64.3, 64.3]), np.array([48.7, 78.7]), 2.0)
    assert np.allclose(both, 1.0, atol=1e-6)


def test_body_mask_is_what_most_views_share() -> None:
    masks = [np.zeros((4, 4), np.uint8) for _ in range(4)]
    for k, m in enumerate(masks):
        m[0, 0] = 1  # in every view
        m[1, 1] = k < 3  # in three of four
        m[2, 2] = k < 2  # in half
    body = body_mask(masks, 0.75)
    assert body[0, 0] == 1 and body[1, 1] == 1 and body[2, 2] == 0 and body.sum() == 2


def _poses(arm: ArmShape) -> list[ArmPose]:
    poses = []
    for (fwd, side, up), swivel in CALIBRATION_POSES:
        wrist = np.array([[fwd, side * arm.side_sign, up]])
        upper, fore, _ = solve_arm(arm, wrist, np.array([math.radians(swivel)]), np.zeros(1))
        poses.append(ArmPose(upper[0], fore[0]))
    return poses


def _model_mask(camera: Camera, arm: ArmShape, pose: ArmPose) -> np.ndarray:
    """The model's own silhouette with a still 'torso' beside the shoulder, as a mask."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    inside = blurred_silhouette(limb_hulls(camera, arm, pose), u.ravel() * 1.0, v.ravel() * 1.0, 0.3) > 0.5
    mask = inside.reshape(camera.height, camera.width).astype(np.uint8)
    uv, _ = camera.project(arm.shoulder_world[None])
    x, y = int(uv[0, 0]), int(uv[0, 1])
    mask[y - 10 : y + 150, x : x + 90] = 1  # the torso, on the far side of the shoulder
    return mask


def _turned(pose: ArmPose, rng: np.random.Generator, deg: float) -> ArmPose:
    def turn(d: np.ndarray) -> np.ndarray:
        axis = rng.normal(size=3)
        axis -= (axis @ d) * d
        axis /= np.linalg.norm(axis)
        a = math.radians(deg)
        return d * math.cos(a) + np.cross(axis, d) * math.sin(a)

    return ArmPose(turn(pose.upper_dir), turn(pose.fore_dir))


def test_fit_finds_the_shoulder_from_model_silhouettes(camera: Camera) -> None:
    """On masks the model itself draws, the shoulder told 3.7 cm off (toward the camera, aside
    and low) is found within half a centimetre, from poses 3 degrees off."""
    truth = ArmShape()
    poses = _poses(truth)
    rng = np.random.default_rng(3)
    views = [PoseView(_model_mask(camera, truth, p), _turned(p, rng, 3.0)) for p in poses]
    told = replace(truth, shoulder=(0.02, -0.01, -0.03))
    fit = fit_arm(camera, told, views)
    assert np.linalg.norm(fit.arm.shoulder_world - truth.shoulder_world) < 0.005
    assert np.allclose(fit.shoulder_shift_m, fit.arm.shoulder_world - told.shoulder_world)
    assert float(fit.agreement_after.mean()) > float(fit.agreement_before.mean())
    assert float(fit.agreement_after.min()) > 0.97
    for p, q in zip(fit.poses, poses, strict=True):
        hand_fit = joint_positions(fit.arm, p).hand
        assert np.linalg.norm(hand_fit - joint_positions(truth, q).hand) < 0.01


def test_grouped_jacobian_is_the_dense_one() -> None:
    # two shared numbers, three views of four numbers each (three, five and two rows), then two
    # rows of a prior on the shared numbers: the grouped differences (12 evaluations) must give
    # what one column at a time does (36), zeros included
    rng = np.random.default_rng(3)
    n_global, per_view, rows = 2, 4, (3, 5, 2)
    mixes = [rng.normal(size=(r, n_global + per_view)) for r in rows]
    offsets = np.concatenate([[0], np.cumsum(rows)]).astype(np.int64)

    def residuals(x: np.ndarray) -> np.ndarray:
        parts = [
            np.sin(
                m @ np.concatenate([x[:n_global], x[n_global + per_view * k : n_global + per_view * (k + 1)]])
            )
            for k, m in enumerate(mixes)
        ]
        return np.concatenate([*parts, 2.0 * x[:n_global] ** 2])

    x = rng.normal(size=n_global + per_view * len(rows))
    step = 1e-4
    dense = np.stack(
        [(residuals(x + step * e) - residuals(x - step * e)) / (2 * step) for e in np.eye(len(x))], axis=1
    )
    grouped = grouped_jacobian(residuals, x, n_global, offsets, step=step, per_view=per_view)
    assert grouped.shape == dense.shape == (sum(rows) + n_global, len(x))
    np.testing.assert_allclose(grouped, dense, rtol=0, atol=1e-12)
    assert np.abs(dense[:3, n_global + per_view :]).max() == 0.0  # view 0 ignores the others' numbers
    assert np.abs(grouped[:3, n_global : n_global + per_view]).min() > 0.0  # but not its own


def test_fit_refuses_too_few_views(camera: Camera) -> None:
    arm = ArmShape()
    pose = _poses(arm)[0]
    view = PoseView(_model_mask(camera, arm, pose), pose)
    with pytest.raises(ValueError, match="at least 3"):
        fit_arm(camera, arm, [view, view])
    small = PoseView(np.zeros((10, 10), np.uint8), pose)
    with pytest.raises(ValueError, match="10x10"):
        fit_arm(camera, arm, [small] * 3, ArmFitOptions())


def test_recentred_moves_the_frame_not_the_image(camera: Camera) -> None:
    arm = ArmShape(shoulder=(0.01, -0.02, -0.03))
    setup = Setup(camera, arm, StartPose(40, (0.06, -0.08, -0.31), (0.3, -0.02, -0.4)))
    found = np.array([0.015, -0.018, -0.025])
    moved = recentred(setup, found, replace(arm, upper_arm_length=0.31))
    assert moved.arm.shoulder == (0.0, 0.0, 0.0) and moved.arm.upper_arm_length == 0.31
    assert np.allclose(moved.camera.position, camera.position - found)
    assert moved.start is not None and setup.start is not None
    # the start pose's points, and the found shoulder, image where they did
    for before, after in (
        (np.array(setup.start.elbow), np.array(moved.start.elbow)),
        (np.array(setup.start.hand), np.array(moved.start.hand)),
        (found, np.zeros(3)),
    ):
        uv0, _ = camera.project(before[None])
        uv1, _ = moved.camera.project(after[None])
        assert np.allclose(uv0, uv1, atol=1e-9)


def test_rounds_add_up_and_carry_over(camera: Camera, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two rounds, each finding the shoulder a little away from where the last left it: the
    shoulder found is their sum in the given frame, the written setup's origin lies there, and
    ``applied`` carries the same move over to another setup of the scene."""
    import armtrack.calib.arm as calib_arm

    moves = iter([np.array([0.01, -0.02, 0.03]), np.array([0.002, 0.001, -0.004])])
    pose = _poses(ArmShape())[0]

    def fake_views(frames, setup, options):  # type: ignore[no-untyped-def]
        return [PoseView(np.zeros((2, 2), np.uint8), pose)] * 3, [5, 6, 7], 1.0

    def fake_fit(camera, arm, views, options):  # type: ignore[no-untyped-def]
        moved = replace(arm, shoulder=tuple(arm.shoulder_world + next(moves)))
        ones = np.ones(3)
        return ArmFit(moved, [pose] * 3, np.zeros(3), np.zeros(3), np.zeros(2), np.ones(2), ones, ones, 0.0)

    monkeypatch.setattr(calib_arm, "held_views", fake_views)
    monkeypatch.setattr(calib_arm, "fit_arm", fake_fit)
    told = Setup(
        camera, ArmShape(shoulder=(0.0, 0.0, -0.03)), StartPose(40, (0.05, -0.1, -0.3), (0.3, 0.0, -0.4))
    )
    cal = calib_arm.calibrate_arm(lambda: iter(()), told, calib_arm.ArmCalibrationOptions(rounds=2))
    found = np.array([0.012, -0.019, -0.004])  # the told shoulder, then both moves
    assert np.allclose(cal.shoulder_world, found)
    assert np.allclose(cal.setup.camera.position, camera.position - found)
    assert cal.setup.arm.shoulder == (0.0, 0.0, 0.0) and len(cal.agreement) == 2
    other = replace(told, start=StartPose(90, (0.0, -0.1, -0.3), (0.2, -0.1, -0.5)))
    carried = cal.applied(other)
    assert np.allclose(carried.camera.position, cal.setup.camera.position)
    assert carried.start is not None and np.allclose(carried.start.hand, np.array([0.2, -0.1, -0.5]) - found)


def test_depth_move_is_along_the_line_of_sight(camera: Camera) -> None:
    setup = Setup(camera, ArmShape(), StartPose(40))
    ray = -camera.position / np.linalg.norm(camera.position)  # from the camera to the shoulder
    side = np.cross(ray, [0.0, 0.0, 1.0])
    assert depth_move(setup, 0.064 * ray) == pytest.approx(0.064)
    assert depth_move(setup, -0.02 * ray + 0.05 * side) == pytest.approx(-0.02)
    assert SUSPECT_DEPTH_MOVE_M == pytest.approx(0.05)
