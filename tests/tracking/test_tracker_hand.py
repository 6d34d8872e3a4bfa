"""The hand's own colours: learned where the forearm is sleeved, and the tip found in them."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.estimation.measurements import MeasurementOptions, contour_geometry, search_tip
from armtrack.geometry.arm import ArmChart, pose_from_positions
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.tracker import Tracker, TrackerOptions
from armtrack.vision.background import classify
from armtrack.vision.colour import limb_mask
from armtrack.vision.sampling import PyramidLevel, blur_level

#: A reach whose hand comes to rest in front of the torso (x 0.29 m, y 0.01 m at frame 130).
REACH = dict(motion="reach", seed=3, seconds=4.0, speed=1 / 3, width=320, height=240)


def _started(sleeves: str, options: TrackerOptions | None = None) -> tuple[Tracker, object]:
    seq = make_sequence(SynthOptions(sleeves=sleeves, **REACH))  # type: ignore[arg-type]
    tracker = Tracker(seq.setup, options)
    for i in range(seq.motion_start_frame):
        tracker.process(seq.render(i), i / seq.opts.fps, i)
    return tracker, seq


@pytest.mark.parametrize("sleeves", ["short", "long"])
def test_the_hand_gets_colours_of_its_own_only_under_a_sleeve(sleeves: str) -> None:
    tracker, _ = _started(sleeves)
    assert (tracker._hand is not None) == (sleeves == "long")
    off, _ = _started(sleeves, TrackerOptions(hand_colours_below=None))
    assert off._hand is None


def test_a_bare_hand_before_a_shirt_of_the_sleeves_colour_has_its_tip_found() -> None:
    tracker, seq = _started("long")
    assert tracker._track is not None and tracker._track.colours is not None and tracker._hand is not None
    i = 130
    cam, arm, truth = seq.setup.camera, seq.setup.arm, seq.truth  # type: ignore[attr-defined]
    fg = classify(tracker.background, seq.render(i))  # type: ignore[arg-type, attr-defined]
    fore = blur_level(limb_mask(fg.ycc, fg.mask, tracker._track.colours[1]), PyramidLevel(1))
    hand = blur_level(limb_mask(fg.ycc, fg.mask, tracker._hand), PyramidLevel(1))
    geom = contour_geometry(
        cam,
        arm,
        ArmChart.at(pose_from_positions(arm, truth.elbow[i], truth.hand[i])),
        np.zeros(4),
        MeasurementOptions(),
    )
    assert tracker._body is not None and tracker._hand_body is not None
    fore_body, hand_body = tracker._body[1].limbs[1], tracker._hand_body[1].limbs[0]
    assert fore_body is not None and hand_body is not None
    tip_uv, _ = cam.project(truth.hand[i][None, :])
    # the sleeve and the shirt are one colour: the forearm's blob has no end there
    assert search_tip(geom, fore, body=fore_body[0]) is None
    found = search_tip(geom, hand, body=hand_body[0])
    assert found is not None and float(np.linalg.norm(found - tip_uv[0])) < 3.0
