"""Joint limits and the body's own space, as soft constraints on the state.

Monocular depth is ambiguous: a limb tilted toward the camera and one tilted away by the same
angle project alike. The body breaks the tie where the image cannot: the hand does not go far
behind the shoulder's plane, nor into the torso; the elbow cannot hyperextend. A violated
constraint enters the update as a pseudo-measurement that pulls the estimate to the boundary
(Simon, "Kalman filtering with state constraints", 2010), so the covariance stays consistent.

All positions are relative to the shoulder, in the world frame of FORMATS.md (x toward the
camera, y to the person's left, z up); for a left arm the y bounds are mirrored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armtrack.geometry.arm import ArmChart, ArmShape, joint_positions_with_jacobian

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BodyLimits:
    """Where the arm can be, metres relative to the shoulder, for a right arm.

    Attributes
    ----------
    min_hand_x, min_elbow_x : float
        How far behind the shoulder's frontal plane the hand and the elbow can go.
    torso_y : (float, float)
        The torso's extent toward the person's left (from the right shoulder).
    torso_x : (float, float)
        Its depth (back, front).
    torso_z : (float, float)
        Its height (hip level, shoulder level).
    sigma_m : float
        Softness of the constraints: standard deviation of the pseudo-measurement, metres.
    front_hand_x, front_sigma_m : float
        A posture prior, softer than the limits: people work with their hands in front of the
        body, so a hand behind ``front_hand_x`` is pulled forward with a pseudo-measurement of
        standard deviation ``front_sigma_m``. Where the image cannot tell a forearm tilted
        toward the camera from its mirror image tilted away, this decides; where the image
        can, it overrules the prior. ``front_sigma_m = inf`` turns the prior off.
    """

    min_hand_x: float = -0.15
    min_elbow_x: float = -0.22
    torso_y: tuple[float, float] = (0.06, 0.40)
    torso_x: tuple[float, float] = (-0.12, 0.08)
    torso_z: tuple[float, float] = (-0.55, 0.0)
    sigma_m: float = 0.01
    front_hand_x: float = 0.05
    front_sigma_m: float = 0.02

    def __post_init__(self) -> None:
        for name in ("sigma_m", "front_sigma_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"BodyLimits.{name} must be positive, got {getattr(self, name)}")


def constraint_rows(
    shape: ArmShape, chart: ArmChart, angles: FloatArray, limits: BodyLimits
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Pseudo-measurements for the constraints that ``angles`` (4,) violate, and for the posture
    prior where the hand is behind its plane.

    Returns
    -------
    residual : (K,) array
        Distance to move each violated quantity to its bound, metres.
    jacobian : (K, 4) array
        Derivative of each quantity with respect to the chart angles.
    sigma_m : (K,) array
        Standard deviation of each pseudo-measurement, metres.
    """
    joints, d_joints = joint_positions_with_jacobian(shape, chart, angles)
    side = -shape.side_sign  # +1 for a right arm: the torso lies toward +y
    sh = shape.shoulder_world
    elbow = joints.elbow - sh
    hand = joints.hand - sh
    rows: list[tuple[float, FloatArray]] = []
    soft: list[tuple[float, FloatArray]] = []
    if hand[0] < limits.min_hand_x:
        rows.append((limits.min_hand_x - hand[0], d_joints[2, 0]))
    if hand[0] < limits.front_hand_x and np.isfinite(limits.front_sigma_m):
        soft.append((limits.front_hand_x - hand[0], d_joints[2, 0]))
    if elbow[0] < limits.min_elbow_x:
        rows.append((limits.min_elbow_x - elbow[0], d_joints[0, 0]))
    # the hand inside the torso: push it out through the torso's front
    y = side * hand[1]
    if (
        limits.torso_y[0] < y < limits.torso_y[1]
        and limits.torso_x[0] < hand[0] < limits.torso_x[1]
        and limits.torso_z[0] < hand[2] < limits.torso_z[1]
    ):
        rows.append((limits.torso_x[1] - hand[0], d_joints[2, 0]))
    sigma = [limits.sigma_m] * len(rows) + [limits.front_sigma_m] * len(soft)
    rows += soft
    if not rows:
        return np.empty(0), np.empty((0, angles.shape[0])), np.empty(0)
    return np.array([r for r, _ in rows]), np.stack([j for _, j in rows]), np.array(sigma)
