"""A limb's width is no depth cue: an arm held still stays still where its forearm runs out of view."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pytest

from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.errors import UserError
from armtrack.geometry.arm import joint_positions, pose_from_positions
from armtrack.geometry.outline import cone_outline
from armtrack.geometry.setup import Setup, StartPose
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.tracker import Tracker, TrackerOptions

WALL, SLEEVE, SKIN = (150, 160, 170), (160, 70, 40), (120, 150, 210)


def _held_still_hand_error(options: TrackerOptions) -> float:
    """Hand-tip error after 40 frames of an arm held still, its forearm square to the line of
    sight running out of the image's bottom (the hand tip unseen), painted as the model's cones
    with a hand beyond the wrist (the traffic clip's start pose, where the track once drifted)."""
    setup = make_sequence(SynthOptions(seconds=0.1)).setup
    camera, shape = setup.camera, setup.arm
    pose = pose_from_positions(shape, np.array([0.084, -0.114, -0.264]), np.array([0.444, -0.192, -0.501]))
    joints = joint_positions(shape, pose)
    empty = np.full((camera.height, camera.width, 3), WALL, np.uint8)
    person = empty.copy()
    fore = shape.forearm_diameter
    for start, end, diameters, colour in (
        (joints.shoulder, joints.elbow, shape.upper_arm_diameter, SLEEVE),
        (joints.elbow, joints.wrist, fore, SKIN),
        (joints.wrist, joints.hand, (fore[1], 0.8 * fore[1]), SKIN),
    ):
        radii = (diameters[0] / 2, diameters[1] / 2)
        outline = cone_outline(camera, start, end, *radii, edge_points=16, cap_points=8)
        cv2.fillPoly(person, [np.round(outline.polygon() * 4).astype(np.int32)], colour, shift=2)
    hand_uv, _ = camera.project(joints.hand[None])
    assert hand_uv[0, 1] > camera.height  # the hand tip is below the image
    rng = np.random.default_rng(0)
    frames = [
        np.clip(f.astype(np.int16) + rng.integers(-2, 3, f.shape), 0, 255).astype(np.uint8)
        for f in [empty] * 40 + [person] * 40
    ]
    tracker = Tracker(Setup(camera, shape, StartPose(40, tuple(joints.elbow), tuple(joints.hand))), options)
    results = [tracker.process(f, i / 30.0, i) for i, f in enumerate(frames)]
    last = results[-1]
    assert last.status == "tracking" and last.hand_world is not None
    return float(np.linalg.norm(last.hand_world - joints.hand))


def test_a_still_arm_with_its_hand_out_of_view_is_not_moved_in_depth_by_its_edges() -> None:
    # read as the cone's width, the edges pull the forearm 15 cm along the line of sight within
    # a second (the nearer a limb, the wider its image); with each station's widening an unknown,
    # the estimate stays (measured 0.5 cm and 15.1 cm)
    assert _held_still_hand_error(TrackerOptions()) < 0.02
    assert _held_still_hand_error(TrackerOptions(station_width_std_px=None)) > 0.08


def test_limb_profile_sets_the_departure_and_zero_is_exact_cones() -> None:
    parser = argparse.ArgumentParser()
    add_tracker_arguments(parser)

    def departure(*argv: str) -> float | None:
        return tracker_options_from_args(parser.parse_args(list(argv))).station_width_std_px

    assert departure() == 1.0
    assert departure("--limb-profile", "2.5") == 2.5
    assert departure("--limb-profile", "0") is None
    with pytest.raises(UserError, match="--limb-profile"):
        departure("--limb-profile", "-1")
