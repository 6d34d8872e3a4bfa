"""A known camera, arm and tracker result for the display and page tests."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.geometry.camera import Camera
from armtrack.tracking.result import FrameResult


def _unit(v: list[float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


@pytest.fixture
def tracking_result(camera: Camera, arm: ArmShape) -> FrameResult:
    """Upper arm down and a little forward, forearm pointing at the camera and slightly up."""
    joints = joint_positions(arm, ArmPose(_unit([0.25, -0.2, -0.95]), _unit([0.95, 0.05, 0.25])))
    return FrameResult(
        frame=12,
        time_s=0.4,
        status="tracking",
        elbow_world=joints.elbow,
        wrist_world=joints.wrist,
        hand_world=joints.hand,
        angles=np.array([0.1, -1.2, 0.05, 0.25, 1.3]),
        velocities=np.array([0.01, -0.02, 0.3, 0.4]),
        hand_std_world=np.array([0.01, 0.015, 0.012]),
        nis=1.1,
        outline_uv_px=[np.array([[50.0, 100.0], [300.0, 100.0], [600.0, 100.0]])],
        samples_uv_px=np.array([[150.0, 60.0], [250.0, 60.0], [350.0, 60.0]]),
    )
