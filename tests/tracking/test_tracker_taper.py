"""A limb that tapers more than the model's cone must not be explained by tilting it in depth."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from armtrack.estimation.measurements import limb_polygons
from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.geometry.setup import Setup, StartPose
from armtrack.io.setup import paper_camera
from armtrack.tracking.tracker import Tracker, TrackerOptions


def _hand_error_after_holding_still(options: TrackerOptions) -> float:
    camera = paper_camera()
    shape = ArmShape()
    # the person's forearm is a quarter thinner at the wrist than the setup says
    drawn = replace(shape, forearm_diameter=(shape.forearm_diameter[0], 0.75 * shape.forearm_diameter[1]))
    up = np.array([0.1, -0.25, -0.96])
    fore = np.array([0.75, -0.3, -0.2])
    joints = joint_positions(shape, ArmPose(up / np.linalg.norm(up), fore / np.linalg.norm(fore)))
    empty = np.full((camera.height, camera.width, 3), (90, 110, 120), np.uint8)
    arm = empty.copy()
    for poly, colour in zip(
        limb_polygons(camera, drawn, joints), [(150, 60, 40), (120, 150, 210)], strict=True
    ):
        assert poly is not None
        cv2.fillPoly(arm, [np.round(poly * 4).astype(np.int32)], colour, shift=2)
    rng = np.random.default_rng(0)
    setup = Setup(camera, shape, StartPose(40, tuple(joints.elbow), tuple(joints.hand)))
    tracker = Tracker(setup, options)
    for i in range(100):
        frame = empty if i < 40 else arm
        noisy = np.clip(frame.astype(np.int16) + rng.integers(-3, 4, frame.shape), 0, 255).astype(np.uint8)
        result = tracker.process(noisy, i / 30.0, i)
    assert result.status == "tracking" and result.hand_world is not None
    return float(np.linalg.norm(result.hand_world - joints.hand))


def test_a_forearm_thinner_at_the_wrist_stays_in_place() -> None:
    # measured 0.7 cm with the taper free in the state, 5.6 cm with it held at zero (the
    # default; the forearm tilts away from the camera until perspective thins its far end as
    # much as the image shows)
    assert _hand_error_after_holding_still(TrackerOptions(taper_std_px=(1.0, 1.0))) < 0.02
    assert _hand_error_after_holding_still(TrackerOptions()) > 0.03
