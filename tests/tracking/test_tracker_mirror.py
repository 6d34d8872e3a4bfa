"""The mirror check: a track on a mirror image in depth of the true pose (the same joint images)
is taken back to the true pose where, both refined alike, the true pose explains clearly more of
the image (``TrackerOptions.mirror_every``, off by default; ``--mirror-check N``)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import numpy as np

from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.estimation.dynamics import N_ANGLES
from armtrack.estimation.filter import Gaussian
from armtrack.geometry.arm import (
    ArmChart,
    ArmPose,
    angles_from_pose,
    joint_positions,
    pose_from_angles,
    pose_from_positions,
)
from armtrack.synth.sequence import Sequence, SynthOptions, make_sequence
from armtrack.tracking.acquire import mirror_poses
from armtrack.tracking.result import FrameResult
from armtrack.tracking.tracker import Tracker, TrackerOptions, _jumped_limbs
from armtrack.tracking.uncertainty import branch_depths


def _track_from_mirror(options: TrackerOptions) -> list[tuple[FrameResult, float]]:
    """Results and hand errors over 10 frames of a reach at the paper's pace, tracked from frame
    115 on from a mirror image of the true pose there: both limbs tilted the other way in depth
    (of the two with the elbow mirrored, the one whose hand is nearer the truth's, 0.32 m off).
    Until the nineteenth session this was frame 85, where the true pose explained 7 more contour
    points than the mirror image; with the shadow test that keeps more of the arm, the check does
    not find the truth clearly better there and leaves the track, and at frame 115 the truth
    explains 5 more. The checks below run with exact cones (``station_width_std_px=None``): with
    the limbs' profiles marginalised (the default since the twenty-fourth session) the track on
    the mirror image fits it better (20 contour points agree rather than 17) and the truth, refined,
    explains 21, not clearly more, so the check keeps the mirror image here."""
    seq = make_sequence(SynthOptions(motion="reach", seconds=3.0, speed=1.0 / 3.0, seed=1))
    tracker = Tracker(seq.setup, options)
    start = 115
    for i in range(seq.setup.background_frames + 1):
        tracker.process(seq.render(i), i / 30.0, i)
    arm, truth = seq.setup.arm, seq.truth
    pose = pose_from_positions(arm, truth.elbow[start], truth.hand[start])
    mirrors = [joint_positions(arm, m) for m in mirror_poses(seq.setup.camera, arm, pose)]
    elbow_mirrored = [j for j in mirrors if float(np.linalg.norm(j.elbow - truth.elbow[start])) > 0.1]
    far = min(elbow_mirrored, key=lambda j: float(np.linalg.norm(j.hand - truth.hand[start])))
    tracker.start_at(far.elbow, far.hand)
    return _tracked(tracker, seq, range(start, start + 10))


def _tracked(
    tracker: Tracker, seq: Sequence, frames: range, before: Callable[[int], None] | None = None
) -> list[tuple[FrameResult, float]]:
    """Each frame's result and hand error (inf without an estimate); ``before(i)`` is called
    before frame ``i`` is tracked."""
    out = []
    for i in frames:
        if before is not None:
            before(i)
        r = tracker.process(seq.render(i), i / 30.0, i)
        error = (
            float("inf") if r.hand_world is None else float(np.linalg.norm(r.hand_world - seq.truth.hand[i]))
        )
        out.append((r, error))
    return out


def test_a_track_on_the_mirror_image_is_taken_back_at_the_first_check() -> None:
    results = _track_from_mirror(TrackerOptions(mirror_every=8, station_width_std_px=None))
    # seven frames on the mirror image, tracked as if nothing were wrong (measured 0.32-0.33 m off)
    assert all(e > 0.3 and r.reason == "" for r, e in results[:7])
    # the first check, on the eighth frame, takes the true pose (measured 1-2 cm off from then on)
    assert results[7][0].reason.startswith("took the mirror image")
    assert all(e < 0.05 for _, e in results[7:])


def test_without_the_check_the_mirror_image_stays_longer() -> None:
    assert TrackerOptions().mirror_every is None  # off by default
    results = _track_from_mirror(TrackerOptions())
    # past the frame where the check takes the truth back, the track stays on the mirror image
    # (the periodic search for a better pose found the truth at the ninth frame, measured)
    assert all(e > 0.3 and r.status == "tracking" and r.reason == "" for r, e in results[:8])


def test_a_switch_on_a_frame_that_agrees_poorly_reports_both() -> None:
    # every frame counts as agreeing poorly (lose_support above 1; lose_frames keeps the status):
    # the reason gives the poor agreement first, then the switch, which it used to drop
    results = _track_from_mirror(
        TrackerOptions(mirror_every=8, lose_support=1.01, lose_frames=100, station_width_std_px=None)
    )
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
    assert tracker_options_from_args(parser.parse_args([])).jump_check_m == TrackerOptions().jump_check_m
    assert tracker_options_from_args(parser.parse_args(["--no-jump-check"])).jump_check_m is None


def _track_through_a_jump(
    options: TrackerOptions, jump_at: int = 88, refined: list[tuple[float, float]] | None = None
) -> list[tuple[FrameResult, float]]:
    """Results and hand errors over 6 frames of the same reach, tracked from the true pose at
    frame 85, where on frame ``jump_at`` the update itself is made to end on the mirror image in
    depth with both limbs tilted the other way (0.33 m off), as a fast arm's pyramid walk
    sometimes ends on another branch. ``refined`` collects the branches (the signs of the limbs'
    depths) of the poses refined on that frame."""
    seq = make_sequence(SynthOptions(motion="reach", seconds=3.0, speed=1.0 / 3.0, seed=1))
    tracker = Tracker(seq.setup, options)
    for i in range(seq.setup.background_frames + 1):
        tracker.process(seq.render(i), i / 30.0, i)
    start = 85
    tracker.start_at(seq.truth.elbow[start], seq.truth.hand[start])
    camera, arm = seq.setup.camera, seq.setup.arm
    update = tracker._iterate
    frame = [start]

    def jumping(
        chart: ArmChart, prior: Gaussian, geom: object, levels: object, end_on: object = None
    ) -> tuple:
        post, meas, geom_last, t_meas = update(chart, prior, geom, levels, end_on)  # type: ignore[arg-type]
        if frame[0] == jump_at and geom is not None and post is not None:  # the frame's own update
            pose = pose_from_angles(chart, post.mean[:N_ANGLES])[0]
            depths = np.array(branch_depths(camera, joint_positions(arm, pose)))
            (mirror,) = [
                m
                for m in mirror_poses(camera, arm, pose)
                if np.all(np.array(branch_depths(camera, joint_positions(arm, m))) * depths < 0)
            ]
            mean = post.mean.copy()
            mean[:N_ANGLES] = angles_from_pose(chart, mirror)
            post = Gaussian(mean, post.cov)
        return post, meas, geom_last, t_meas

    refine = tracker._refine

    def recording(pose: ArmPose, *args: Any, **kwargs: Any) -> Any:
        if refined is not None and frame[0] == jump_at:
            upper, fore = branch_depths(camera, joint_positions(arm, pose))
            refined.append((float(np.sign(upper)), float(np.sign(fore))))
        return refine(pose, *args, **kwargs)

    tracker._iterate = jumping  # type: ignore[method-assign]
    tracker._refine = recording  # type: ignore[method-assign]
    return _tracked(tracker, seq, range(start, start + 6), before=lambda i: frame.__setitem__(0, i))


def test_a_jump_of_the_update_to_the_mirror_image_is_taken_back_on_that_frame() -> None:
    assert TrackerOptions().jump_check_m is not None  # on by default
    refined: list[tuple[float, float]] = []
    results = _track_through_a_jump(TrackerOptions(), refined=refined)
    # refined on that frame: the estimate, and of its mirror images only the one with both limbs
    # back on their predicted branches (not those with one limb flipped)
    assert len(refined) == 2 and refined[1] == (-refined[0][0], -refined[0][1])
    assert all(e < 0.05 and r.reason == "" for r, e in results[:3])
    # both limbs taken across to the other branch: the mirror image on the predicted branches is
    # refined beside the estimate, and taken back on that frame, as it explains clearly more
    assert results[3][0].reason.startswith("took the mirror image") and "mirror" in results[3][0].stage_ms
    assert all(e < 0.05 for _, e in results[3:])
    # without the check the jump stays: the mirror image explains the image as well as the truth
    results = _track_through_a_jump(TrackerOptions(jump_check_m=None))
    assert all(e > 0.3 for _, e in results[3:])


def test_the_branch_depths_change_sign_with_the_mirror_images() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seconds=1.0, seed=1))
    camera, arm = seq.setup.camera, seq.setup.arm
    truth = joint_positions(arm, pose_from_positions(arm, seq.truth.elbow[-1], seq.truth.hand[-1]))
    upper, fore = branch_depths(camera, truth)
    assert min(abs(upper), abs(fore)) > 0.05
    mirrors = [
        joint_positions(arm, m)
        for m in mirror_poses(camera, arm, pose_from_positions(arm, truth.elbow, truth.hand))
    ]
    depths = [branch_depths(camera, m) for m in mirrors]
    # the four poses with the same joint images: each limb on either branch, as far from its
    # branch point (the upper arm's depth is the elbow's, so the same whichever way the forearm goes)
    assert sorted((np.sign(u), np.sign(f)) for u, f in depths) == sorted(
        (su * np.sign(upper), sf * np.sign(fore)) for su in (1, -1) for sf in (1, -1)
    )
    for u, _ in depths:
        assert abs(abs(u) - abs(upper)) < 1e-9
    # the depth is the elbow's from the midpoint of the two elbows on its ray, where they meet
    far = next(m for m in mirrors if float(np.linalg.norm(m.elbow - truth.elbow)) > 0.05)
    ray = (truth.elbow - camera.position) / np.linalg.norm(truth.elbow - camera.position)
    assert abs(float((truth.elbow - (truth.elbow + far.elbow) / 2) @ ray) - upper) < 1e-6
    # the update taking a limb across is a jump of that limb, signed as predicted; none otherwise
    for m, (u, f) in zip(mirrors, depths, strict=True):
        expected = {k: float(np.sign(d)) for k, (d, d_m) in enumerate(((upper, u), (fore, f))) if d * d_m < 0}
        assert _jumped_limbs(camera, truth, m, 0.01) == expected
        assert _jumped_limbs(camera, truth, m, 1.0) == {}
