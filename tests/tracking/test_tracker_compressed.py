"""A compressed stream's frozen chroma is told from the learning frames and said once."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from painted import noisy, painted_arm

from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.geometry.setup import Setup, StartPose
from armtrack.io.setup import paper_camera
from armtrack.tracking.tracker import Tracker


def _jpeg(frame: np.ndarray, quality: int) -> np.ndarray:
    ok, data = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return cv2.imdecode(data, cv2.IMREAD_COLOR)


@pytest.mark.parametrize("quality", [None, 40])
def test_the_tracker_says_when_the_videos_colours_look_compressed(quality: int | None) -> None:
    camera = paper_camera()
    shape = ArmShape()
    up, fore = np.array([0.1, -0.2, -1.0]), np.array([1.0, -0.3, 0.1])
    joints = joint_positions(shape, ArmPose(up / np.linalg.norm(up), fore / np.linalg.norm(fore)))
    # a textured wall: a codec keeps the noise of its luminance but not of its chroma (a flat
    # wall at quality 40 loses both, and says nothing)
    rng = np.random.default_rng(1)
    texture = rng.normal(0.0, 12.0, (camera.height, camera.width, 1))
    wall = np.clip(np.array([120, 150, 180]) + texture, 0, 255).astype(np.uint8)
    wall = cv2.GaussianBlur(wall, (0, 0), 1.0)
    person = painted_arm(camera, shape, joints, wall, ((160, 70, 40), (120, 150, 210)))
    frames = noisy([wall] * 40 + [person] * 3, 2)
    if quality is not None:
        frames = [_jpeg(f, quality) for f in frames]
    setup = Setup(camera, shape, StartPose(40, tuple(joints.elbow), tuple(joints.hand)))
    tracker = Tracker(setup)
    results = [tracker.process(f, i / 30.0, i) for i, f in enumerate(frames)]
    assert tracker.background is not None
    assert tracker.background.chroma_compressed == (quality is not None)
    said = ["looks compressed" in r.reason for r in results]
    # on the first frame after the learning frames, and on no other
    assert said == [quality is not None and i == 40 for i in range(len(results))]
    assert results[40].status == "tracking"
