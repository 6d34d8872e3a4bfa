"""A 3D perspective view of the reconstructed arm, drawn with OpenCV from a fixed viewpoint.

The viewpoint is a virtual :class:`~armtrack.geometry.camera.Camera` (no distortion) in front of
the person and to the side of the tracked arm, a little above the shoulder, looking at the arm's
workspace. The scene: a horizontal grid below the shoulder, world axes at the shoulder, a sketch of
the torso, the real camera's position, and the arm as thick lines whose width follows the segment
diameters and depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera, world2cam_from_look_at
from armtrack.tracking.result import FrameResult

FloatArray = NDArray[np.float64]
ImageU8 = NDArray[np.uint8]

# Colours, BGR.
ARM_BGR = (0, 140, 255)  # upper arm and forearm: orange
HAND_BGR = (0, 215, 255)  # hand: gold
JOINT_BGR = (235, 235, 235)
TORSO_BGR = (120, 120, 120)
GRID_BGR = (70, 70, 70)
BACKGROUND_BGR = (28, 28, 28)
AXIS_BGR = ((60, 60, 230), (60, 200, 60), (230, 120, 40))  # world x, y, z: red, green, blue
STD_BGR = (0, 215, 255)
CAMERA_BGR = (200, 200, 200)

#: Hand drawn as a segment this wide, metres.
HAND_WIDTH_M = 0.05
#: Grid plane this far below the shoulder, metres.
GRID_DROP_M = 0.6
#: Length of the drawn world axes, metres.
AXIS_LENGTH_M = 0.15

_SHIFT = 4  # sub-pixel bits for cv2 drawing
_ONE = 1 << _SHIFT


@dataclass(frozen=True)
class ViewPoint:
    """Where the virtual camera of the 3D view stands, relative to the shoulder.

    Offsets are in metres in the world frame for a right arm; y is mirrored for a left arm.
    """

    eye_offset_m: tuple[float, float, float] = (1.3, -2.1, 0.75)
    target_offset_m: tuple[float, float, float] = (0.45, 0.0, -0.1)
    hfov_deg: float = 55.0


def view_camera(arm: ArmShape, width: int, height: int, viewpoint: ViewPoint | None = None) -> Camera:
    """The virtual camera of the 3D view for an image of ``width`` x ``height`` pixels."""
    vp = viewpoint or ViewPoint()
    mirror = np.array([1.0, -1.0 if arm.side == "left" else 1.0, 1.0])
    shoulder = arm.shoulder_world
    eye = shoulder + np.asarray(vp.eye_offset_m) * mirror
    target = shoulder + np.asarray(vp.target_offset_m) * mirror
    fx = (width / 2.0) / math.tan(math.radians(vp.hfov_deg) / 2.0)
    rot = world2cam_from_look_at(eye, target)
    return Camera(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0, np.zeros(8), rot, eye)


def _fixed(uv_px: FloatArray) -> NDArray[np.int32]:
    """Pixels to cv2 fixed-point coordinates (``shift = _SHIFT``)."""
    return np.round(uv_px * _ONE).astype(np.int32)


def draw_segments(
    image: ImageU8,
    view: Camera,
    starts_world: FloatArray,
    ends_world: FloatArray,
    colour: tuple[int, int, int],
) -> None:
    """Draw 3D segments as thin lines, skipping those with an end behind the view.

    Parameters
    ----------
    starts_world, ends_world : (N, 3) arrays
        Segment ends, metres.
    """
    n = len(starts_world)
    uv, _ = view.project(np.concatenate([starts_world, ends_world]))
    pairs = np.stack([uv[:n], uv[n:]], axis=1)  # (N, 2, 2)
    ok = np.all(np.isfinite(pairs), axis=(1, 2))
    if np.any(ok):
        polys = list(_fixed(pairs[ok]))
        cv2.polylines(image, polys, False, colour, 1, cv2.LINE_AA, _SHIFT)


def _draw_scene(image: ImageU8, view: Camera, arm: ArmShape, camera: Camera | None) -> None:
    shoulder = arm.shoulder_world
    side = arm.side_sign  # -1 for a right arm (toward -y)
    # Grid in a horizontal plane below the shoulder.
    z = shoulder[2] - GRID_DROP_M
    xs = shoulder[0] + np.arange(-0.4, 1.21, 0.2)
    ys = shoulder[1] + np.arange(-1.0, 1.01, 0.2)
    a = np.stack([xs, np.full_like(xs, ys[0]), np.full_like(xs, z)], axis=1)
    b = np.stack([xs, np.full_like(xs, ys[-1]), np.full_like(xs, z)], axis=1)
    c = np.stack([np.full_like(ys, xs[0]), ys, np.full_like(ys, z)], axis=1)
    d = np.stack([np.full_like(ys, xs[-1]), ys, np.full_like(ys, z)], axis=1)
    draw_segments(image, view, np.concatenate([a, c]), np.concatenate([b, d]), GRID_BGR)
    # Torso sketch: shoulder line and spine.
    other = shoulder + np.array([0.0, -0.36 * side, 0.0])
    mid = 0.5 * (shoulder + other)
    hip = mid + np.array([0.0, 0.0, -GRID_DROP_M])
    draw_segments(image, view, np.stack([shoulder, mid]), np.stack([other, hip]), TORSO_BGR)
    # World axes at the shoulder.
    ends = shoulder + AXIS_LENGTH_M * np.eye(3)
    uv, _ = view.project(np.concatenate([shoulder[None], ends]))
    if np.all(np.isfinite(uv)):
        for k, name in enumerate("xyz"):
            p0 = _fixed(uv[0])
            p1 = _fixed(uv[k + 1])
            cv2.line(image, tuple(p0), tuple(p1), AXIS_BGR[k], 2, cv2.LINE_AA, _SHIFT)
            org = (int(uv[k + 1, 0]) + 3, int(uv[k + 1, 1]) - 3)
            cv2.putText(image, name, org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, AXIS_BGR[k], 1, cv2.LINE_AA)
    # The real camera: its centre and a small frustum.
    if camera is not None:
        corners_px = np.array(
            [
                [0.0, 0.0],
                [camera.width - 1.0, 0.0],
                [camera.width - 1.0, camera.height - 1.0],
                [0.0, camera.height - 1],
            ]
        )
        rays = camera.rays_world(corners_px)
        tips = camera.position + 0.12 * rays / (rays @ camera.optical_axis_world)[:, None]
        starts = np.concatenate([np.repeat(camera.position[None], 4, axis=0), tips])
        draw_segments(image, view, starts, np.concatenate([tips, np.roll(tips, 1, axis=0)]), CAMERA_BGR)


def draw_view3d(
    image: ImageU8, view: Camera, arm: ArmShape, result: FrameResult, camera: Camera | None = None
) -> None:
    """Draw the scene and the arm of ``result`` into ``image`` (shape ``(view.height, view.width, 3)``)."""
    image[:] = BACKGROUND_BGR
    _draw_scene(image, view, arm, camera)
    shoulder = arm.shoulder_world
    elbow, wrist, hand = result.elbow_world, result.wrist_world, result.hand_world
    if elbow is None or hand is None:
        uv, _ = view.project(shoulder[None])
        if np.all(np.isfinite(uv)):
            cv2.circle(image, tuple(_fixed(uv[0])), 6 * _ONE, JOINT_BGR, -1, cv2.LINE_AA, _SHIFT)
        cv2.putText(
            image,
            "no arm estimate",
            (12, view.height - 14),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.55,
            JOINT_BGR,
            1,
            cv2.LINE_AA,
        )
        return
    elbow = np.asarray(elbow, dtype=float)
    hand = np.asarray(hand, dtype=float)
    if wrist is None:
        wrist = elbow + arm.forearm_length / arm.hand_reach * (hand - elbow)
    wrist = np.asarray(wrist, dtype=float)
    joints = np.stack([shoulder, elbow, wrist, hand])
    # Drop line from the hand tip to the grid: a depth cue.
    foot = hand.copy()
    foot[2] = shoulder[2] - GRID_DROP_M
    draw_segments(image, view, hand[None], foot[None], (110, 110, 110))
    pts_cam = view.world_to_camera(joints)
    uv, _ = view.project(joints)
    if not np.all(np.isfinite(uv)):
        return
    widths_m = np.array([np.mean(arm.upper_arm_diameter), np.mean(arm.forearm_diameter), HAND_WIDTH_M])
    colours = (ARM_BGR, ARM_BGR, HAND_BGR)
    depth = 0.5 * (pts_cam[:-1, 2] + pts_cam[1:, 2])
    thick = np.clip(widths_m * view.fx / depth, 2.0, 60.0)
    # Painter's order: the farthest segment first.
    for k in np.argsort(-depth):
        p0, p1 = tuple(_fixed(uv[k])), tuple(_fixed(uv[k + 1]))
        cv2.line(image, p0, p1, colours[k], int(round(thick[k])), cv2.LINE_AA, _SHIFT)
    radii = np.clip(np.array([thick[0], 0.5 * (thick[0] + thick[1]), thick[1], 0.5 * thick[2]]) * 0.35, 2, 20)
    for k in range(3):  # shoulder, elbow, wrist: constant count, not per-point data
        cv2.circle(image, tuple(_fixed(uv[k])), int(radii[k] * _ONE), JOINT_BGR, -1, cv2.LINE_AA, _SHIFT)
    if result.hand_std_world is not None and np.all(np.isfinite(result.hand_std_world)):
        r_px = float(np.mean(result.hand_std_world)) * view.fx / pts_cam[3, 2]
        if r_px >= 1.0:
            cv2.circle(
                image, tuple(_fixed(uv[3])), int(min(r_px, 200.0) * _ONE), STD_BGR, 1, cv2.LINE_AA, _SHIFT
            )
