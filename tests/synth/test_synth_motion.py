"""Motions: minimum-jerk reaches, speed scaling, the repeat protocol, retargeting, events."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from armtrack.synth.motion import (
    MAX_FLEXION_RAD,
    joints_from_states,
    minimum_jerk,
    reach_duration_s,
)
from armtrack.synth.sequence import SynthOptions, make_sequence

MOCAP = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"


def _lengths(truth: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = truth
    return (
        np.linalg.norm(t.elbow, axis=1),  # type: ignore[attr-defined]
        np.linalg.norm(t.wrist - t.elbow, axis=1),  # type: ignore[attr-defined]
        np.linalg.norm(t.hand - t.wrist, axis=1),  # type: ignore[attr-defined]
    )


def _flexion_deg(truth: object) -> np.ndarray:
    u = truth.elbow  # type: ignore[attr-defined]
    f = truth.wrist - truth.elbow  # type: ignore[attr-defined]
    cos = np.sum(u * f, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(f, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_minimum_jerk_profile_starts_and_ends_at_rest() -> None:
    s = np.linspace(0, 1, 10001)
    y = minimum_jerk(s)
    assert y[0] == 0.0 and y[-1] == pytest.approx(1.0, abs=1e-15)
    assert minimum_jerk(np.array([0.5]))[0] == pytest.approx(0.5)
    v = np.gradient(y, s)
    a = np.gradient(v, s)
    assert abs(v[0]) < 1e-6 and abs(v[-1]) < 1e-6
    assert abs(a[1]) < 1e-2 and abs(a[-2]) < 1e-2
    assert v.max() == pytest.approx(1.875, rel=1e-4)  # peak speed 15/8 of the mean
    assert reach_duration_s(0.0) == 0.45 and reach_duration_s(0.4) == pytest.approx(0.65)


def test_reach_segments_last_the_natural_duration_scaled_by_speed() -> None:
    for speed in (1.0, 1 / 3):
        seq = make_sequence(SynthOptions(motion="reach", seconds=4.0, speed=speed, seed=3))
        motion = seq.motion
        times = motion.times  # type: ignore[attr-defined]
        wrists = motion.wrist  # type: ignore[attr-defined]
        moving = np.flatnonzero(np.any(wrists[1:] != wrists[:-1], axis=1))
        assert len(moving) >= 2
        for k in moving:
            st = motion.states(np.array([times[k], times[k + 1]]))
            hand = joints_from_states(seq.setup.arm, st).hand
            travel = float(np.linalg.norm(hand[1] - hand[0]))
            assert travel > 0.1
            assert times[k + 1] - times[k] == pytest.approx(reach_duration_s(travel) / speed, rel=1e-9)
            # at rest at both ends of the reach, fastest in the middle
            eps = 1e-4
            ends = motion.states(np.array([times[k], times[k] + eps, times[k + 1] - eps, times[k + 1]]))
            h = joints_from_states(seq.setup.arm, ends).hand
            assert np.linalg.norm(h[1] - h[0]) / eps < 1e-3
            assert np.linalg.norm(h[3] - h[2]) / eps < 1e-3


def test_speed_one_third_traces_the_same_path_three_times_slower() -> None:
    fast = make_sequence(SynthOptions(motion="reach", seconds=3.0, speed=1.0, seed=5))
    slow = make_sequence(SynthOptions(motion="reach", seconds=9.0, speed=1 / 3, seed=5))
    t = np.linspace(0.0, 3.0, 37)
    a = joints_from_states(fast.setup.arm, fast.motion.states(t)).hand
    b = joints_from_states(slow.setup.arm, slow.motion.states(3.0 * t)).hand
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert np.ptp(a, axis=0).max() > 0.15  # the hand really moved


@pytest.mark.parametrize("motion", ["reach", "repeat", "wave"])
def test_motions_keep_limb_lengths_joint_limits_and_view(motion: str) -> None:
    seq = make_sequence(SynthOptions(motion=motion, seconds=8.0, seed=1))
    upper, fore, hand = _lengths(seq.truth)
    np.testing.assert_allclose(upper, 0.30, atol=1e-9)
    np.testing.assert_allclose(fore, 0.26, atol=1e-9)
    np.testing.assert_allclose(hand, 0.18, atol=1e-9)
    flex = _flexion_deg(seq.truth)
    assert flex.min() >= 0.0 and flex.max() <= math.degrees(MAX_FLEXION_RAD) + 1e-6
    uv, front = seq.setup.camera.project(seq.truth.hand)
    inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < 640) & (uv[:, 1] >= 0) & (uv[:, 1] < 480)
    assert inside.mean() > 0.95


def test_repeat_holds_each_of_four_marks_for_one_second_at_the_same_place() -> None:
    seq = make_sequence(SynthOptions(motion="repeat", seconds=16.0, seed=2))
    tr = seq.truth
    assert set(np.unique(tr.mark)) == {-1, 0, 1, 2, 3}
    assert np.all(tr.mark[: seq.motion_start_frame] == -1)
    # runs of equal marks, in order 0, 1, 2, 3, 0, ...
    held = tr.mark >= 0
    starts = np.flatnonzero(held & ~np.concatenate([[False], held[:-1]]))
    ends = np.flatnonzero(held & ~np.concatenate([held[1:], [False]]))
    order = tr.mark[starts]
    assert len(order) >= 6
    np.testing.assert_array_equal(order, np.arange(len(order)) % 4)
    full = ends[:-1] - starts[:-1] + 1  # the last hold may be cut by the end of the sequence
    assert np.all(np.abs(full - 30) <= 1)
    for k in range(4):
        pts = tr.hand[tr.mark == k]
        assert pts.std(axis=0).max() < 1e-12
    # the marks are spread out: at least 15 cm apart
    centres = np.array([tr.hand[tr.mark == k][0] for k in range(4)])
    gaps = np.linalg.norm(centres[:, None] - centres[None], axis=2)[np.triu_indices(4, 1)]
    assert gaps.min() > 0.15
    # the hand moves between holds
    moving = ~held[seq.motion_start_frame :]
    assert (
        np.linalg.norm(np.diff(tr.hand[seq.motion_start_frame :], axis=0), axis=1)[moving[:-1]].max() > 0.01
    )


@pytest.mark.parametrize(
    ("name", "raised"),
    [("cmu_141_16_wave_hello.bvh", True), ("cmu_02_10_wash_self_ccrig.bvh", False)],
)
def test_mocap_retargeting_keeps_setup_lengths(name: str, raised: bool) -> None:
    seq = make_sequence(SynthOptions(motion="mocap", bvh=MOCAP / name, seconds=2.0, seed=0))
    upper, fore, hand = _lengths(seq.truth)
    np.testing.assert_allclose(upper, 0.30, atol=1e-9)
    np.testing.assert_allclose(fore, 0.26, atol=1e-9)
    np.testing.assert_allclose(hand, 0.18, atol=1e-9)
    assert _flexion_deg(seq.truth).max() <= 150.0 + 1e-6
    tr = seq.truth
    assert np.ptp(tr.hand, axis=0).max() > 0.1
    # body frame, not the file's axes: a wave raises the right wrist above the shoulder, and the
    # right elbow stays on the person's right (negative y) in the wave
    if raised:
        assert tr.wrist[:, 2].max() > 0.15
        assert np.median(tr.elbow[:, 1]) < -0.05


def test_mocap_resamples_to_the_video_rate() -> None:
    a = make_sequence(SynthOptions(motion="mocap", bvh=MOCAP / "cmu_141_16_wave_hello.bvh", seconds=1.0))
    b = make_sequence(
        SynthOptions(motion="mocap", bvh=MOCAP / "cmu_141_16_wave_hello.bvh", seconds=1.0, start_time=0.5)
    )
    # 0.5 s into the clip is frame 15 of the motion at 30 fps
    ka, kb = a.motion_start_frame + 15, b.motion_start_frame
    np.testing.assert_allclose(a.truth.hand[ka], b.truth.hand[kb], atol=1e-9)


def test_cut_jumps_and_leave_exits_the_view() -> None:
    base = make_sequence(SynthOptions(motion="reach", seconds=6.0, seed=4))
    cut = make_sequence(SynthOptions(motion="reach", seconds=6.0, seed=4, cut_at=2.0))
    k = cut.motion_start_frame + 60
    step = np.linalg.norm(cut.truth.hand[k] - cut.truth.hand[k - 1])
    assert step > 0.2  # a jump, not a move: normal motion is < 10 cm per frame
    np.testing.assert_allclose(cut.truth.hand[: k - 1], base.truth.hand[: k - 1], atol=1e-12)
    leave = make_sequence(SynthOptions(motion="reach", seconds=6.0, seed=4, leave_at=2.0))
    uv, _ = leave.setup.camera.project(leave.truth.hand)
    out = uv[:, 1] > 480
    assert 25 <= out.sum() <= 60  # about a second (plus the way) below the image
    assert not out[-30:].any()  # and back
