"""Telling the tracker from outside: search afresh (the live views' key and button) and start at
a given pose (a program that knows the pose from elsewhere)."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.geometry.arm import joint_positions, pose_from_positions
from armtrack.io.setup import StartPose
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.acquire import mirror_poses
from armtrack.tracking.run import Frame, run_tracker
from armtrack.tracking.tracker import Tracker, TrackerOptions


def _hand_error(seq, result) -> float:  # type: ignore[no-untyped-def]
    if result.hand_world is None:
        return float("inf")
    return float(np.linalg.norm(result.hand_world - seq.truth.hand[result.frame]))


def _mirrored(seq, i: int):  # type: ignore[no-untyped-def]
    """The mirror image in depth of the true pose at frame ``i`` farthest from it: it images as
    the true pose does."""
    pose = pose_from_positions(seq.setup.arm, seq.truth.elbow[i], seq.truth.hand[i])
    mirrors = [joint_positions(seq.setup.arm, m) for m in mirror_poses(seq.setup.camera, seq.setup.arm, pose)]
    return max(mirrors, key=lambda j: float(np.linalg.norm(j.hand - seq.truth.hand[i])))


def test_a_pose_told_is_taken_and_a_search_finds_the_arm_again() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seconds=2.0, speed=1.0 / 3.0, seed=0))
    tracker = Tracker(seq.setup)
    first = seq.setup.background_frames
    for i in range(first + 10):
        result = tracker.process(seq.render(i), i / 30.0, i)
    assert _hand_error(seq, result) < 0.05
    assert tracker._track is not None
    colours, body = tracker._track.colours, tracker._body
    # told a wrong pose that images as the true one does: the tracker's own tests see nothing
    # wrong, frame after frame
    far = _mirrored(seq, first + 10)
    tracker.start_at(far.elbow, far.hand)
    for i in range(first + 10, first + 16):
        wrong = tracker.process(seq.render(i), i / 30.0, i)
        # measured 0.50 m off, reason "" (tracking normally)
        assert wrong.status == "tracking" and wrong.reason == "" and _hand_error(seq, wrong) > 0.3
    # told the true pose, it tracks from there at once
    i += 1
    tracker.start_at(seq.truth.elbow[i], seq.truth.hand[i])
    told = tracker.process(seq.render(i), i / 30.0, i)
    assert _hand_error(seq, told) < 0.02
    # the colour models and the body's place are those learned at the start
    assert tracker._track.colours is colours and tracker._body is body
    # on the mirror image again, asked to search: the next frame searches the whole frame and
    # finds the arm (the search may take a mirror image too where the tie is not broken: it did
    # on seed 2 with the shadow test of the eighteenth session, and on seeds 1, 3 and 4 with the
    # nineteenth's, whose mask keeps more of the arm)
    i += 1
    far = _mirrored(seq, i)
    tracker.start_at(far.elbow, far.hand)
    assert _hand_error(seq, tracker.process(seq.render(i), i / 30.0, i)) > 0.3
    tracker.request_search()
    i += 1
    found = tracker.process(seq.render(i), i / 30.0, i)
    assert found.status == "tracking" and found.reason.startswith("found the arm")
    assert _hand_error(seq, found) < 0.05  # measured 0.6 cm
    assert tracker._track.colours is colours and tracker._body is body


def test_a_pose_told_before_any_learns_the_colours_there() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seconds=1.0, speed=1.0 / 3.0, seed=1))
    first = seq.setup.background_frames
    # the setup says when the person is in view, not where the arm is
    seq.setup = seq.setup.with_start(StartPose(first))
    tracker = Tracker(seq.setup)
    for i in range(first):
        tracker.process(seq.render(i), i / 30.0, i)
    tracker.start_at(seq.truth.elbow[first], seq.truth.hand[first])
    result = tracker.process(seq.render(first), first / 30.0, first)
    assert result.status == "tracking" and result.reason == ""  # not found by a search: told
    assert _hand_error(seq, result) < 0.02
    assert tracker._track is not None and tracker._track.colours is not None and tracker._body is not None


def test_without_a_global_search_a_request_changes_nothing() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seconds=1.0, speed=1.0 / 3.0, seed=1))
    tracker = Tracker(seq.setup, TrackerOptions(acquire=None))
    first = seq.setup.background_frames
    for i in range(first + 3):
        tracker.process(seq.render(i), i / 30.0, i)
    tracker.request_search()
    i = first + 3
    after = tracker.process(seq.render(i), i / 30.0, i)
    assert after.status == "tracking" and _hand_error(seq, after) < 0.05


def test_start_at_wants_finite_positions() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seconds=1.0))
    tracker = Tracker(seq.setup)
    with pytest.raises(ValueError, match="finite"):
        tracker.start_at(np.array([0.1, np.nan, 0.0]), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        tracker.start_at(np.zeros(2), np.zeros(3))


def test_run_tracker_passes_a_search_request_on(monkeypatch: pytest.MonkeyPatch) -> None:
    seq = make_sequence(SynthOptions(motion="reach", seconds=1.0))
    tracker = Tracker(seq.setup)
    processed: list[int] = []
    process = tracker.process
    monkeypatch.setattr(tracker, "process", lambda img, t, i: processed.append(i) or process(img, t, i))
    calls: list[int] = []
    monkeypatch.setattr(tracker, "request_search", lambda: calls.append(processed[-1]))
    n = seq.setup.background_frames + 3
    frames = (Frame(i, i / 30.0, seq.render(i)) for i in range(n))
    # asked after the second frame: the request is passed on after that frame, before the next
    summary = run_tracker(tracker, frames, should_search=lambda: len(processed) == 2)
    assert summary.frames == n
    assert calls == [1]
