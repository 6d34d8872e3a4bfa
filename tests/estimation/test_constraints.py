"""The body's limits and the posture prior as pseudo-measurements."""

from __future__ import annotations

import math

import numpy as np

from armtrack.estimation.constraints import BodyLimits, constraint_rows
from armtrack.geometry.arm import ArmChart, ArmPose, ArmShape, joint_positions, joint_positions_with_jacobian


def _pose(fore: tuple[float, float, float]) -> ArmPose:
    f = np.array(fore)
    return ArmPose(np.array([0.0, 0.0, -1.0]), f / np.linalg.norm(f))


def test_a_hand_in_front_meets_no_constraint() -> None:
    shape = ArmShape()
    pose = _pose((1.0, -0.3, 0.2))
    res, jac, sigma = constraint_rows(shape, ArmChart.at(pose), np.zeros(4), BodyLimits())
    assert res.shape == (0,) and jac.shape == (0, 4) and sigma.shape == (0,)


def test_a_hand_behind_the_front_prior_is_pulled_forward_softly() -> None:
    shape = ArmShape()
    limits = BodyLimits()
    # the forearm hangs a little backward: the hand is behind the prior's plane but within the
    # hard limit
    pose = _pose((-0.05, -0.1, -1.0))
    hand_x = float(joint_positions(shape, pose).hand[0])
    assert limits.min_hand_x < hand_x < limits.front_hand_x
    chart = ArmChart.at(pose)
    res, jac, sigma = constraint_rows(shape, chart, np.zeros(4), limits)
    assert len(res) == 1
    assert math.isclose(res[0], limits.front_hand_x - hand_x, rel_tol=1e-12)
    assert sigma[0] == limits.front_sigma_m
    # the row's Jacobian is d(hand x)/d(angles): check it by finite differences
    eps = 1e-6
    for k in range(4):
        step = np.zeros(4)
        step[k] = eps
        plus = joint_positions_with_jacobian(shape, chart, step)[0].hand[0]
        minus = joint_positions_with_jacobian(shape, chart, -step)[0].hand[0]
        assert abs(jac[0, k] - (plus - minus) / (2 * eps)) < 1e-6
    # off: no row
    off = BodyLimits(front_sigma_m=math.inf)
    assert len(constraint_rows(shape, chart, np.zeros(4), off)[0]) == 0


def test_a_hand_far_behind_meets_the_hard_limit_and_the_prior() -> None:
    shape = ArmShape()
    limits = BodyLimits()
    pose = _pose((-0.6, -0.1, -0.8))
    hand_x = float(joint_positions(shape, pose).hand[0])
    assert hand_x < limits.min_hand_x
    res, _, sigma = constraint_rows(shape, ArmChart.at(pose), np.zeros(4), limits)
    np.testing.assert_allclose(sorted(sigma), sorted([limits.sigma_m, limits.front_sigma_m]))
    np.testing.assert_allclose(
        sorted(res), sorted([limits.min_hand_x - hand_x, limits.front_hand_x - hand_x]), rtol=1e-12
    )
