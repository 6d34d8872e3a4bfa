"""Arm geometry: sphere charts, joint positions and their Jacobians, conditioning, start pose."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.geometry.arm import (
    ArmChart,
    ArmPose,
    ArmShape,
    SphereChart,
    angles_from_pose,
    chart_from_direction,
    direction_from_chart,
    joint_angles,
    joint_positions,
    joint_positions_with_jacobian,
    pose_from_angles,
    pose_from_positions,
    recentre,
    tangent_basis,
)

#: The arm of FORMATS.md's example setup, and its [start] pose.
SHAPE = ArmShape()
START_ELBOW = np.array([0.05, -0.10, -0.28])
START_HAND = np.array([0.28, -0.05, -0.40])


def _unit_rows(v: np.ndarray) -> np.ndarray:
    out: np.ndarray = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return out


def _fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) nearly uniform unit vectors, the poles +z and -z among the closest ones."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    rho = np.sqrt(1.0 - z * z)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


#: Straight up, down, forward (toward the camera), back, out to the right side, across the body.
SPECIAL_DIRECTIONS = np.array(
    [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, -1, 0], [0, 1, 0], [1, 1, 1], [1, 0, -1]], dtype=float
)
SPECIAL_DIRECTIONS = _unit_rows(SPECIAL_DIRECTIONS)


def _random_charts(rng: np.random.Generator, n: int) -> list[SphereChart]:
    dirs = _unit_rows(rng.normal(size=(n, 3)))
    return [SphereChart.at(d) for d in np.vstack([dirs, SPECIAL_DIRECTIONS])]


# ---------------------------------------------------------------------------------- charts
def test_tangent_basis_is_right_handed_orthonormal_everywhere() -> None:
    dirs = np.vstack([_fibonacci_sphere(500), SPECIAL_DIRECTIONS, _unit_rows(np.array([[0.0, 0.436, 0.9]]))])
    worst = 0.0
    for d in dirs:
        e1, e2 = tangent_basis(d)
        frame = np.stack([e1, e2, d])
        worst = max(worst, float(np.abs(frame @ frame.T - np.eye(3)).max()))
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-12)
    assert worst < 1e-14


def _fd_direction_jacobian(chart: SphereChart, ab: np.ndarray, step: float = 1e-6) -> np.ndarray:
    fd = np.empty((3, 2))
    for k in range(2):
        delta = np.zeros(2)
        delta[k] = step
        plus, _ = direction_from_chart(chart, ab + delta)
        minus, _ = direction_from_chart(chart, ab - delta)
        fd[:, k] = (plus - minus) / (2.0 * step)
    return fd


def test_direction_from_chart_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(11)
    worst = 0.0
    for chart in _random_charts(rng, 40):
        radius = rng.uniform(0.0, 1.0, size=6)
        angle = rng.uniform(0.0, 2.0 * np.pi, size=6)
        ab_list = [np.zeros(2), np.array([1e-9, -2e-9]), np.array([3e-7, 1e-7])]
        ab_list += list(np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]))
        ab_list.append(np.array([0.6, -0.8]))  # |ab| = 1 rad exactly
        for ab in ab_list:
            direction, jac = direction_from_chart(chart, ab)
            assert np.linalg.norm(direction) == pytest.approx(1.0, abs=1e-14)
            # the exponential map: the geodesic distance from the centre is |ab|
            dist = np.arctan2(np.linalg.norm(np.cross(chart.centre, direction)), chart.centre @ direction)
            assert dist == pytest.approx(np.hypot(*ab), abs=1e-12)
            fd = _fd_direction_jacobian(chart, ab)
            worst = max(worst, float(np.abs(jac - fd).max() / np.abs(fd).max()))
    assert worst < 1e-6


def test_direction_jacobian_at_centre_is_the_tangent_basis() -> None:
    chart = SphereChart.at(np.array([0.3, -0.4, 0.5]))
    _, jac = direction_from_chart(chart, np.zeros(2))
    np.testing.assert_allclose(jac, chart.basis, atol=1e-15)
    # orthonormal columns: condition number 1 at the centre
    assert np.linalg.cond(jac) == pytest.approx(1.0, abs=1e-12)


def test_chart_from_direction_inverts_direction_from_chart() -> None:
    rng = np.random.default_rng(12)
    worst = 0.0
    for chart in _random_charts(rng, 40):
        radius = np.concatenate([[0.0, 1e-12, 1e-9, 1e-8, 1e-6, 1e-3], rng.uniform(0.0, 3.0, size=10)])
        angle = rng.uniform(0.0, 2.0 * np.pi, size=radius.size)
        for ab in np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]):
            back = chart_from_direction(chart, direction_from_chart(chart, ab)[0])
            worst = max(worst, float(np.abs(back - ab).max()))
    assert worst < 1e-10
    # the antipode of the centre is at distance pi in some direction
    chart = SphereChart.at(np.array([0.0, 0.0, 1.0]))
    ab = chart_from_direction(chart, np.array([0.0, 0.0, -1.0]))
    assert np.hypot(*ab) == pytest.approx(np.pi, abs=1e-12)


def test_recentre_keeps_direction_and_transports_basis() -> None:
    rng = np.random.default_rng(13)
    for chart in _random_charts(rng, 30):
        ab = rng.uniform(-1.0, 1.0, size=2)
        target, _ = direction_from_chart(chart, ab)
        new = recentre(chart, target)
        np.testing.assert_allclose(new.centre, target, atol=1e-15)
        frame = np.stack([new.e1, new.e2, new.centre])
        np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-13)
        # parallel transport along the geodesic keeps the geodesic's heading: the heading at the
        # old centre, (a, b)/|ab| in the old basis, is the heading at the target in the new basis
        r = np.hypot(*ab)
        u = (chart.e1 * ab[0] + chart.e2 * ab[1]) / r
        heading_at_target = -np.sin(r) * chart.centre + np.cos(r) * u
        np.testing.assert_allclose(new.basis.T @ heading_at_target, ab / r, atol=1e-12)
        # the target is the new chart's origin
        np.testing.assert_allclose(chart_from_direction(new, target), [0.0, 0.0], atol=1e-15)
    # no move keeps the basis; a move to the antipode still gives a valid chart
    chart = SphereChart.at(np.array([0.0, 1.0, 0.0]))
    same = recentre(chart, chart.centre)
    np.testing.assert_array_equal(same.e1, chart.e1)
    flipped = recentre(chart, -chart.centre)
    np.testing.assert_allclose(flipped.centre, -chart.centre)
    frame = np.stack([flipped.e1, flipped.e2, flipped.centre])
    assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-12)


def test_angles_round_trip_through_pose() -> None:
    rng = np.random.default_rng(14)
    chart = ArmChart.at(ArmPose(np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])))
    for _ in range(20):
        angles = rng.uniform(-1.0, 1.0, size=4)
        pose, _, _ = pose_from_angles(chart, angles)
        np.testing.assert_allclose(angles_from_pose(chart, pose), angles, atol=1e-12)


# ---------------------------------------------------------------------------------- joints
def test_joint_positions_keep_limb_lengths() -> None:
    rng = np.random.default_rng(15)
    shape = ArmShape(side="left", shoulder=(0.1, 0.2, -0.05), upper_arm_length=0.33, forearm_length=0.27)
    for _ in range(50):
        pose = ArmPose(*_unit_rows(rng.normal(size=(2, 3))))
        j = joint_positions(shape, pose)
        np.testing.assert_allclose(j.shoulder, [0.1, 0.2, -0.05])
        assert np.linalg.norm(j.elbow - j.shoulder) == pytest.approx(0.33, abs=1e-14)
        assert np.linalg.norm(j.wrist - j.elbow) == pytest.approx(0.27, abs=1e-14)
        assert np.linalg.norm(j.hand - j.wrist) == pytest.approx(0.18, abs=1e-14)
        # the hand tip is on the forearm axis, beyond the wrist
        np.testing.assert_allclose(j.hand - j.elbow, shape.hand_reach * pose.fore_dir, atol=1e-15)


def test_joint_positions_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(16)
    shape = ArmShape(shoulder=(0.02, -0.01, 0.03))
    worst = 0.0
    for _ in range(30):
        pose = ArmPose(*_unit_rows(rng.normal(size=(2, 3))))
        chart = ArmChart.at(pose)
        angles = rng.uniform(-0.8, 0.8, size=4)
        joints, jac = joint_positions_with_jacobian(shape, chart, angles)
        assert jac.shape == (3, 3, 4)
        ref = joint_positions(shape, pose_from_angles(chart, angles)[0])
        np.testing.assert_allclose(joints.hand, ref.hand, atol=1e-15)
        step = 1e-6
        fd = np.empty((3, 3, 4))
        for k in range(4):
            delta = np.zeros(4)
            delta[k] = step
            plus, _ = joint_positions_with_jacobian(shape, chart, angles + delta)
            minus, _ = joint_positions_with_jacobian(shape, chart, angles - delta)
            for i, name in enumerate(("elbow", "wrist", "hand")):
                fd[i, :, k] = (getattr(plus, name) - getattr(minus, name)) / (2.0 * step)
        worst = max(worst, float(np.abs(jac - fd).max() / np.abs(fd).max()))
        # the elbow does not move with the forearm angles
        assert np.abs(jac[0, :, 2:]).max() == 0.0
    assert worst < 1e-6


# ---------------------------------------------------------------------------------- conditioning
def _elbow_hand_jacobian_chart(shape: ArmShape, upper: np.ndarray, fore: np.ndarray) -> np.ndarray:
    """(6, 4) Jacobian of (elbow, hand) w.r.t. the chart angles, chart centred at the pose."""
    _, jac = joint_positions_with_jacobian(shape, ArmChart.at(ArmPose(upper, fore)), np.zeros(4))
    return np.concatenate([jac[0], jac[2]], axis=0)


def _elbow_hand_jacobian_az_el(shape: ArmShape, upper: np.ndarray, fore: np.ndarray) -> np.ndarray:
    """The same Jacobian for global azimuth/elevation angles (poles at straight up and down)."""

    def d_dir(d: np.ndarray) -> np.ndarray:
        az, el = np.arctan2(d[1], d[0]), np.arcsin(np.clip(d[2], -1.0, 1.0))
        return np.array(
            [
                [-np.cos(el) * np.sin(az), -np.sin(el) * np.cos(az)],
                [np.cos(el) * np.cos(az), -np.sin(el) * np.sin(az)],
                [0.0, np.cos(el)],
            ]
        )

    j_up, j_fo = d_dir(upper), d_dir(fore)
    jac = np.zeros((6, 4))
    jac[0:3, 0:2] = shape.upper_arm_length * j_up
    jac[3:6, 0:2] = shape.upper_arm_length * j_up
    jac[3:6, 2:4] = shape.hand_reach * j_fo
    return jac


def _condition_bound(shape: ArmShape) -> float:
    """Largest possible condition number of the (6, 4) Jacobian at the chart centre.

    With orthonormal tangent bases B_u, B_f the Jacobian is [[L1 B_u, 0], [L1 B_u, R B_f]]
    (L1 upper arm, R elbow to hand tip). J^T J splits into 2x2 blocks
    [[2 L1^2, c L1 R], [c L1 R, R^2]] with c the cosines of the principal angles between the
    two tangent planes; the extreme eigenvalues are reached at c = 1 (parallel segments).
    """
    l1, reach = shape.upper_arm_length, shape.hand_reach
    eig = np.linalg.eigvalsh(np.array([[2.0 * l1 * l1, l1 * reach], [l1 * reach, reach * reach]]))
    return float(np.sqrt(eig[-1] / eig[0]))


def _workspace_pairs() -> tuple[np.ndarray, np.ndarray]:
    sphere = np.vstack([_fibonacci_sphere(60), SPECIAL_DIRECTIONS])
    upper = np.repeat(sphere, len(sphere), axis=0)
    fore = np.tile(sphere, (len(sphere), 1))
    return upper, fore


def test_chart_jacobian_is_well_conditioned_over_the_workspace() -> None:
    upper, fore = _workspace_pairs()
    bound = _condition_bound(SHAPE)
    # about max(L)/min(L): 2.42 for the FORMATS arm (0.30 m upper arm, 0.44 m elbow to hand tip)
    assert bound == pytest.approx(2.4165, abs=1e-4)
    conds = np.array(
        [np.linalg.cond(_elbow_hand_jacobian_chart(SHAPE, u, f)) for u, f in zip(upper, fore, strict=True)]
    )
    assert np.isfinite(conds).all()
    assert conds.max() <= bound * (1.0 + 1e-9)
    # in fact the same everywhere: two tangent planes of the sphere always share a line, so
    # one principal cosine is 1 and the extreme singular values never change with the pose
    assert conds.min() >= bound * (1.0 - 1e-9)
    # the bound is tight: a straight arm (pointing anywhere, even straight up) reaches it
    up = np.array([0.0, 0.0, 1.0])
    assert np.linalg.cond(_elbow_hand_jacobian_chart(SHAPE, up, up)) == pytest.approx(bound, rel=1e-9)
    # and it stays below 10 for any sensible limb lengths
    for l1, l2 in [(0.25, 0.20), (0.35, 0.30), (0.30, 0.50)]:
        assert _condition_bound(ArmShape(upper_arm_length=l1, forearm_length=l2)) < 10.0


def test_chart_jacobian_stays_conditioned_away_from_the_centre() -> None:
    """Between re-centrings the angles drift from zero; the exponential map costs 1/sinc(|ab|)."""
    rng = np.random.default_rng(17)
    upper, fore = _workspace_pairs()
    pick = rng.choice(len(upper), size=400, replace=False)
    max_r = 0.5
    bound = _condition_bound(SHAPE) / (np.sin(max_r) / max_r)
    worst = 0.0
    for u, f in zip(upper[pick], fore[pick], strict=True):
        radius = rng.uniform(0.0, max_r, size=2)
        phase = rng.uniform(0.0, 2.0 * np.pi, size=2)
        angles = np.array(
            [radius[0] * np.cos(phase[0]), radius[0] * np.sin(phase[0]), radius[1] * np.cos(phase[1])]
            + [radius[1] * np.sin(phase[1])]
        )
        _, jac = joint_positions_with_jacobian(SHAPE, ArmChart.at(ArmPose(u, f)), angles)
        worst = max(worst, float(np.linalg.cond(np.concatenate([jac[0], jac[2]]))))
    assert worst <= bound


def test_naive_spherical_angles_are_singular_at_the_poles() -> None:
    """The same check on global azimuth/elevation angles finds the pole: the test has teeth."""
    upper, fore = _workspace_pairs()
    conds = np.array(
        [np.linalg.cond(_elbow_hand_jacobian_az_el(SHAPE, u, f)) for u, f in zip(upper, fore, strict=True)]
    )
    # the arm hanging straight down (elevation -90 degrees): azimuth moves nothing
    down = np.array([0.0, 0.0, -1.0])
    forward = np.array([1.0, 0.0, 0.0])
    assert np.linalg.cond(_elbow_hand_jacobian_az_el(SHAPE, down, forward)) > 1e12
    assert conds.max() > 1e12
    # and it degrades like 1/cos(elevation) on the way there, where the chart does not move
    bound = _condition_bound(SHAPE)
    for deg, worse_than in [(80.0, 3.0), (89.0, 30.0), (89.9, 300.0)]:
        el = np.radians(-deg)
        upper_dir = np.array([np.cos(el), 0.0, np.sin(el)])
        assert np.linalg.cond(_elbow_hand_jacobian_az_el(SHAPE, upper_dir, forward)) > worse_than * bound
        chart_cond = np.linalg.cond(_elbow_hand_jacobian_chart(SHAPE, upper_dir, forward))
        assert chart_cond == pytest.approx(bound, rel=1e-9)


# ---------------------------------------------------------------------------------- start pose
def test_pose_from_start_positions() -> None:
    pose = pose_from_positions(SHAPE, START_ELBOW, START_HAND)
    joints = joint_positions(SHAPE, pose)
    # the elbow is the given one scaled to the upper-arm length (0.3015 m -> 0.30 m)
    assert np.linalg.norm(START_ELBOW) == pytest.approx(0.30150, abs=1e-5)
    np.testing.assert_allclose(joints.elbow, START_ELBOW * 0.30 / np.linalg.norm(START_ELBOW), atol=1e-15)
    # the hand tip lies on the ray from the model's elbow through the given hand
    to_hand = START_HAND - joints.elbow
    cross = np.cross(joints.hand - joints.elbow, to_hand)
    assert np.linalg.norm(cross) < 1e-15
    assert (joints.hand - joints.elbow) @ to_hand > 0
    # that is the nearest the model's hand can get to the given one
    best = abs(np.linalg.norm(to_hand) - SHAPE.hand_reach)
    assert np.linalg.norm(joints.hand - START_HAND) == pytest.approx(best, abs=1e-15)


def test_pose_from_positions_recovers_a_consistent_pose() -> None:
    rng = np.random.default_rng(18)
    shape = ArmShape(shoulder=(0.1, -0.2, 0.05))
    for _ in range(20):
        pose = ArmPose(*_unit_rows(rng.normal(size=(2, 3))))
        j = joint_positions(shape, pose)
        back = pose_from_positions(shape, j.elbow, j.hand)
        np.testing.assert_allclose(back.upper_dir, pose.upper_dir, atol=1e-14)
        np.testing.assert_allclose(back.fore_dir, pose.fore_dir, atol=1e-14)
    with pytest.raises(ValueError):
        pose_from_positions(shape, shape.shoulder_world, START_HAND)


def test_joint_angles_of_known_poses() -> None:
    down, forward = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])
    a = joint_angles(ArmPose(down, forward))  # arm hanging, forearm toward the camera
    assert (a.upper_elevation, a.fore_azimuth, a.fore_elevation) == pytest.approx((-np.pi / 2, 0.0, 0.0))
    assert a.elbow_flexion == pytest.approx(np.pi / 2, abs=1e-15)
    a = joint_angles(ArmPose(forward, forward))  # straight arm toward the camera
    assert (a.upper_azimuth, a.upper_elevation, a.elbow_flexion) == pytest.approx((0.0, 0.0, 0.0))
    left = np.array([0.0, 1.0, 0.0])
    a = joint_angles(ArmPose(-left, left))  # upper arm out to the right, forearm folded back across
    assert a.upper_azimuth == pytest.approx(-np.pi / 2)
    assert a.fore_azimuth == pytest.approx(np.pi / 2)
    assert a.elbow_flexion == pytest.approx(np.pi)
    # azimuth 30 deg, elevation -45 deg; forearm azimuth 120 deg, elevation 20 deg
    az, el = np.radians(30.0), np.radians(-45.0)
    faz, fel = np.radians(120.0), np.radians(20.0)
    upper = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    fore = np.array([np.cos(fel) * np.cos(faz), np.cos(fel) * np.sin(faz), np.sin(fel)])
    a = joint_angles(ArmPose(upper, fore))
    assert (a.upper_azimuth, a.upper_elevation, a.fore_azimuth, a.fore_elevation) == pytest.approx(
        (az, el, faz, fel), abs=1e-12
    )
    assert a.elbow_flexion == pytest.approx(np.arccos(upper @ fore), abs=1e-12)
