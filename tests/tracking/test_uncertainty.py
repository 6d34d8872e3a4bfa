"""The hand tip's reported uncertainty: the filter's spread scaled, and the mirror images in depth
weighted by each limb's doubt (:mod:`armtrack.tracking.uncertainty`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armtrack.errors import UserError
from armtrack.estimation.dynamics import N_STATE
from armtrack.estimation.filter import Gaussian
from armtrack.geometry.arm import (
    ArmChart,
    ArmShape,
    joint_positions,
    joint_positions_with_jacobian,
    pose_from_angles,
    pose_from_positions,
)
from armtrack.io.setup import paper_camera
from armtrack.tracking.acquire import mirror_poses
from armtrack.tracking.tracker import _best_found, _Track
from armtrack.tracking.uncertainty import (
    UncertaintyOptions,
    _depths_and_gradients,
    _mirror_hands,
    branch_depths,
    report,
    search_doubt,
)

SHAPE = ArmShape()
CAMERA = paper_camera()


def _joints(elbow_offset: list[float], hand_offset: list[float]):
    """A pose with both limbs well away from their branch points."""
    elbow = SHAPE.shoulder_world + SHAPE.upper_arm_length * np.array(elbow_offset) / np.linalg.norm(
        elbow_offset
    )
    hand = elbow + SHAPE.hand_reach * np.array(hand_offset) / np.linalg.norm(hand_offset)
    return joint_positions(SHAPE, pose_from_positions(SHAPE, elbow, hand))


JOINTS = _joints([0.5, -0.3, -1.0], [0.8, 0.6, 0.2])


def _mirror(joints, upper: bool, fore: bool):
    """The mirror image of ``joints`` with the limbs named tilted the other way in depth."""
    signs = np.sign(branch_depths(CAMERA, joints))
    pose = pose_from_positions(SHAPE, joints.elbow, joints.hand)
    for m in mirror_poses(CAMERA, SHAPE, pose):
        mj = joint_positions(SHAPE, m)
        flipped = np.sign(branch_depths(CAMERA, mj)) != signs
        if tuple(flipped) == (upper, fore):
            return mj
    raise AssertionError("no such mirror image")


def _at(angles: np.ndarray):
    """Joints and their Jacobian at chart ``angles`` around ``JOINTS``."""
    chart = ArmChart.at(pose_from_positions(SHAPE, JOINTS.elbow, JOINTS.hand))
    return chart, *joint_positions_with_jacobian(SHAPE, chart, angles)


def test_the_branch_depths_gradients_match_finite_differences() -> None:
    angles = np.array([0.05, -0.02, 0.03, 0.04])
    chart, joints, d_joints = _at(angles)
    args = (CAMERA.position, joints.shoulder, joints.elbow, joints.hand)
    depths, grad = _depths_and_gradients(*args, d_joints)
    np.testing.assert_allclose(depths, branch_depths(CAMERA, joints), atol=1e-12)
    eps = 1e-6
    numeric = np.zeros((2, 4))
    for k in range(4):
        step = np.zeros(4)
        step[k] = eps
        plus = branch_depths(CAMERA, joint_positions(SHAPE, pose_from_angles(chart, angles + step)[0]))
        minus = branch_depths(CAMERA, joint_positions(SHAPE, pose_from_angles(chart, angles - step)[0]))
        numeric[:, k] = (np.array(plus) - np.array(minus)) / (2 * eps)
    np.testing.assert_allclose(grad, numeric, atol=1e-7)
    assert np.all(np.abs(grad[0, 2:]) < 1e-12)  # the upper arm's depth is the elbow's alone


def test_the_doubt_is_the_largest_gaussian_tail_across_the_branch_point_so_far() -> None:
    _, joints, d_joints = _at(np.zeros(4))
    depths = np.array(branch_depths(CAMERA, joints))
    _, grads = _depths_and_gradients(CAMERA.position, joints.shoulder, joints.elbow, joints.hand, d_joints)
    opts = UncertaintyOptions(spread_scale=2.0, mirror_images=False)
    # an angle covariance that puts each limb's branch depth at one scaled std from its branch point
    for limb in range(2):
        g = grads[limb]
        angle_cov = np.outer(g, g) * (depths[limb] / (2.0 * (g @ g))) ** 2
        _, doubt = report(CAMERA, SHAPE, joints, d_joints, angle_cov, (0.0, 0.0), opts)
        assert doubt[limb] == pytest.approx(0.158655, abs=1e-5)  # Phi(-1)
        # kept where the frame says less, raised where it says more
        assert report(CAMERA, SHAPE, joints, d_joints, angle_cov, (0.3, 0.3), opts)[1][limb] == 0.3
        assert report(CAMERA, SHAPE, joints, d_joints, 4 * angle_cov, (0.0, 0.0), opts)[1][limb] > 0.3
    assert report(CAMERA, SHAPE, joints, d_joints, np.zeros((4, 4)), (0.1, 0.2), opts)[1] == (0.1, 0.2)
    with pytest.raises(UserError, match="spread_scale"):
        UncertaintyOptions(spread_scale=0.0)


def test_the_report_weighs_each_mirror_image_by_the_limbs_doubts() -> None:
    _, joints, d_joints = _at(np.zeros(4))
    angle_cov = np.zeros((4, 4))  # no doubt added by this frame: the doubts given are the ones used
    opts = UncertaintyOptions(spread_scale=2.0)
    hand_cov = d_joints[2] @ np.diag([1e-4, 2e-4, 3e-4, 4e-4]) @ d_joints[2].T
    scaled, _ = report(CAMERA, SHAPE, joints, d_joints, np.diag([1e-4, 2e-4, 3e-4, 4e-4]), (0.0, 0.0), opts)
    np.testing.assert_allclose(scaled, 4 * hand_cov, rtol=1e-12)
    h = joints.hand
    fore = _mirror(joints, False, True).hand - h
    upper = _mirror(joints, True, False).hand - h
    both = _mirror(joints, True, True).hand - h
    assert min(np.linalg.norm(fore), np.linalg.norm(upper), np.linalg.norm(both)) > 0.05
    got, _ = report(CAMERA, SHAPE, joints, d_joints, angle_cov, (0.0, 0.5), opts)
    np.testing.assert_allclose(got, 0.5 * np.outer(fore, fore), atol=1e-12)
    got, _ = report(CAMERA, SHAPE, joints, d_joints, angle_cov, (0.2, 0.1), opts)
    expected = (
        0.8 * 0.1 * np.outer(fore, fore)
        + 0.2 * 0.9 * np.outer(upper, upper)
        + 0.2 * 0.1 * np.outer(both, both)
    )
    np.testing.assert_allclose(got, expected, atol=1e-12)
    # a forearm in doubt makes the depth's spread that of its mirror image's place
    ray = (h - CAMERA.position) / np.linalg.norm(h - CAMERA.position)
    got, _ = report(CAMERA, SHAPE, joints, d_joints, angle_cov, (0.0, 0.5), opts)
    assert math.sqrt(ray @ got @ ray) == pytest.approx(abs(float(fore @ ray)) / math.sqrt(2), rel=1e-9)
    no_mirrors = UncertaintyOptions(spread_scale=2.0, mirror_images=False)
    got, _ = report(CAMERA, SHAPE, joints, d_joints, angle_cov, (0.5, 0.5), no_mirrors)
    np.testing.assert_allclose(got, np.zeros((3, 3)), atol=1e-15)


def test_a_search_doubts_the_limbs_a_tied_rival_has_the_other_way() -> None:
    assert search_doubt(CAMERA, JOINTS, []) == (0.0, 0.0)
    assert search_doubt(CAMERA, JOINTS, [JOINTS]) == (0.0, 0.0)
    assert search_doubt(CAMERA, JOINTS, [_mirror(JOINTS, False, True)]) == (0.0, 0.5)
    assert search_doubt(CAMERA, JOINTS, [_mirror(JOINTS, True, False)]) == (0.5, 0.0)
    assert search_doubt(CAMERA, JOINTS, [_mirror(JOINTS, True, True), JOINTS]) == (0.5, 0.5)


def test_the_mirror_hands_are_those_of_the_mirror_poses() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        joints = _joints(list(rng.normal(size=3)), list(rng.normal(size=3)))
        signs = np.sign(branch_depths(CAMERA, joints))
        pose = pose_from_positions(SHAPE, joints.elbow, joints.hand)
        expected = {}
        for m in mirror_poses(CAMERA, SHAPE, pose):
            mj = joint_positions(SHAPE, m)
            flipped = tuple(bool(f) for f in np.sign(branch_depths(CAMERA, mj)) != signs)
            if flipped != (False, False):
                expected[flipped] = mj.hand
        flags, hands = _mirror_hands(
            CAMERA.position, joints.shoulder, joints.elbow, joints.hand, SHAPE.hand_reach
        )
        assert sorted((bool(u), bool(f)) for u, f in flags) == sorted(expected)
        for (u, f), hand in zip(flags, hands, strict=True):
            np.testing.assert_allclose(hand, expected[(bool(u), bool(f))], atol=1e-9)


def test_a_search_that_cannot_tell_a_mirror_image_apart_starts_the_track_in_doubt() -> None:
    mirror = _mirror(JOINTS, False, True)

    def found(agree: float, joints) -> tuple:
        pose = pose_from_positions(SHAPE, joints.elbow, joints.hand)
        track = _Track(ArmChart.at(pose), Gaussian(np.zeros(N_STATE), np.eye(N_STATE)), 0.0)
        return (agree, joints, track, None)

    # within the tie margin (0.5 contour points): the hand farther in front is taken, in doubt
    ties = [found(20.0, JOINTS), found(20.3, mirror)]
    best = _best_found(ties, 10.0, 0.5, CAMERA)
    assert best is max(ties, key=lambda f: f[1].hand[0])
    assert best[2].doubt == (0.0, 0.5)
    # clearly better: no doubt
    clear = [found(20.0, JOINTS), found(25.0, mirror)]
    best = _best_found(clear, 10.0, 0.5, CAMERA)
    assert best is clear[1] and best[2].doubt == (0.0, 0.0)
    # told the branches to keep (a search while tracking), the tie on the estimate's side of the
    # forearm's branch point is taken, whichever hand is in front; a clearly better pose still wins
    for kept in (JOINTS, mirror):
        ties = [found(20.0, JOINTS), found(20.3, mirror)]
        best = _best_found(ties, 10.0, 0.5, CAMERA, keep=kept)
        assert best is not None and best[1] is kept
        assert best[2].doubt == (0.0, 0.5)
    clear = [found(20.0, JOINTS), found(25.0, mirror)]
    best = _best_found(clear, 10.0, 0.5, CAMERA, keep=JOINTS)
    assert best is clear[1]
