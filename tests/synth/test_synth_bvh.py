"""BVH parsing and forward kinematics on real CMU files and on a hand-made skeleton."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armtrack.errors import UserError
from armtrack.synth.bvh import forward_kinematics, load_bvh, parse_bvh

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
    assert clip.frame_time_s == pytest.approx(1 / 120, rel=1e-3)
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
