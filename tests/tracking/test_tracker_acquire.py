"""Finding the arm with no start pose: the global search of ``tracking/acquire.py``."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pytest
from painted import painted_arm

from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.eval.bench import score_track, track_sequence
from armtrack.geometry.arm import ArmPose, ArmShape, joint_positions
from armtrack.io.setup import StartPose, paper_camera
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.acquire import mirror_poses, propose_poses, sphere_directions, tip_poses
from armtrack.tracking.tracker import Tracker, TrackerOptions, image_scale
from armtrack.vision.sampling import PyramidLevel, blur_level


def test_a_setup_without_a_start_pose_finds_the_arm_by_itself() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seconds=2.0, speed=1.0 / 3.0, seed=1))
    # the same sequence, but the setup says only when the person is in view, not where the arm is
    seq.setup = seq.setup.with_start(StartPose(seq.setup.background_frames))
    run = track_sequence(seq)
    first = seq.setup.background_frames
    assert run.results[first].status == "tracking"
    assert run.results[first].reason.startswith("found the arm")
    ev = score_track(seq, run.results)
    # measured 2.0 cm RMS and 100 % within 10 cm on this sequence
    assert ev.tracked_share >= 0.95
    assert ev.hand_rms_m <= 0.05


def test_mirror_poses_project_alike() -> None:
    camera = paper_camera()
    shape = ArmShape()
    up = np.array([0.2, -0.3, -0.93])
    fore = np.array([0.9, 0.1, 0.3])
    pose = ArmPose(up / np.linalg.norm(up), fore / np.linalg.norm(fore))
    poses = mirror_poses(camera, shape, pose)
    assert 2 <= len(poses) <= 4
    ref = joint_positions(shape, pose)
    uv_ref, _ = camera.project(np.stack([ref.elbow, ref.hand]))
    for p in poses:
        j = joint_positions(shape, p)
        uv, _ = camera.project(np.stack([j.elbow, j.hand]))
        np.testing.assert_allclose(uv, uv_ref, atol=1e-6)  # the same joint images
        assert abs(np.linalg.norm(j.hand - j.elbow) - shape.hand_reach) < 1e-9
    # and they are different poses in depth
    hands = np.array([joint_positions(shape, p).hand for p in poses])
    assert np.ptp(hands[:, 0]) > 0.05


def test_sphere_directions_are_unit_and_even() -> None:
    d = sphere_directions(600)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert abs(d.mean(axis=0)).max() < 0.01
    # nearest-neighbour angles are about the lattice spacing everywhere (no holes at the poles)
    cos = d @ d.T
    np.fill_diagonal(cos, -1.0)
    nearest = np.degrees(np.arccos(cos.max(axis=1)))
    assert nearest.max() < 2.0 * np.median(nearest)


def test_tip_poses_put_the_tip_on_its_ray_at_the_forearms_reach() -> None:
    camera = paper_camera()
    shape = ArmShape()
    up = np.array([0.1, -0.2, -0.97])
    fore = np.array([0.8, -0.1, 0.4])
    pose = ArmPose(up / np.linalg.norm(up), fore / np.linalg.norm(fore))
    joints = joint_positions(shape, pose)
    tip_uv, _ = camera.project(joints.hand[None, :])
    poses = tip_poses(camera, shape, pose.upper_dir, tip_uv[0])
    assert len(poses) == 2  # toward and away from the camera
    for p in poses:
        j = joint_positions(shape, p)
        uv, _ = camera.project(j.hand[None, :])
        np.testing.assert_allclose(uv[0], tip_uv[0], atol=1e-6)
        np.testing.assert_allclose(j.elbow, joints.elbow, atol=1e-12)
        assert abs(np.linalg.norm(j.hand - j.elbow) - shape.hand_reach) < 1e-9
    # one of them is the pose itself, the other its mirror image in depth
    gaps = sorted(float(np.linalg.norm(p.fore_dir - pose.fore_dir)) for p in poses)
    assert gaps[0] < 1e-9 and gaps[1] > 0.3


def test_tip_poses_beyond_reach_point_at_the_ray() -> None:
    camera = paper_camera()
    shape = ArmShape()
    up = np.array([0.0, 0.0, -1.0])
    elbow = shape.shoulder_world + shape.upper_arm_length * up
    # a pixel far above the shoulder: its ray passes well beyond the forearm's reach
    far = np.array([0.0, -0.2, 0.6])
    uv, _ = camera.project(far[None, :])
    poses = tip_poses(camera, shape, up, uv[0])
    assert len(poses) == 1
    ray = camera.rays_world(uv)[0]
    nearest = camera.position + float(ray @ (elbow - camera.position)) * ray
    want = (nearest - elbow) / np.linalg.norm(nearest - elbow)
    np.testing.assert_allclose(poses[0].fore_dir, want, atol=1e-9)


def test_a_track_that_keeps_failing_is_searched_for_before_it_is_lost() -> None:
    # the arm jumps to another pose (a cut): the old estimate explains little of the image
    cut_s = 2.3
    seq = make_sequence(SynthOptions(motion="reach", seconds=3.5, speed=1.0 / 3.0, seed=5, cut_at=cut_s))
    cut = seq.motion_start_frame + int(round(cut_s * seq.opts.fps))
    images = [seq.render(i) for i in range(len(seq))]  # rendered once for both runs

    def frames_to_recover(options: TrackerOptions) -> int:
        run = track_sequence(seq, options, images=images)
        err = [
            np.inf if r.hand_world is None else float(np.linalg.norm(r.hand_world - seq.truth.hand[i]))
            for i, r in enumerate(run.results)
        ]
        before = slice(seq.setup.background_frames, cut - 1)
        assert max(err[before]) < 0.07  # tracked up to the cut
        # and no search ran while the outline agreed
        assert not any("search" in r.stage_ms for r in run.results[before])
        back = [i - cut for i in range(cut, len(err) - 5) if max(err[i : i + 5]) < 0.10]
        assert back, "the arm was not found again"
        return back[0]

    # measured: 1 frame with the search while tracking; 6 when it waits for the loss, which
    # is declared after lose_frames (6) bad frames
    early = frames_to_recover(TrackerOptions())
    late = frames_to_recover(TrackerOptions(redetect_support=None))
    assert early <= 3
    assert late >= TrackerOptions().lose_frames


@pytest.mark.parametrize(
    ("options", "scale"), [({}, 1.0), ({"camera_distance": 2.0}, 0.65), ({"width": 1280}, 2.0)]
)
def test_the_image_scale_is_the_arms_size_against_the_default_cameras(options: dict, scale: float) -> None:
    setup = make_sequence(SynthOptions(seconds=0.1, **options)).setup
    assert image_scale(setup.camera, setup.arm.shoulder_world) == scale


def test_a_farther_camera_searches_with_blurs_the_arms_size() -> None:
    # the arm held out from a torso of its own colour, seen from 2 m: in the default camera's
    # coarse blur (6.7 px) the thinner image of the arm scores below bands inside the torso that
    # touch its edge; the blur scaled to the arm's image (4.4 px) finds it
    setup = make_sequence(SynthOptions(seconds=0.1, camera_distance=2.0)).setup
    cam, shape = setup.camera, setup.arm
    up = np.array([0.3, -0.95, -0.1])
    fo = np.array([0.2, -0.1, 1.0])
    joints = joint_positions(shape, ArmPose(up / np.linalg.norm(up), fo / np.linalg.norm(fo)))
    torso = np.array([[0.0, 0.02, 0.05], [0.0, 0.38, 0.05], [0.0, 0.38, -0.6], [0.0, 0.02, -0.6]])
    torso[:, 1] *= -shape.side_sign
    uv, _ = cam.project(torso + shape.shoulder_world)
    image = np.zeros((cam.height, cam.width, 3), np.uint8)
    cv2.fillPoly(image, [np.round(uv).astype(np.int32)], (255, 255, 255))
    image = painted_arm(cam, shape, joints, image, ((255, 255, 255), (255, 255, 255)))
    mask = (image[..., 0] > 0).astype(np.uint8)

    def best_elbow_error(options: TrackerOptions) -> float:
        coarse = blur_level(mask, Tracker(setup, options).pyramid[0])
        proposals = propose_poses(cam, shape, coarse, coarse, limits=options.body)
        return float(np.linalg.norm(joint_positions(shape, proposals[0][1]).elbow - joints.elbow))

    # measured 3.2 cm and 56.5 cm
    assert best_elbow_error(TrackerOptions()) < 0.05
    assert best_elbow_error(TrackerOptions(scale_to_image=False)) > 0.2


def test_fixed_levels_keeps_the_blurs_whatever_the_image() -> None:
    parser = argparse.ArgumentParser()
    add_tracker_arguments(parser)
    assert tracker_options_from_args(parser.parse_args([])).scale_to_image
    options = tracker_options_from_args(parser.parse_args(["--fixed-levels"]))
    setup = make_sequence(SynthOptions(seconds=0.1, camera_distance=2.0)).setup
    assert Tracker(setup, options).pyramid == tuple(PyramidLevel(f) for f in options.levels)
    assert Tracker(setup, TrackerOptions()).pyramid != Tracker(setup, options).pyramid
