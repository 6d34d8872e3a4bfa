"""The setup a user would measure: the true one off by known amounts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armtrack.eval.bench import track_sequence
from armtrack.eval.setup_error import SetupError, misstate
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.setup import Setup, StartPose
from armtrack.io.setup import paper_camera
from armtrack.synth.sequence import SynthOptions, make_sequence


def _setup(distortion: tuple[float, ...] = (-0.12, 0.03, 0.0, 0.0, 0.0)) -> Setup:
    shape = ArmShape()
    camera = paper_camera(target_world=(0.0, 0.0, 0.0), distortion=distortion)
    return Setup(camera, shape, StartPose(frame=40, elbow=(0.05, -0.1, -0.28), hand=(0.28, -0.05, -0.4)))


def test_no_error_states_the_true_setup() -> None:
    true = _setup()
    stated = misstate(true, SetupError())
    assert stated.arm == true.arm
    cam, ref = stated.camera, true.camera
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (ref.fx, ref.fy, ref.cx, ref.cy)
    np.testing.assert_array_equal(cam.world2cam, ref.world2cam)
    np.testing.assert_array_equal(cam.position, ref.position)
    np.testing.assert_array_equal(cam.distortion, ref.distortion)
    assert (cam.width, cam.height, cam.fps) == (ref.width, ref.height, ref.fps)
    assert stated.start is true.start
    assert stated.path == true.path


def test_each_error_moves_what_it_names_by_its_amount() -> None:
    true = _setup()
    stated = misstate(
        true,
        SetupError(
            shoulder_m=(0.03, 0.0, -0.01),
            lengths_m=(0.02, -0.01, 0.005),
            diameter_scale=1.2,
            focal_scale=1.03,
        ),
    )
    arm, ref = stated.arm, true.arm
    np.testing.assert_allclose(arm.shoulder_world, ref.shoulder_world + [0.03, 0.0, -0.01])
    assert arm.upper_arm_length == pytest.approx(ref.upper_arm_length + 0.02)
    assert arm.forearm_length == pytest.approx(ref.forearm_length - 0.01)
    assert arm.hand_length == pytest.approx(ref.hand_length + 0.005)
    np.testing.assert_allclose(arm.upper_arm_diameter, np.array(ref.upper_arm_diameter) * 1.2)
    np.testing.assert_allclose(arm.forearm_diameter, np.array(ref.forearm_diameter) * 1.2)
    assert arm.side == ref.side
    assert stated.camera.fx == pytest.approx(true.camera.fx * 1.03)
    assert stated.camera.fy == pytest.approx(true.camera.fy * 1.03)
    assert stated.camera.cx == true.camera.cx


def test_a_turned_camera_images_the_scene_to_one_side_by_the_angle() -> None:
    true = _setup(distortion=(0.0, 0.0, 0.0, 0.0, 0.0))  # a pinhole, for the closed form
    stated = misstate(true, SetupError(yaw_deg=2.0))
    rot = stated.camera.world2cam
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    # the point the true camera images at its centre images fx tan(2 degrees) to one side, at
    # the same height
    on_axis = true.camera.position + 1.5 * true.camera.optical_axis_world
    uv_true, _ = true.camera.project(on_axis[None, :])
    uv_stated, _ = stated.camera.project(on_axis[None, :])
    shift = uv_stated[0] - uv_true[0]
    assert shift[0] == pytest.approx(-true.camera.fx * math.tan(math.radians(2.0)), rel=1e-6)
    assert shift[1] == pytest.approx(0.0, abs=1e-9)


def test_a_length_that_would_vanish_is_refused() -> None:
    with pytest.raises(ValueError, match="lengths"):
        misstate(_setup(), SetupError(lengths_m=(0.0, -0.3, 0.0)))
    with pytest.raises(ValueError, match="scales"):
        SetupError(focal_scale=0.0)
    with pytest.raises(ValueError, match="3 values"):
        SetupError(shoulder_m=(0.0, 0.03))  # type: ignore[arg-type]


def test_the_tracker_is_told_the_stated_setup() -> None:
    opts = SynthOptions(motion="reach", seconds=1.0, speed=1.0 / 3.0, seed=1, hold_s=0.2)
    seq = make_sequence(opts)
    stated = misstate(seq.setup, SetupError(shoulder_m=(0.0, 0.0, -0.03), lengths_m=(0.02, 0.0, 0.0)))
    first = seq.setup.background_frames
    results = track_sequence(seq, setup=stated).results[first : first + 5]
    assert [r.status for r in results] == ["tracking"] * 5
    for r in results:
        assert r.elbow_world is not None
        # the model's elbow lies the stated upper arm's length from the stated shoulder
        length = stated.arm.upper_arm_length
        assert length == pytest.approx(seq.setup.arm.upper_arm_length + 0.02)
        reach = float(np.linalg.norm(r.elbow_world - stated.arm.shoulder_world))
        assert reach == pytest.approx(length, abs=1e-9)
        from_true = float(np.linalg.norm(r.elbow_world - seq.setup.arm.shoulder_world))
        assert from_true != pytest.approx(length, abs=1e-3)
