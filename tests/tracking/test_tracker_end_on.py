"""A forearm predicted end-on to the camera, where the image shows it across the line of sight:
the hand-tip search around the elbow finds the tip, and the track the forearm."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from painted import noisy, painted_arm

from armtrack.estimation import measurements
from armtrack.estimation.measurements import search_tip_around
from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.geometry.setup import Setup, StartPose
from armtrack.io.setup import paper_camera
from armtrack.tracking.tracker import Tracker, TrackerOptions
from armtrack.vision.sampling import blur_level

SLEEVE = (160, 70, 40)  # BGR
SKIN = (120, 150, 210)
ELBOW = np.array([100.0, 120.0])


def _unit(v: list[float]) -> np.ndarray:
    a = np.array(v)
    return a / np.linalg.norm(a)


def _arm_mask(*, upper_to_border: bool) -> np.ndarray:
    """A forearm 16 px wide from the elbow straight up, ending 70 px above it; an upper arm
    from the elbow to the left, ending in view or running out of it."""
    m = np.zeros((200, 200), np.uint8)
    cv2.rectangle(m, (92, 50), (107, 127), 1, thickness=-1)
    cv2.rectangle(m, (0 if upper_to_border else 40, 112), (100, 127), 1, thickness=-1)
    return m


def test_the_tip_around_the_elbow_is_the_blobs_farthest_end_clear_of_the_upper_arm() -> None:
    toward_shoulder = np.array([-1.0, 0.0])
    level = blur_level(_arm_mask(upper_to_border=True))
    found = search_tip_around(level, ELBOW, toward_shoulder, start_px=8.0, reach_px=110.0)
    assert found is not None
    # the mask falls through 0.5 half a pixel beyond the rectangle's top row
    np.testing.assert_allclose(found, [100.0, 49.5], atol=2.0)
    # cast back along the upper arm too, a ray runs out of the image inside the blob: the end
    # found up the forearm is then a side, not the tip, and the search gives none
    assert (
        search_tip_around(level, ELBOW, toward_shoulder, start_px=8.0, reach_px=110.0, clear_deg=0.0) is None
    )
    # the upper arm ending in view (at 60 px) is not the farthest end either way
    level = blur_level(_arm_mask(upper_to_border=False))
    found = search_tip_around(level, ELBOW, toward_shoulder, start_px=8.0, reach_px=110.0, clear_deg=0.0)
    assert found is not None and abs(found[1] - 49.5) < 2.0


@pytest.mark.parametrize("shoulder_deg", [0.0, 100.0, 270.0, 355.0])
def test_the_rays_around_the_elbow_are_listed_round_the_circle(
    monkeypatch: pytest.MonkeyPatch, shoulder_deg: float
) -> None:
    # blob_end joins the blob across rays next to each other in its list: they must be next to
    # each other on the circle (11.25 degrees apart), not the two flanking the cleared arc
    seen: list[np.ndarray] = []
    monkeypatch.setattr(measurements, "blob_end", lambda level, origin, dirs, *a, **k: seen.append(dirs))
    toward = np.array([np.cos(np.radians(shoulder_deg)), np.sin(np.radians(shoulder_deg))])
    level = blur_level(_arm_mask(upper_to_border=True))
    search_tip_around(level, ELBOW, toward, start_px=8.0, reach_px=110.0)
    (dirs,) = seen
    assert 20 <= len(dirs) < 32
    steps = np.degrees(np.arccos(np.clip(np.sum(dirs[1:] * dirs[:-1], axis=1), -1.0, 1.0)))
    np.testing.assert_allclose(steps, 360.0 / 32, atol=1e-9)


def _scene() -> tuple[Setup, list[np.ndarray], np.ndarray]:
    """Empty frames, then the arm held still: the upper arm hanging, the forearm out to the side
    and up, across the line of sight. The start pose points the forearm at the camera."""
    camera = paper_camera()
    shape = ArmShape()
    upper = _unit([0.05, -0.25, -1.0])
    truth = joint_positions(shape, ArmPose(upper, _unit([0.0, -1.0, 0.6])))
    end_on = joint_positions(shape, ArmPose(upper, _unit(list(camera.position - truth.elbow))))
    empty = np.full((camera.height, camera.width, 3), (90, 110, 120), np.uint8)
    person = painted_arm(camera, shape, truth, empty, (SLEEVE, SKIN))
    frames = noisy([empty] * 40 + [person] * 12, 3)
    setup = Setup(camera, shape, StartPose(40, tuple(end_on.elbow), tuple(end_on.hand)))
    return setup, frames, truth.hand


def _hand_error(options: TrackerOptions) -> float:
    setup, frames, hand = _scene()
    tracker = Tracker(setup, options)
    result = None
    for i, f in enumerate(frames):
        result = tracker.process(f, i / 30.0, i)
    assert result is not None and result.hand_world is not None
    return float(np.linalg.norm(result.hand_world - hand))


def test_a_forearm_predicted_end_on_is_found_across_the_line_of_sight() -> None:
    # the body is learned from the start pose, which is wrong here: it would take the forearm
    # for body. Without the search around the elbow the estimate stays end-on inside the blob,
    # where the flat mask pulls it nowhere (measured: 0.52 m off after 12 frames). With it, the
    # tip is found on the first frame and the forearm that reaches it taken: 0.05 m off, as
    # from the true start pose (the drawn hand is no part of the model's cone)
    with_search = _hand_error(TrackerOptions(body_mask=False))
    without = _hand_error(TrackerOptions(body_mask=False, end_on_ratio=None))
    assert with_search < 0.08
    assert without > 0.3
