"""The shadow test turns itself off where it would take the arm's own pixels for shadow."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pytest
from painted import noisy, painted_arm

from armtrack.cli.tracker_options import (
    AUTO_SHADOW_ARM_SHARE,
    add_tracker_arguments,
    tracker_options_from_args,
)
from armtrack.errors import UserError
from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.geometry.setup import Setup, StartPose
from armtrack.io.setup import paper_camera
from armtrack.tracking.tracker import Tracker, TrackerOptions
from armtrack.vision.background import classify

WALL = (150, 150, 150)  # BGR: a grey wall


def _frames(sleeve: tuple[int, int, int], forearm: tuple[int, int, int]) -> tuple[Setup, list[np.ndarray]]:
    """Empty frames of a grey wall, then the arm held still before it, with a darker patch of
    the wall beside it (the arm's shadow: the wall's colour at 60 % of its light)."""
    camera = paper_camera()
    shape = ArmShape()
    up, fore = np.array([0.1, -0.2, -1.0]), np.array([1.0, -0.3, 0.1])
    joints = joint_positions(shape, ArmPose(up / np.linalg.norm(up), fore / np.linalg.norm(fore)))
    empty = np.full((camera.height, camera.width, 3), WALL, np.uint8)
    shadowed = empty.copy()
    cv2.rectangle(shadowed, (40, 300), (140, 400), tuple(int(0.6 * c) for c in WALL), -1)
    person = painted_arm(camera, shape, joints, shadowed, (sleeve, forearm))
    frames = noisy([empty] * 40 + [person] * 5, 2)
    return Setup(camera, shape, StartPose(40, tuple(joints.elbow), tuple(joints.hand))), frames


def _started(setup: Setup, frames: list[np.ndarray], options: TrackerOptions) -> Tracker:
    tracker = Tracker(setup, options)
    results = [tracker.process(f, i / 30.0, i) for i, f in enumerate(frames)]
    first = results[setup.background_frames]
    assert first.status == "tracking"
    off = tracker.background is not None and not tracker.background.options.shadow_suppression
    assert ("the shadow test is off" in first.reason) == off
    assert all("shadow" not in r.reason for r in results[setup.background_frames + 1 :])
    return tracker


def test_a_grey_arm_before_a_grey_wall_turns_the_shadow_test_off_and_a_coloured_one_keeps_it() -> None:
    grey_setup, grey = _frames((70, 70, 70), (95, 95, 95))  # dark grey shirt and sleeves
    coloured_setup, coloured = _frames((160, 70, 40), (120, 150, 210))  # blue sleeve, bare forearm
    auto = TrackerOptions(shadow_arm_share=AUTO_SHADOW_ARM_SHARE)
    tracker = _started(grey_setup, grey, auto)
    # the arm is darker than the wall at the wall's (lack of) colour: all of it passes for shadow
    assert tracker.shadow_share is not None and tracker.shadow_share > 0.9
    assert tracker.background is not None and not tracker.background.options.shadow_suppression
    told = _started(grey_setup, grey, TrackerOptions())  # the default: the test stays on
    assert told.shadow_share is None and told.background is not None
    assert told.background.options.shadow_suppression
    kept = _started(coloured_setup, coloured, auto)
    assert kept.shadow_share is not None and kept.shadow_share < 0.05
    assert kept.background is not None and kept.background.options.shadow_suppression
    # and the shadow beside the arm is still taken for background
    patch = (slice(310, 390), slice(50, 130))
    assert classify(kept.background, coloured[-1]).mask[patch].mean() < 0.01
    assert classify(tracker.background, grey[-1]).mask[patch].mean() > 0.99


def test_the_command_line_sets_the_shadow_test() -> None:
    parser = argparse.ArgumentParser()
    add_tracker_arguments(parser)

    def chosen(*args: str) -> tuple[bool, float | None]:
        options = tracker_options_from_args(parser.parse_args(list(args)))
        return options.background.shadow_suppression, options.shadow_arm_share

    assert chosen() == (True, None) == chosen("--shadows", "on")
    assert TrackerOptions().shadow_arm_share is None
    assert chosen("--shadows", "auto") == (True, AUTO_SHADOW_ARM_SHARE)
    assert chosen("--shadows", "off")[0] is False and chosen("--no-shadows")[0] is False

    def chroma(*args: str) -> float:
        return tracker_options_from_args(parser.parse_args(list(args))).background.shadow_chroma_rel

    assert chroma() == 0.04 and chroma("--shadow-chroma", "0.1") == 0.1
    with pytest.raises(UserError, match="shadow-chroma"):
        tracker_options_from_args(parser.parse_args(["--shadow-chroma", "-0.1"]))
