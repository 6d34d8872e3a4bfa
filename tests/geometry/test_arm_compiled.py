"""The arm's compiled exponential map and joint Jacobian against their array formulations."""

from __future__ import annotations

import numpy as np

from armtrack.geometry import arm
from armtrack.geometry.arm import ArmChart, ArmPose, ArmShape, SphereChart


def _exp_reference(chart: SphereChart, ab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """direction_from_chart as the first to eleventh sessions wrote it."""
    a, b = float(ab[0]), float(ab[1])
    t = chart.e1 * a + chart.e2 * b
    r = np.hypot(a, b)
    d0 = chart.centre
    if r < 1e-8:
        direction = arm._unit(d0 + t - 0.5 * r * r * d0)
        return direction, chart.basis - np.outer(d0, [a, b])
    c, s = np.cos(r), np.sin(r)
    sinc = s / r
    direction = c * d0 + sinc * t
    dsinc_dr = (c * r - s) / (r * r)
    jac = np.empty((3, 2))
    for k, (coord, e) in enumerate(((a, chart.e1), (b, chart.e2))):
        dr = coord / r
        jac[:, k] = -s * dr * d0 + dsinc_dr * dr * t + sinc * e
    return direction, jac


def _joints_reference(shape: ArmShape, chart: ArmChart, angles: np.ndarray) -> list[np.ndarray]:
    pose, j_up, j_fo = arm.pose_from_angles(chart, angles)
    joints = arm.joint_positions(shape, pose)
    jac = np.zeros((3, 3, 4))
    for k, reach in enumerate((0.0, shape.forearm_length, shape.hand_reach)):
        jac[k, :, 0:2] = shape.upper_arm_length * j_up
        jac[k, :, 2:4] = reach * j_fo
    return [joints.shoulder, joints.elbow, joints.wrist, joints.hand, jac]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_exponential_map_is_the_array_formulation_to_the_bit() -> None:
    rng = np.random.default_rng(21)
    for _ in range(3000):
        chart = SphereChart.at(rng.normal(size=3))
        scale = rng.choice([0.0, 1e-9, 1e-4, 0.1, 1.0, 3.0])
        for ab in (rng.normal(size=2) * scale, np.array([-0.0, 0.0]), np.zeros(2)):
            want, got = _exp_reference(chart, ab), arm.direction_from_chart(chart, ab)
            assert _same(want[0], got[0]) and _same(want[1], got[1])


def test_the_centre_s_cached_map_hands_out_copies() -> None:
    chart = SphereChart.at(np.array([0.2, -0.3, -0.9]))
    direction, jac = arm.direction_from_chart(chart, np.zeros(2))
    direction[:] = 7.0
    jac[:] = 7.0
    again, jac_again = arm.direction_from_chart(chart, np.zeros(2))
    want = _exp_reference(chart, np.zeros(2))
    assert _same(again, want[0]) and _same(jac_again, want[1])


def test_joints_and_their_jacobian_are_the_array_formulation_to_the_bit() -> None:
    rng = np.random.default_rng(22)
    for _ in range(2000):
        shape = ArmShape(shoulder=tuple(rng.normal(size=3)), upper_arm_length=float(rng.uniform(0.2, 0.4)))
        pose = ArmPose(arm._unit(rng.normal(size=3)), arm._unit(rng.normal(size=3)))
        chart = ArmChart.at(pose)
        angles = rng.normal(size=4) * rng.choice([0.0, 1e-9, 0.01, 1.0])
        joints, jac = arm.joint_positions_with_jacobian(shape, chart, angles)
        got = [joints.shoulder, joints.elbow, joints.wrist, joints.hand, jac]
        assert all(_same(a, b) for a, b in zip(_joints_reference(shape, chart, angles), got, strict=True))


def test_joint_angles_clip_as_numpy_does() -> None:
    up = np.array([0.0, 0.0, 1.0 + 1e-12])  # a unit vector a rounding off: clipped, not NaN
    angles = arm.joint_angles(ArmPose(up, up))
    assert angles.upper_elevation == float(np.arcsin(np.clip(up[2], -1.0, 1.0)))
    assert angles.elbow_flexion == float(np.arccos(np.clip(up @ up, -1.0, 1.0)))
    nan = arm.joint_angles(ArmPose(np.full(3, np.nan), up))
    assert np.isnan(nan.upper_elevation) and np.isnan(nan.elbow_flexion)
