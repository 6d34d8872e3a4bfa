"""The rest of the body, learned at the start pose, gives no evidence for a limb of its colour."""

from __future__ import annotations

import cv2
import numpy as np

from armtrack.estimation.measurements import limb_polygons
from armtrack.geometry.arm import ArmPose, ArmShape, JointPositions, joint_positions
from armtrack.geometry.setup import Setup, StartPose
from armtrack.io.setup import paper_camera
from armtrack.tracking.tracker import Tracker, TrackerOptions

SLEEVE = (160, 70, 40)  # BGR: a blue shirt, sleeve and torso alike
SKIN = (120, 150, 210)


def _scene() -> tuple[Setup, list[np.ndarray], np.ndarray, np.ndarray]:
    """Empty frames, then a torso and the arm hanging beside it, held still; then the upper arm
    swings in front of the torso."""
    camera = paper_camera()
    shape = ArmShape()
    fore = np.array([1.0, -0.1, 0.1])

    def arm_at(y: float) -> JointPositions:
        up = np.array([0.05, y, -1.0])
        return joint_positions(shape, ArmPose(up / np.linalg.norm(up), fore / np.linalg.norm(fore)))

    joints = arm_at(-0.25)
    empty = np.full((camera.height, camera.width, 3), (90, 110, 120), np.uint8)
    torso_world = np.array(
        [[-0.05, 0.02, 0.05], [-0.05, 0.40, 0.05], [-0.05, 0.40, -0.6], [-0.05, 0.02, -0.6]]
    )
    torso_uv, _ = camera.project(torso_world)
    torso: np.ndarray = np.zeros(empty.shape[:2], np.uint8)
    cv2.fillPoly(torso, [np.round(torso_uv * 4).astype(np.int32)], 1, shift=2)
    arm: np.ndarray = np.zeros(empty.shape[:2], np.uint8)
    people = []
    for k, y in enumerate([-0.25] * 10 + list(np.linspace(-0.24, -0.05, 20))):
        person = empty.copy()
        person[torso > 0] = SLEEVE
        for poly, colour in zip(limb_polygons(camera, shape, arm_at(y)), (SLEEVE, SKIN), strict=True):
            assert poly is not None
            cv2.fillPoly(person, [np.round(poly * 4).astype(np.int32)], colour, shift=2)
            if k == 0:
                cv2.fillPoly(arm, [np.round(poly * 4).astype(np.int32)], 1, shift=2)
        people.append(person)
    rng = np.random.default_rng(0)
    frames = [
        np.clip(f.astype(np.int16) + rng.integers(-3, 4, f.shape), 0, 255).astype(np.uint8)
        for f in [empty] * 40 + people
    ]
    setup = Setup(camera, shape, StartPose(40, tuple(joints.elbow), tuple(joints.hand)))
    return setup, frames, torso & (1 - arm), arm


def test_the_body_is_learned_without_the_arm_and_its_samples_are_left_out() -> None:
    setup, frames, torso, arm = _scene()
    tracker = Tracker(setup, TrackerOptions())
    results = [tracker.process(f, i / 30.0, i) for i, f in enumerate(frames)]
    body = tracker._body_pixels
    assert body is not None
    held = results[49]
    # the torso is body (but for the band kept free around the arm), the arm is not
    assert body[torso > 0].mean() > 0.8
    assert body[arm > 0].max() == 0
    # held still beside the torso, the arm is tracked
    assert held.status == "tracking" and held.hand_world is not None
    assert np.linalg.norm(held.hand_world - np.array(setup.start.hand)) < 0.03  # type: ignore[union-attr]

    def on_body(samples: np.ndarray) -> int:
        return int(body[np.round(samples[:, 1]).astype(int), np.round(samples[:, 0]).astype(int)].sum())

    # once the upper arm is over the torso, its samples there are left out: without the body
    # mask 128 samples lie on the body over the 20 frames, with it 7 (forearm samples, whose
    # skin the torso cannot pass for, still count)
    assert all(r.status == "tracking" and len(r.samples_uv_px) > 40 for r in results[50:])
    with_mask = sum(on_body(r.samples_uv_px) for r in results[50:])
    plain = Tracker(setup, TrackerOptions(body_mask=False))
    without = sum(on_body(plain.process(f, i / 30.0, i).samples_uv_px) for i, f in enumerate(frames))
    assert without >= 60 and with_mask <= without / 8
