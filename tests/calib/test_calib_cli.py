"""`armtrack calibrate` end to end on rendered images, and its one-line errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from calib_scenes import WEBCAM, PoseScene, RenderedView

from armtrack.calib.pose import rotation_angle_deg
from armtrack.cli.main import main
from armtrack.geometry.arm import ArmShape
from armtrack.io.setup import Setup, StartPose, load_setup, paper_camera, save_setup


@pytest.fixture(scope="module")
def image_dir(tmp_path_factory: pytest.TempPathFactory, intrinsic_views: list[RenderedView]) -> Path:
    folder = tmp_path_factory.mktemp("calib_images")
    for i, view in enumerate(intrinsic_views):
        assert cv2.imwrite(str(folder / f"view_{i:02d}.png"), view.image)
    return folder


@pytest.fixture(scope="module")
def paper_setup(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper camera's intrinsics with a wrong pose, a custom arm and a start pose."""
    folder = tmp_path_factory.mktemp("setup")
    cam = paper_camera(azimuth_deg=40.0, distance_m=2.0)
    arm = ArmShape(side="left", upper_arm_length=0.31)
    path = folder / "base.toml"
    save_setup(Setup(cam, arm, StartPose(12, (0.05, 0.1, -0.28), (0.28, 0.05, -0.4))), path)
    return path


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_intrinsics_from_images(image_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, yaml = tmp_path / "setup.toml", tmp_path / "cam.yaml"
    argv = ["calibrate", "intrinsics", "--images", str(image_dir), "--board", "9x6", "--square", "0.03"]
    rc, text, err = _run([*argv, "--out", str(out), "--yaml", str(yaml)], capsys)
    assert rc == 0, err
    assert "found in 12 of 12" in text and "RMS reprojection error: 0.0" in text
    assert "placeholder camera pose" in text
    assert text.count(" px\n") >= 12  # one line per view
    setup = load_setup(out)
    cam = setup.camera
    assert abs(cam.fx / WEBCAM.fx - 1) < 0.01 and abs(cam.fy / WEBCAM.fy - 1) < 0.01
    assert abs(cam.cx - WEBCAM.cx) < 3 and abs(cam.cy - WEBCAM.cy) < 3
    assert abs(cam.distortion[0] - WEBCAM.distortion[0]) < 0.03
    np.testing.assert_allclose(cam.position, paper_camera().position)
    assert setup.arm == ArmShape()
    fs = cv2.FileStorage(str(yaml), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("camera_matrix").mat(), cam.matrix, rtol=1e-9)
    assert int(fs.getNode("image_width").real()) == 640
    fs.release()


def test_intrinsics_keep_the_base_setup(
    image_dir: Path, paper_setup: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "setup.toml"
    argv = ["calibrate", "intrinsics", "--images", str(image_dir / "view_*.png"), "--board", "9x6"]
    rc, text, err = _run(
        [*argv, "--square", "0.03", "--every", "2", "--setup", str(paper_setup), "--out", str(out)], capsys
    )
    assert rc == 0, err
    assert "found in 6 of 6" in text
    base, new = load_setup(paper_setup), load_setup(out)
    assert new.arm == base.arm and new.start is not None and new.start.frame == 12
    np.testing.assert_allclose(new.camera.position, base.camera.position)
    np.testing.assert_allclose(new.camera.world2cam, base.camera.world2cam, atol=1e-12)
    assert abs(new.camera.fx / WEBCAM.fx - 1) < 0.01  # measured 0.1 % from 6 views


def test_intrinsics_from_a_video(
    intrinsic_views: list[RenderedView], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video = tmp_path / "board.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480), False)
    for view in intrinsic_views:
        writer.write(view.image)
    writer.release()
    out = tmp_path / "setup.toml"
    argv = ["calibrate", "intrinsics", "--video", str(video), "--board", "9x6", "--square", "0.03"]
    rc, text, err = _run([*argv, "--every", "1", "--max-views", "8", "--out", str(out)], capsys)
    assert rc == 0, err
    assert "calibrated from 8 views" in text
    cam = load_setup(out).camera
    assert cam.fps == 10.0
    assert abs(cam.fx / WEBCAM.fx - 1) < 0.015  # JPEG-compressed frames, 8 views


def test_pose_from_a_board_image(
    pose_scenes: dict[str, PoseScene], paper_setup: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = pose_scenes["paper"]
    image = tmp_path / "table.png"
    cv2.imwrite(str(image), scene.image)
    out, drawn = tmp_path / "posed.toml", tmp_path / "check.png"
    argv = ["calibrate", "pose", "--board-image", str(image), "--board", "9x6", "--square", "0.04"]
    argv += [
        "--board-origin",
        "0.30,0.16,-0.30",
        "--setup",
        str(paper_setup),
        "--out",
        str(out),
        "--draw",
        str(drawn),
    ]
    rc, text, err = _run(argv, capsys)
    assert rc == 0, err
    assert "distance 1.30" in text and "the shoulder appears at pixel (3" in text
    new = load_setup(out)
    assert np.linalg.norm(new.camera.position - scene.camera.position) < 0.01
    assert rotation_angle_deg(new.camera.world2cam, scene.camera.world2cam) < 0.5
    assert new.arm == load_setup(paper_setup).arm
    assert cv2.imread(str(drawn)).shape == (480, 640, 3)


def test_guided_pose_from_answers(
    paper_setup: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "guided.toml"
    argv = ["calibrate", "pose", "--guided", "--answers", "1.3,0.65,0,30,0", "--setup", str(paper_setup)]
    rc, text, err = _run([*argv, "--out", str(out)], capsys)
    assert rc == 0, err
    cam = load_setup(out).camera
    np.testing.assert_allclose(cam.position, [1.3, 0.0, 0.65])
    np.testing.assert_allclose(cam.optical_axis_world, [-np.cos(np.pi / 6), 0.0, -0.5], atol=1e-12)
    assert "30.0 deg down" in text


def test_guided_pose_from_stdin(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("1.0\n0.5\n\nlook\n"))
    out = tmp_path / "guided.toml"
    rc, text, err = _run(["calibrate", "pose", "--guided", "--out", str(out)], capsys)
    assert rc == 0, err
    assert "paper's intrinsics" in text
    cam = load_setup(out).camera
    np.testing.assert_allclose(cam.position, [1.0, 0.0, 0.5])
    np.testing.assert_allclose(
        cam.optical_axis_world, -cam.position / np.linalg.norm(cam.position), atol=1e-12
    )


@pytest.fixture(scope="module")
def blank_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("blank")
    rng = np.random.default_rng(3)
    for i in range(3):
        cv2.imwrite(str(folder / f"b{i}.png"), rng.integers(0, 255, (240, 320), dtype=np.uint8))
    return folder


BAD_CASES = {
    "no board": ("intrinsics --images {blank} --board 9x6 --square 0.03", "no 9x6 checkerboard"),
    "missing folder": ("intrinsics --images {tmp}/nope --board 9x6 --square 0.03", "neither"),
    "empty glob": ("intrinsics --images {tmp}/*.png --board 9x6 --square 0.03", "no image files"),
    "bad board": ("intrinsics --images {images} --board 9by6 --square 0.03", "COLSxROWS"),
    "square in mm": ("intrinsics --images {images} --board 9x6 --square 30", "metres"),
    "missing video": ("intrinsics --video {tmp}/v.mp4 --board 9x6 --square 0.03", "not found"),
    "missing base": (
        "intrinsics --images {images} --board 9x6 --square 0.03 --setup {tmp}/x.toml",
        "setup file not found",
    ),
    "wrong size": (
        "pose --board-image {blank}/b0.png --board 9x6 --square 0.04 --board-origin 0,0,0 --setup {setup}",
        "320x240 px but",
    ),
    "no board in pose image": (
        "pose --board-image {images}/view_00.png --board 7x5 --square 0.04 --board-origin 0,0,0 "
        "--setup {setup}",
        "no 7x5 checkerboard found",
    ),
    "missing pose image": (
        "pose --board-image {tmp}/x.png --board 9x6 --square 0.04 --board-origin 0,0,0 --setup {setup}",
        "not found",
    ),
    "bad origin": (
        "pose --board-image {images}/view_00.png --board 9x6 --square 0.04 --board-origin 0.3,0.1 "
        "--setup {setup}",
        "three numbers",
    ),
    "skewed axes": (
        "pose --board-image {images}/view_00.png --board 9x6 --square 0.04 --board-origin 0,0,0 "
        "--board-x 1,0,0 --board-y 1,1,0 --setup {setup}",
        "perpendicular",
    ),
    "no setup": (
        "pose --board-image {images}/view_00.png --board 9x6 --square 0.04 --board-origin 0,0,0",
        "needs --setup",
    ),
    "no origin": (
        "pose --board-image {images}/view_00.png --board 9x6 --square 0.04 --setup {setup}",
        "needs --board-origin",
    ),
    "bad answer": ("pose --guided --answers 1.3,up", "not a number: 'up'"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input_is_one_line_exit_2(
    case: str,
    image_dir: Path,
    blank_dir: Path,
    paper_setup: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    args, message = BAD_CASES[case]
    names = {"images": image_dir, "blank": blank_dir, "setup": paper_setup, "tmp": tmp_path}
    argv = ["calibrate", *[a.format(**names) for a in args.split()], "--out", str(tmp_path / "out.toml")]
    rc, _text, err = _run(argv, capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armtrack: ")
    assert message in lines[0]
    assert not (tmp_path / "out.toml").exists()


def test_calibrate_without_a_step_prints_help(capsys: pytest.CaptureFixture[str]) -> None:
    rc, _text, err = _run(["calibrate"], capsys)
    assert rc == 2 and "intrinsics" in err and "pose" in err
