"""The arm model: two truncated cones joined by spherical joints at shoulder and elbow.

The pose is the world direction of the upper arm (shoulder to elbow) and of the forearm
(elbow to wrist); the hand tip lies on the forearm axis. Each direction is a point on the
unit sphere. Global spherical angles have poles where the Jacobian collapses, and a human
upper arm can point almost anywhere, so no placement of the poles is safe for both ends of
an axis. The filter therefore works in a *local chart* of each direction: two tangent-plane
coordinates ``(a, b)`` around a reference direction, mapped by the sphere's exponential map.
The chart is re-centred on the estimate after every update, so the coordinates stay small
and the Jacobian stays orthonormal (condition number 1 at the centre) everywhere.
Conventional angles (azimuth, elevation, elbow flexion) are derived only for output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ArmShape:
    """The seven shape numbers of the paper plus the side and the shoulder position.

    Lengths and diameters in metres, shoulder in the world frame.
    """

    side: str = "right"
    shoulder: tuple[float, float, float] = (0.0, 0.0, 0.0)
    upper_arm_length: float = 0.30
    forearm_length: float = 0.26
    hand_length: float = 0.18
    upper_arm_diameter: tuple[float, float] = (0.105, 0.080)
    forearm_diameter: tuple[float, float] = (0.080, 0.056)

    @property
    def shoulder_world(self) -> FloatArray:
        return np.asarray(self.shoulder, dtype=float)

    @property
    def hand_reach(self) -> float:
        """Elbow to hand tip, metres."""
        return self.forearm_length + self.hand_length

    @property
    def side_sign(self) -> float:
        """-1 for a right arm (it lies toward -y), +1 for a left arm."""
        return -1.0 if self.side == "right" else 1.0


@dataclass(frozen=True, eq=False)
class ArmPose:
    """Unit directions of the two segments in the world frame, each (3,)."""

    upper_dir: FloatArray
    fore_dir: FloatArray

    def flexion_within(self, max_flexion: float) -> bool:
        """Whether the elbow bends no more than ``max_flexion`` radians (0 is a straight arm)."""
        return float(self.upper_dir @ self.fore_dir) >= math.cos(max_flexion)


@dataclass(frozen=True, eq=False)
class JointPositions:
    """Joint centres in the world frame, metres, each (3,)."""

    shoulder: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    hand: FloatArray


def _cross(x: FloatArray, y: FloatArray) -> FloatArray:
    """Cross product of two (3,) vectors (np.cross is slow for tiny arrays)."""
    return np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])


def _unit(v: FloatArray) -> FloatArray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"expected a non-zero finite vector, got {v}")
    result: FloatArray = v / n
    return result


def tangent_basis(direction: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors completing ``direction`` to a right-handed orthonormal frame."""
    d = _unit(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = _unit(_cross(helper, d))
    e2 = _cross(d, e1)
    return e1, e2


@dataclass(frozen=True, eq=False)
class SphereChart:
    """A local chart of the unit sphere: centre direction and tangent basis, each (3,)."""

    centre: FloatArray
    e1: FloatArray
    e2: FloatArray

    @staticmethod
    def at(direction: FloatArray) -> SphereChart:
        d = _unit(direction)
        e1, e2 = tangent_basis(d)
        return SphereChart(d, e1, e2)

    @property
    def basis(self) -> FloatArray:
        """(3, 2) tangent basis."""
        return np.stack([self.e1, self.e2], axis=1)

    @cached_property
    def at_centre(self) -> tuple[FloatArray, FloatArray]:
        """:func:`direction_from_chart` at coordinates (+0, +0), made once: every re-centred
        estimate sits there. Read-only; the function hands out copies."""
        direction, jac = _near_centre(self, 0.0, 0.0, 0.0)
        direction.flags.writeable = False
        jac.flags.writeable = False
        return direction, jac


def direction_from_chart(chart: SphereChart, ab: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Exponential map: chart coordinates to a unit direction, with its Jacobian.

    Parameters
    ----------
    chart : SphereChart
    ab : (2,) array
        Tangent coordinates, radians.

    Returns
    -------
    direction : (3,) array
    d_direction_d_ab : (3, 2) array
    """
    a, b = float(ab[0]), float(ab[1])
    r = np.hypot(a, b)
    if r < 1e-8:
        if a == 0.0 and b == 0.0 and math.copysign(1.0, a) > 0 and math.copysign(1.0, b) > 0:
            direction, jac = chart.at_centre
            return direction.copy(), jac.copy()
        return _near_centre(chart, a, b, float(r))
    return _exp_map(chart.centre, chart.e1, chart.e2, a, b, float(r))


def _near_centre(chart: SphereChart, a: float, b: float, r: float) -> tuple[FloatArray, FloatArray]:
    """:func:`direction_from_chart` within 1e-8 of the centre: the second-order expansion keeps
    the Jacobian exact enough there."""
    d0 = chart.centre
    t = chart.e1 * a + chart.e2 * b
    direction = _unit(d0 + t - 0.5 * r * r * d0)
    jac = chart.basis - np.outer(d0, [a, b])
    return direction, jac


@njit(cache=True, nogil=True)
def _exp_map(
    d0: FloatArray, e1: FloatArray, e2: FloatArray, a: float, b: float, r: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`direction_from_chart` away from the centre (``r = hypot(a, b)``), compiled: it runs
    several times a frame on 3-vectors, where array operations cost more than their arithmetic."""
    c, s = np.cos(r), np.sin(r)
    sinc = s / r
    # d/da of cos(r) d0 + sinc(r) t, with dr/da = a/r
    dsinc_dr = (c * r - s) / (r * r)
    t = np.empty(3)
    direction = np.empty(3)
    for i in range(3):
        t[i] = e1[i] * a + e2[i] * b
        direction[i] = c * d0[i] + sinc * t[i]
    jac = np.empty((3, 2))
    for k in range(2):
        dr = (a if k == 0 else b) / r
        e = e1 if k == 0 else e2
        for i in range(3):
            jac[i, k] = -s * dr * d0[i] + dsinc_dr * dr * t[i] + sinc * e[i]
    return direction, jac


def chart_from_direction(chart: SphereChart, direction: FloatArray) -> FloatArray:
    """Logarithmic map: a unit direction to (2,) chart coordinates (inverse of the above)."""
    d = _unit(direction)
    cos_r = float(d @ chart.centre)
    tang = d - cos_r * chart.centre
    s = float(np.linalg.norm(tang))
    if s < 1e-15:
        # at the centre, or at its antipode where every tangent direction is as good
        return np.zeros(2) if cos_r > 0 else np.array([np.pi, 0.0])
    # arctan2, not arccos: arccos loses half the digits near the centre (r ~ 1e-8 came back as 0)
    r = float(np.arctan2(s, cos_r))
    return np.array([tang @ chart.e1, tang @ chart.e2]) * (r / s)


def recentre(chart: SphereChart, direction: FloatArray) -> SphereChart:
    """A chart centred on ``direction`` whose basis is the old one carried along the geodesic.

    Carrying the basis by the minimal rotation keeps tangent velocities expressed in the old
    basis valid (to first order) in the new one.
    """
    d1 = _unit(direction)
    d0 = chart.centre
    axis = _cross(d0, d1)
    s = np.linalg.norm(axis)
    c = float(d0 @ d1)
    if s < 1e-12:
        return SphereChart(d1, chart.e1.copy(), chart.e2.copy()) if c > 0 else SphereChart.at(d1)
    k = axis / s
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot = np.eye(3) + s * kx + (1.0 - c) * (kx @ kx)
    e1 = rot @ chart.e1
    e1 = _unit(e1 - (e1 @ d1) * d1)
    e2 = _cross(d1, e1)
    return SphereChart(d1, e1, e2)


@dataclass(frozen=True, eq=False)
class ArmChart:
    """Charts of both segment directions; the filter's four angles live in them."""

    upper: SphereChart
    fore: SphereChart

    @staticmethod
    def at(pose: ArmPose) -> ArmChart:
        return ArmChart(SphereChart.at(pose.upper_dir), SphereChart.at(pose.fore_dir))


def pose_from_angles(chart: ArmChart, angles: FloatArray) -> tuple[ArmPose, FloatArray, FloatArray]:
    """Four chart angles ``[a_upper, b_upper, a_fore, b_fore]`` to a pose.

    Returns
    -------
    pose : ArmPose
    d_upper_d_ab : (3, 2) array
    d_fore_d_ab : (3, 2) array
    """
    up, j_up = direction_from_chart(chart.upper, angles[0:2])
    fo, j_fo = direction_from_chart(chart.fore, angles[2:4])
    return ArmPose(up, fo), j_up, j_fo


def angles_from_pose(chart: ArmChart, pose: ArmPose) -> FloatArray:
    """(4,) chart angles of ``pose`` (inverse of :func:`pose_from_angles`)."""
    return np.concatenate(
        [chart_from_direction(chart.upper, pose.upper_dir), chart_from_direction(chart.fore, pose.fore_dir)]
    )


def joint_positions(shape: ArmShape, pose: ArmPose) -> JointPositions:
    """Joint centres of ``pose``."""
    shoulder = shape.shoulder_world
    elbow = shoulder + shape.upper_arm_length * pose.upper_dir
    wrist = elbow + shape.forearm_length * pose.fore_dir
    hand = elbow + shape.hand_reach * pose.fore_dir
    return JointPositions(shoulder, elbow, wrist, hand)


def joint_positions_with_jacobian(
    shape: ArmShape, chart: ArmChart, angles: FloatArray
) -> tuple[JointPositions, FloatArray]:
    """Joint centres from chart angles, with their Jacobian.

    Returns
    -------
    joints : JointPositions
    d_joints_d_angles : (3, 3, 4) array
        Derivatives of elbow, wrist and hand (first axis) with respect to the four angles.
    """
    pose, j_up, j_fo = pose_from_angles(chart, angles)
    shoulder = shape.shoulder_world
    lengths = (shape.upper_arm_length, shape.forearm_length, shape.hand_reach)
    elbow, wrist, hand, jac = _joints_kernel(shoulder, *lengths, pose.upper_dir, j_up, pose.fore_dir, j_fo)
    return JointPositions(shoulder, elbow, wrist, hand), jac


@njit(cache=True, nogil=True)
def _joints_kernel(
    shoulder: FloatArray,
    upper_length: float,
    forearm_length: float,
    hand_reach: float,
    upper_dir: FloatArray,
    j_up: FloatArray,
    fore_dir: FloatArray,
    j_fo: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`joint_positions` and the Jacobian of :func:`joint_positions_with_jacobian`, compiled
    (the same arithmetic on 3-vectors, without a dozen array operations' overhead)."""
    elbow = np.empty(3)
    wrist = np.empty(3)
    hand = np.empty(3)
    jac = np.empty((3, 3, 4))
    for i in range(3):
        elbow[i] = shoulder[i] + upper_length * upper_dir[i]
        wrist[i] = elbow[i] + forearm_length * fore_dir[i]
        hand[i] = elbow[i] + hand_reach * fore_dir[i]
    for k in range(3):
        reach = 0.0 if k == 0 else (forearm_length if k == 1 else hand_reach)
        for i in range(3):
            for j in range(2):
                jac[k, i, j] = upper_length * j_up[i, j]
                jac[k, i, 2 + j] = reach * j_fo[i, j]
    return elbow, wrist, hand, jac


def pose_from_positions(shape: ArmShape, elbow_world: FloatArray, hand_world: FloatArray) -> ArmPose:
    """The pose whose elbow and hand tip point toward the given positions.

    The upper arm points from the shoulder at ``elbow_world``; the forearm points from the
    model's elbow (at ``upper_arm_length`` along that direction) at ``hand_world``, which puts
    the model's hand tip as near the given one as the limb lengths allow.

    Raises
    ------
    ValueError
        If the elbow coincides with the shoulder or the hand with the model's elbow.
    """
    elbow = np.asarray(elbow_world, dtype=float)
    hand = np.asarray(hand_world, dtype=float)
    upper_dir = _unit(elbow - shape.shoulder_world)
    model_elbow = shape.shoulder_world + shape.upper_arm_length * upper_dir
    return ArmPose(upper_dir, _unit(hand - model_elbow))


@dataclass(frozen=True)
class JointAngles:
    """Conventional angles for output, radians.

    Azimuth is measured in the world x-y plane from +x toward +y; elevation from that plane
    toward +z; elbow flexion is the angle between the two segments (0 = straight arm).
    """

    upper_azimuth: float
    upper_elevation: float
    fore_azimuth: float
    fore_elevation: float
    elbow_flexion: float


def joint_angles(pose: ArmPose) -> JointAngles:
    def clip(x: float) -> float:
        # np.clip of one number, NaN kept, without the cost of an array call
        return min(max(x, -1.0), 1.0)

    def az_el(d: FloatArray) -> tuple[float, float]:
        return float(np.arctan2(d[1], d[0])), float(np.arcsin(clip(float(d[2]))))

    ua, ue = az_el(pose.upper_dir)
    fa, fe = az_el(pose.fore_dir)
    flex = float(np.arccos(clip(float(pose.upper_dir @ pose.fore_dir))))
    return JointAngles(ua, ue, fa, fe, flex)
