"""Motions: minimum-jerk reaches, speed scaling, the repeat protocol, retargeting, events."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from armtrack.synth.bvh import load_bvh
from armtrack.synth.motion import (
    CALIBRATION_POSES,
    MAX_FLEXION_RAD,
    MOCAP_EASE_S,
    PingPong,
    ease_in,
    joints_from_states,
    limit_flexion,
    minimum_jerk,
    reach_duration_s,
    retarget,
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


@pytest.mark.parametrize("motion", ["reach", "repeat", "wave", "calibrate"])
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


def test_calibration_routine_holds_poses_whose_upper_arm_points_different_ways() -> None:
    """The routine of ``armtrack calibrate arm``: each pose held still for 1.5 s, the upper arm
    out to the side, raised, forward, hanging..., all of the arm in view, and back to the start."""
    seq = make_sequence(SynthOptions(motion="calibrate", seconds=28.0, seed=4))
    tr = seq.truth
    hand = tr.hand[seq.motion_start_frame :]
    still = np.linalg.norm(np.diff(hand, axis=0), axis=1) < 1e-9
    starts = np.flatnonzero(still & ~np.concatenate([[False], still[:-1]]))
    ends = np.flatnonzero(still & ~np.concatenate([still[1:], [False]]))
    lengths = ends - starts + 1
    assert len(lengths) == len(CALIBRATION_POSES) + 1  # and back to the start pose, held at the end
    assert np.all(np.abs(lengths[:-1] - 45) <= 1)
    # the first is out to the arm's own side (a right arm's: toward -y), level
    first_wrist = tr.wrist[seq.motion_start_frame + starts[0]] - seq.setup.arm.shoulder_world
    assert first_wrist[1] < -0.45 and abs(first_wrist[2]) < 0.06
    upper = (tr.elbow - seq.setup.arm.shoulder_world)[seq.motion_start_frame + starts[:-1]] / 0.30
    angles = np.degrees(np.arccos(np.clip(upper @ upper.T, -1.0, 1.0)))[np.triu_indices(len(upper), 1)]
    assert angles.min() > 15.0 and angles.max() > 80.0
    np.testing.assert_allclose(hand[-1], tr.hand[seq.motion_start_frame], atol=1e-9)
    for pts in (tr.elbow, tr.hand):
        assert seq.setup.camera.in_image(pts).all()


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
    # b holds the clip's pose at 0.5 s; a, easing in from the clip's start, gets there after
    # 0.5 s + MOCAP_EASE_S / 2 = 0.7 s, frame 21 of the motion at 30 fps
    assert MOCAP_EASE_S == 0.4
    ka, kb = a.motion_start_frame + 21, b.motion_start_frame
    np.testing.assert_allclose(a.truth.hand[ka], b.truth.hand[kb], atol=1e-9)
    # after its ease a runs at the clip's rate: 0.2 s (6 frames) later it is 0.2 s further on
    c = make_sequence(
        SynthOptions(motion="mocap", bvh=MOCAP / "cmu_141_16_wave_hello.bvh", seconds=1.0, start_time=0.7)
    )
    np.testing.assert_allclose(a.truth.hand[ka + 6], c.truth.hand[c.motion_start_frame], atol=1e-9)
    assert np.linalg.norm(a.truth.hand[ka + 6] - a.truth.hand[ka]) > 0.05  # the hand did move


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


# ---------------------------------------------------------------------------- continuity
CLIPS = sorted(p.name for p in MOCAP.glob("*.bvh"))
#: Largest hand-tip speed (m/s, natural time) per clip at 30 fps with the setup's arm, about 15 %
#: above what the clip reaches. 13_26 directs traffic with vigorous waves: 7.0 m/s at the tip of
#: the setup's 0.44 m forearm and hand (4.8 m/s at the wrist; its own skeleton's hand, 0.26 m from
#: the elbow, reaches 5.5 m/s). The rest stay under 5 m/s. A bind-pose frame played as motion
#: gives 24-95 m/s and 141_16 at its header's 120 Hz 7.2 m/s.
HAND_SPEED_BOUND = {
    "cmu_02_05_punch_strike_ccrig.bvh": 3.1,
    "cmu_02_06_lift_arm_ccrig.bvh": 2.7,
    "cmu_02_10_wash_self_ccrig.bvh": 3.3,
    "cmu_13_26_direct_traffic_wave.bvh": 8.0,
    "cmu_13_29_jumping_jacks_twists.bvh": 5.2,
    "cmu_141_16_wave_hello.bvh": 4.2,
}


def _angle_steps(d: np.ndarray) -> np.ndarray:
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    return np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0))


@pytest.mark.parametrize(
    "opts",
    [
        dict(motion="reach"),
        dict(motion="repeat"),
        dict(motion="wave"),
        dict(motion="reach", cut_at=1.0, leave_at=2.0),
        dict(motion="mocap", bvh=MOCAP / "cmu_13_26_direct_traffic_wave.bvh"),
        dict(motion="mocap", bvh=MOCAP / "cmu_13_29_jumping_jacks_twists.bvh", start_time=3.0),
        dict(motion="mocap", bvh=MOCAP / "cmu_141_16_wave_hello.bvh"),
        dict(motion="mocap", bvh=MOCAP / "cmu_02_05_punch_strike_ccrig.bvh", start_time=9.9),
    ],
    ids=[
        "reach",
        "repeat",
        "wave",
        "events",
        "mocap-13_26",
        "mocap-13_29-at-3s",
        "mocap-141_16",
        "mocap-02_05",
    ],
)
@pytest.mark.parametrize("speed", [1.0, 1 / 3])
def test_held_start_pose_is_the_motion_pose_at_t0_and_the_handover_is_smooth(
    opts: dict[str, object], speed: float
) -> None:
    seq = make_sequence(SynthOptions(seconds=3.0, speed=speed, seed=0, **opts))  # type: ignore[arg-type]
    tr, k0 = seq.truth, seq.motion_start_frame
    assert (k0, seq.setup.start.frame) == (70, 40)  # type: ignore[union-attr]
    for joint in (tr.elbow, tr.wrist, tr.hand):
        np.testing.assert_array_equal(joint[40:k0], np.repeat(joint[k0 : k0 + 1], k0 - 40, axis=0))
    np.testing.assert_array_equal(seq.setup.start.hand, tr.hand[k0])  # type: ignore[union-attr]
    np.testing.assert_array_equal(seq.setup.start.elbow, tr.elbow[k0])  # type: ignore[union-attr]
    # the arm starts from rest: its first frame of motion moves the hand less than 2 mm (natural
    # time), where playing on at the clip's speed moved it up to 6 cm and a bind pose 80 cm
    first = np.linalg.norm(np.diff(tr.hand[k0 : k0 + 3], axis=0), axis=1)
    assert first[0] < 0.002 * speed
    assert first[1] < 0.01 * speed


@pytest.mark.parametrize("name", CLIPS)
def test_mocap_hand_speed_is_human_and_limbs_never_flip(name: str) -> None:
    rt = retarget(load_bvh(MOCAP / name), "right")
    duration = (len(rt.upper_dir) - 1) * rt.frame_time_s
    # the whole clip at natural speed, and through the turn at its end
    seq = make_sequence(
        SynthOptions(motion="mocap", bvh=MOCAP / name, seconds=duration + 1.0, background_frames=0, hold_s=0)
    )
    tr = seq.truth
    hand_speed = np.linalg.norm(np.diff(tr.hand, axis=0), axis=1) * 30.0
    bound = HAND_SPEED_BOUND[name]
    assert hand_speed.max() < bound
    assert hand_speed.max() > 0.4 * bound  # the bound is tight enough to mean something
    # no direction jumps: the elbow and the wrist (about the elbow) move no faster than the bound
    assert _angle_steps(tr.elbow).max() < bound / 30.0 / 0.30
    assert _angle_steps(tr.wrist - tr.elbow).max() < bound / 30.0 / 0.26
    flex = _flexion_deg(tr)
    assert flex.min() >= 0.0 and flex.max() <= math.degrees(MAX_FLEXION_RAD) + 1e-6


def test_ease_and_ping_pong_keep_clip_time_smooth() -> None:
    x = np.linspace(0.0, 2.0, 20001)
    e = ease_in(x, 0.4)
    v = np.gradient(e, x)
    assert e[0] == 0.0 and v[0] == pytest.approx(0.0, abs=1e-3)
    np.testing.assert_allclose(e[x >= 0.4], x[x >= 0.4] - 0.2, atol=1e-12)
    assert np.abs(np.diff(v)).max() < 1e-3  # the rate has no step
    pp = PingPong(duration_s=2.0, ease_s=0.4)
    p = np.linspace(0.0, 4 * pp.leg_s, 200001)
    c = pp.clip_time(p)
    assert c.min() == pytest.approx(0.0, abs=1e-12) and c.max() == pytest.approx(2.0, abs=1e-9)
    rate = np.gradient(c, p)
    assert np.abs(np.diff(rate)).max() < 1e-3 and np.abs(rate).max() == pytest.approx(1.0, abs=1e-6)
    for t in (0.0, 0.1, 1.0, 1.95):
        assert pp.clip_time(np.array([pp.play_time(t)]))[0] == pytest.approx(t, abs=1e-9)


def test_flexion_limit_is_exact_even_for_a_forearm_folded_onto_the_upper_arm() -> None:
    upper = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.6, 0.0, -0.8]])
    fore = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, 0.6, 0.8], [0.8, 0.0, 0.6]])
    out = limit_flexion(upper, fore)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    flex = np.degrees(np.arccos(np.clip(np.sum(upper * out, axis=1), -1.0, 1.0)))
    np.testing.assert_allclose(flex, [150.0, 150.0, 143.130102, 90.0], atol=1e-5)
    np.testing.assert_array_equal(out[2:], fore[2:])  # within the limit: untouched
