"""The mirror check: a track on a mirror image in depth of the true pose (the same joint images)
is taken back to the true pose where, both refined alike, the true pose explains clearly more of
the image (``TrackerOptions.mirror_every``, off by default; ``--mirror-check N``)."""

from __future__ import annotations

import argparse

import numpy as np

from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.geometry.arm import joint_positions, pose_from_positions
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.acquire import mirror_poses
from armtrack.tracking.result import FrameResult
from armtrack.tracking.tracker import Tracker, TrackerOptions


def _track_from_mirror(options: TrackerOptions) -> list[tuple[FrameResult, float]]:
    """Results and hand errors over 10 frames of a reach at the paper's pace, tracked from frame
    85 on from a mirror image of the true pose there: both limbs tilted the other way in depth
    (of the two with the elbow mirrored, the one whose hand is nearer the truth's, 0.33 m off).
    The other with the elbow mirrored the filter leaves by itself within three frames; the one
    with only the forearm mirrored (0.58 m off) explains the image as well as the truth and stays,
    with the check or without."""
    seq = make_sequence(SynthOptions(motion="reach", seconds=3.0, speed=1.0 / 3.0, seed=1))
    tracker = Tracker(seq.setup, options)
    start = 85
    for i in range(seq.setup.background_frames + 1):
        tracker.process(seq.render(i), i / 30.0, i)
    arm, truth = seq.setup.arm, seq.truth
    pose = pose_from_positions(arm, truth.elbow[start], truth.hand[start])
    mirrors = [joint_positions(arm, m) for m in mirror_poses(seq.setup.camera, arm, pose)]
    elbow_mirrored = [j for j in mirrors if float(np.linalg.norm(j.elbow - truth.elbow[start])) > 0.1]
    far = min(elbow_mirrored, key=lambda j: float(np.linalg.norm(j.hand - truth.hand[start])))
    tracker.start_at(far.elbow, far.hand)
    out = []
    for i in range(start, start + 10):
        r = tracker.process(seq.render(i), i / 30.0, i)
        error = (
            float("inf") if r.hand_world is None else float(np.linalg.norm(r.hand_world - seq.truth.hand[i]))
        )
        out.append((r, error))
    return out


def test_a_track_on_the_mirror_image_is_taken_back_at_the_first_check() -> None:
    results = _track_from_mirror(TrackerOptions(mirror_every=8))
    # seven frames on the mirror image, tracked as if nothing were wrong (measured 0.34-0.36 m off)
    assert all(e > 0.3 and r.reason == "" for r, e in results[:7])
    # the first check, on the eighth frame, takes the true pose (measured 1-2 cm off from then on)
    assert results[7][0].reason.startswith("took the mirror image")
    assert all(e < 0.05 for _, e in results[7:])


def test_without_the_check_the_mirror_image_stays() -> None:
    assert TrackerOptions().mirror_every is None  # off by default
    results = _track_from_mirror(TrackerOptions())
    assert all(e > 0.3 and r.status == "tracking" and r.reason == "" for r, e in results)


def test_a_switch_on_a_frame_that_agrees_poorly_reports_both() -> None:
    # every frame counts as agreeing poorly (lose_support above 1; lose_frames keeps the status):
    # the reason gives the poor agreement first, then the switch, which it used to drop
    results = _track_from_mirror(TrackerOptions(mirror_every=8, lose_support=1.01, lose_frames=100))
    assert all(r.status == "tracking" and r.reason.startswith("only ") for r, _ in results)
    problem, _, switch = results[7][0].reason.partition("; ")
    assert problem.endswith("agrees with the image") and switch.startswith("took the mirror image")
    assert all("; " not in r.reason for r, _ in results[:7])
    assert results[7][1] < 0.05


def test_the_command_line_sets_the_check() -> None:
    parser = argparse.ArgumentParser()
    add_tracker_arguments(parser)
    assert tracker_options_from_args(parser.parse_args([])).mirror_every is None
    assert tracker_options_from_args(parser.parse_args(["--mirror-check", "8"])).mirror_every == 8
    assert tracker_options_from_args(parser.parse_args(["--mirror-check", "0"])).mirror_every is None
