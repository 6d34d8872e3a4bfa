"""BVH parsing and forward kinematics on real CMU files and on a hand-made skeleton."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armtrack.errors import UserError
from armtrack.synth.bvh import bind_pose_frames, cmu_trial, forward_kinematics, load_bvh, parse_bvh

MOCAP = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Arm
  {
    OFFSET 0 2 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 3 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 0 0 0 0 0   0 0 0
1 0 0 90 0 0  0 90 0
"""


def test_tiny_skeleton_forward_kinematics_matches_hand_computation() -> None:
    clip = parse_bvh(TINY)
    assert clip.names == ("Hips", "Arm", "Arm_End")
    assert clip.n_frames == 2 and clip.frame_time_s == 0.5
    pts = forward_kinematics(clip)
    # frame 0: no rotation
    np.testing.assert_allclose(pts[0], [[1, 0, 0], [1, 2, 0], [4, 2, 0]], atol=1e-12)
    # frame 1: root turned 90 deg about z maps the offset (0, 2, 0) to (-2, 0, 0); the arm then
    # turns 90 deg about y, so its (3, 0, 0) becomes (0, 0, -3) before the root's z turn (unchanged)
    np.testing.assert_allclose(pts[1], [[1, 0, 0], [-1, 0, 0], [-1, 0, -3]], atol=1e-12)


def test_cmu_clip_has_its_joints_and_rigid_bones() -> None:
    clip = load_bvh(MOCAP / "cmu_141_16_wave_hello.bvh")
    assert clip.n_frames == 299
    # the header says 120 Hz, but the trial is 60 Hz motion (FRAME_TIME_FIXES)
    assert clip.frame_time_s == pytest.approx(1 / 60, rel=1e-9)
    for name in ("Hips", "Neck", "LeftArm", "RightArm", "RightForeArm", "RightHand", "RightHandIndex1"):
        assert clip.has(name)
    pts = forward_kinematics(clip)
    assert pts.shape == (299, len(clip.names), 3)
    for child in ("RightForeArm", "RightHand", "LeftForeArm"):
        j = clip.index(child)
        bone = np.linalg.norm(pts[:, j] - pts[:, clip.parents[j]], axis=1)
        assert np.ptp(bone) < 1e-9 * bone.mean()
        assert bone.mean() == pytest.approx(np.linalg.norm(clip.offsets[j]), rel=1e-9)
    # the arm moves: the right wrist travels more than a forearm length over the clip
    wrist = pts[:, clip.index("RightHand")]
    assert np.linalg.norm(wrist.max(axis=0) - wrist.min(axis=0)) > 3.6


def test_cc_rig_clip_parses() -> None:
    clip = load_bvh(MOCAP / "cmu_02_05_punch_strike_ccrig.bvh")
    assert clip.n_frames == 927
    assert clip.frame_time_s == pytest.approx(1 / 60, rel=1e-3)
    pts = forward_kinematics(clip, np.array([0, 500]))
    j = clip.index("CC_Base_R_Hand")
    fore = np.linalg.norm(pts[:, j] - pts[:, clip.index("CC_Base_R_Forearm")], axis=1)
    np.testing.assert_allclose(fore, fore[0], rtol=1e-9)


def test_bad_bvh_is_one_line_user_error(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="not a valid BVH file"):
        parse_bvh("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n")
    with pytest.raises(UserError, match="BVH file not found"):
        load_bvh(tmp_path / "missing.bvh")
    with pytest.raises(UserError, match="expected 2 frames"):
        parse_bvh(TINY.replace("1 0 0 90 0 0  0 90 0", ""))


def _rotation_channel(clip_names: tuple[str, ...], channels: tuple[tuple[str, ...], ...], joint: str) -> int:
    col = 0
    for name, ch in zip(clip_names, channels, strict=True):
        if name == joint:
            return col + len(ch) - 1  # the last listed rotation of the joint
        col += len(ch)
    raise KeyError(joint)


def test_header_frame_time_is_corrected_only_for_known_mislabelled_files(tmp_path: Path) -> None:
    path = MOCAP / "cmu_141_16_wave_hello.bvh"
    text = path.read_text()
    assert parse_bvh(text, path).frame_time_s == pytest.approx(1 / 120, rel=1e-3)  # what the file says
    clip = load_bvh(path)
    assert cmu_trial(path) == "141_16" and cmu_trial(MOCAP / "cmu_02_05_punch_strike_ccrig.bvh") == "02_05"
    # at 60 Hz the hand flaps at a human 2.4 Hz (4.8 Hz at the header's 120 Hz)
    col = _rotation_channel(clip.names, clip.channels, "RightHand")
    flap = clip.motion[40:240, col] - clip.motion[40:240, col].mean()
    freq = np.fft.rfftfreq(len(flap), clip.frame_time_s)[np.argmax(np.abs(np.fft.rfft(flap)))]
    assert 2.0 < freq < 2.8
    # an explicit rate wins; the same frames under another name keep their header
    assert load_bvh(path, fps=120.0).frame_time_s == pytest.approx(1 / 120, rel=1e-12)
    (tmp_path / "wave.bvh").write_text(text)
    assert load_bvh(tmp_path / "wave.bvh").frame_time_s == pytest.approx(1 / 120, rel=1e-3)
    assert load_bvh(MOCAP / "cmu_13_26_direct_traffic_wave.bvh").frame_time_s == pytest.approx(1 / 120, 1e-3)
    assert load_bvh(MOCAP / "cmu_02_05_punch_strike_ccrig.bvh").frame_time_s == pytest.approx(1 / 60, 1e-3)
    with pytest.raises(UserError, match="frame rate must be positive"):
        load_bvh(path, fps=0.0)


@pytest.mark.parametrize(
    ("name", "bind"),
    [
        ("cmu_13_26_direct_traffic_wave.bvh", 1),
        ("cmu_13_29_jumping_jacks_twists.bvh", 1),
        ("cmu_141_16_wave_hello.bvh", 0),
        ("cmu_02_05_punch_strike_ccrig.bvh", 0),
        ("cmu_02_06_lift_arm_ccrig.bvh", 0),
        ("cmu_02_10_wash_self_ccrig.bvh", 0),
    ],
)
def test_bind_pose_frame_of_cmu_conversions_is_found(name: str, bind: int) -> None:
    clip = load_bvh(MOCAP / name)
    assert bind_pose_frames(clip) == bind
    if bind:
        # the conversion's T-pose: the right forearm points straight out from the shoulder in frame 0
        pts = forward_kinematics(clip, np.array([0, 1]))
        sh, wr = pts[:, clip.index("RightArm")], pts[:, clip.index("RightHand")]
        assert abs((wr - sh)[0, 1]) < 0.2 * np.linalg.norm(wr - sh, axis=1)[0]  # horizontal
        assert abs((wr - sh)[1, 1]) > 0.5 * np.linalg.norm(wr - sh, axis=1)[1]  # then down (or up)
        assert bind_pose_frames(clip.frames_from(bind)) == 0


def test_tiny_clip_has_no_bind_pose() -> None:
    assert bind_pose_frames(parse_bvh(TINY)) == 0
