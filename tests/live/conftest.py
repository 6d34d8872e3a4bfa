"""A known camera, arm and tracker result for the live-output tests."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.tracking.result import FrameResult


@pytest.fixture
def tracking_result(arm: ArmShape) -> FrameResult:
    up = np.array([0.25, -0.2, -0.95])
    fore = np.array([0.95, 0.05, 0.25])
    joints = joint_positions(arm, ArmPose(up / np.linalg.norm(up), fore / np.linalg.norm(fore)))
    return FrameResult(
        frame=7,
        time_s=0.2333,
        status="tracking",
        elbow_world=joints.elbow,
        wrist_world=joints.wrist,
        hand_world=joints.hand,
        angles=np.array([0.1, -1.2, 0.05, 0.25, 1.3]),
        velocities=np.array([0.01, -0.02, 0.3, 0.4]),
        hand_std_world=np.array([0.01, 0.015, 0.012]),
        nis=1.1,
    )


@pytest.fixture
def lost_result() -> FrameResult:
    return FrameResult(frame=8, time_s=0.2667, status="lost", reason="outline left the foreground")
