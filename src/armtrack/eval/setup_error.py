"""A setup as a user measures it: the true one, off by given amounts.

A user measures the arm with a tape, places the shoulder with a ruler or the calibration's
guided check, and calibrates the camera to a few tenths of a per cent; none of it is exact.
:func:`misstate` makes the setup such a user would give the tracker from the true one a
synthetic sequence was rendered with, so that the tracker's sensitivity to each error can be
measured (``docs/conditions.py``) against the truth it never sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from armtrack.geometry.setup import Setup


@dataclass(frozen=True)
class SetupError:
    """How far the stated setup is from the true one.

    Attributes
    ----------
    shoulder_m : (3,) floats
        Added to the shoulder's position, world frame (x toward the camera, z up), metres.
    lengths_m : (3,) floats
        Added to the upper arm's, the forearm's and the hand's lengths, metres.
    diameter_scale : float
        Every diameter of both limbs multiplied by this.
    focal_scale : float
        Both focal lengths (``fx``, ``fy``) multiplied by this.
    yaw_deg : float
        The camera's orientation turned by this about its own ``y`` axis (the image's downward
        axis), so that the scene images this many degrees aside of where it is said to be: a
        positive angle moves a point on the optical axis ``fx tan(yaw)`` pixels to the left.
    """

    shoulder_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lengths_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    diameter_scale: float = 1.0
    focal_scale: float = 1.0
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("shoulder_m", "lengths_m"):
            if len(getattr(self, name)) != 3:
                raise ValueError(f"SetupError: {name} must have 3 values, got {getattr(self, name)!r}")
        for name in ("diameter_scale", "focal_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SetupError: the scales must be positive, got {name}={getattr(self, name)}")


def misstate(setup: Setup, error: SetupError) -> Setup:
    """The setup a user would state: ``setup`` off by ``error``.

    Parameters
    ----------
    setup : Setup
        The true setup (a synthetic sequence's).
    error : SetupError
        How far off the stated one is.

    Returns
    -------
    Setup
        The stated setup; its start pose (frame, elbow and hand positions) is the true one's, as
        a user states it in the same, misplaced, world frame. Raises ValueError where a length
        would not be positive.
    """
    arm = setup.arm
    lengths = (
        arm.upper_arm_length + error.lengths_m[0],
        arm.forearm_length + error.lengths_m[1],
        arm.hand_length + error.lengths_m[2],
    )
    if min(lengths) <= 0:
        raise ValueError(f"misstate: lengths would be {lengths}")
    k = error.diameter_scale
    stated_arm = replace(
        arm,
        shoulder=tuple(float(v) for v in arm.shoulder_world + np.asarray(error.shoulder_m, dtype=float)),  # type: ignore[arg-type]
        upper_arm_length=lengths[0],
        forearm_length=lengths[1],
        hand_length=lengths[2],
        upper_arm_diameter=(arm.upper_arm_diameter[0] * k, arm.upper_arm_diameter[1] * k),
        forearm_diameter=(arm.forearm_diameter[0] * k, arm.forearm_diameter[1] * k),
    )
    cam = setup.camera
    a = math.radians(error.yaw_deg)
    # a rotation of the camera's axes about its own y axis: the rows of world2cam turn with it
    turn = np.array([[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0], [math.sin(a), 0.0, math.cos(a)]])
    stated_camera = replace(
        cam, fx=cam.fx * error.focal_scale, fy=cam.fy * error.focal_scale, world2cam=turn @ cam.world2cam
    )
    return replace(setup, camera=stated_camera, arm=stated_arm)
