"""The setup file: FORMATS.md's example, round trips, look_at, OpenCV intrinsics, bad values."""

from __future__ import annotations

import argparse
import copy
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import tomli_w

from armtrack.cli import main as cli_main
from armtrack.errors import SetupError, SetupWarning
from armtrack.geometry.arm import ArmShape
from armtrack.io.setup import Setup, StartPose, load_setup, paper_camera, save_setup, setup_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: The example of ../shared/FORMATS.md, verbatim.
FORMATS_EXAMPLE = textwrap.dedent(
    """\
    [camera]
    width = 640                 # pixels
    height = 480
    fx = 502.3                  # pixels
    fy = 502.3
    cx = 322.5                  # pixels; the centre of the top-left pixel is (0, 0)
    cy = 237.5
    distortion = [-0.12, 0.03, 0.0, 0.0, 0.0]   # OpenCV order k1, k2, p1, p2, k3 (4, 5 or 8 values)
    position = [1.1258, 0.0, 0.65]              # camera centre, world frame
    rotation = [[0.0, 1.0, 0.0],                # world-to-camera rotation, rows = camera axes
                [0.5, 0.0, -0.866],             # in world coordinates; camera axes are OpenCV's:
                [-0.866, 0.0, -0.5]]            # x right, y down, z forward (optical axis)
    fps = 30.0                                  # optional; the video's own rate is used if absent

    [arm]
    side = "right"                              # "right" or "left"
    shoulder = [0.0, 0.0, 0.0]                  # shoulder joint centre, world frame
    upper_arm_length = 0.30                     # shoulder to elbow
    forearm_length = 0.26                       # elbow to wrist
    hand_length = 0.18                          # wrist to hand tip, along the forearm axis
    upper_arm_diameter = [0.105, 0.080]         # at the shoulder end, at the elbow end
    forearm_diameter = [0.080, 0.056]           # at the elbow end, at the wrist end

    [start]                                     # optional where the tracker can find the arm itself
    frame = 40                                  # first frame with the person in view, holding this pose
    elbow = [0.05, -0.10, -0.28]                # elbow centre, world frame
    hand = [0.28, -0.05, -0.40]                 # hand tip, world frame
    """
)

FORMATS_ROTATION = np.array([[0.0, 1.0, 0.0], [0.5, 0.0, -0.866], [-0.866, 0.0, -0.5]])


def _example() -> dict[str, Any]:
    return tomllib.loads(FORMATS_EXAMPLE)


def _write(tmp_path: Path, data: dict[str, Any], name: str = "setup.toml") -> Path:
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


def test_load_formats_example(tmp_path: Path) -> None:
    path = tmp_path / "setup.toml"
    path.write_text(FORMATS_EXAMPLE, encoding="utf-8")
    setup = load_setup(path)
    cam = setup.camera
    assert (cam.width, cam.height) == (640, 480)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (502.3, 502.3, 322.5, 237.5)
    np.testing.assert_array_equal(cam.distortion, [-0.12, 0.03, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(cam.position, [1.1258, 0.0, 0.65])
    # the rotation as written (to its 3 decimals), made an exact rotation
    np.testing.assert_allclose(cam.world2cam, FORMATS_ROTATION, atol=1e-4)
    np.testing.assert_allclose(cam.world2cam @ cam.world2cam.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(cam.world2cam) == pytest.approx(1.0, abs=1e-14)
    assert cam.fps == 30.0
    arm = setup.arm
    assert arm.side == "right" and arm.side_sign == -1.0
    assert arm.shoulder == (0.0, 0.0, 0.0)
    assert (arm.upper_arm_length, arm.forearm_length, arm.hand_length) == (0.30, 0.26, 0.18)
    assert arm.upper_arm_diameter == (0.105, 0.080)
    assert arm.forearm_diameter == (0.080, 0.056)
    assert setup.start is not None and setup.start.has_pose
    assert setup.start.frame == 40 and setup.background_frames == 40
    assert setup.start.elbow == (0.05, -0.10, -0.28)
    assert setup.start.hand == (0.28, -0.05, -0.40)
    assert setup.path == path
    # the shoulder is seen near the principal point, 1.3 m away
    uv_px, in_front = cam.project(np.zeros((1, 3)))
    assert in_front[0]
    np.testing.assert_allclose(uv_px[0], [322.5, 237.5], atol=0.05)
    assert np.linalg.norm(cam.position) == pytest.approx(1.3, abs=1e-4)


def test_optional_parts_take_their_defaults(tmp_path: Path) -> None:
    data = _example()
    del data["start"], data["camera"]["fps"], data["camera"]["distortion"], data["arm"]["side"]
    del data["arm"]["shoulder"]
    setup = load_setup(_write(tmp_path, data))
    assert setup.start is None and setup.background_frames == 40
    assert setup.camera.fps is None
    np.testing.assert_array_equal(setup.camera.distortion, np.zeros(8))
    assert setup.arm.side == "right" and setup.arm.shoulder == (0.0, 0.0, 0.0)
    # a [start] with only the frame
    data["start"] = {"frame": 12}
    start = load_setup(_write(tmp_path, data)).start
    assert start is not None and start.frame == 12 and not start.has_pose


def _assert_same_setup(a: Setup, b: Setup) -> None:
    for name in ("width", "height", "fx", "fy", "cx", "cy", "fps"):
        assert getattr(a.camera, name) == getattr(b.camera, name), name
    for name in ("distortion", "position"):
        np.testing.assert_array_equal(getattr(a.camera, name), getattr(b.camera, name))
    np.testing.assert_allclose(a.camera.world2cam, b.camera.world2cam, atol=1e-15)
    assert a.arm == b.arm
    assert (a.start is None) == (b.start is None)
    if a.start is not None and b.start is not None:
        assert (a.start.frame, a.start.elbow, a.start.hand) == (b.start.frame, b.start.elbow, b.start.hand)


def test_save_load_round_trip(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text(FORMATS_EXAMPLE, encoding="utf-8")
    first = load_setup(tmp_path / "a.toml")
    save_setup(first, tmp_path / "b.toml")
    second = load_setup(tmp_path / "b.toml")
    _assert_same_setup(first, second)
    # the file written is FORMATS.md's layout: 5 distortion values, a rotation matrix
    written = tomllib.loads((tmp_path / "b.toml").read_text(encoding="utf-8"))
    assert written["camera"]["distortion"] == [-0.12, 0.03, 0.0, 0.0, 0.0]
    assert len(written["camera"]["rotation"]) == 3
    assert written["start"] == {"frame": 40, "elbow": [0.05, -0.10, -0.28], "hand": [0.28, -0.05, -0.40]}
    # another setup: 8 distortion values, a left arm, no fps, a start without a pose
    cam = paper_camera(distortion=(0.1, -0.02, 0.001, 0.002, 0.003, 0.04, -0.005, 0.006), fps=None)
    arm = ArmShape(side="left", shoulder=(0.01, 0.2, -0.03), upper_arm_length=0.31234567891234)
    third = Setup(cam, arm, StartPose(frame=7))
    save_setup(third, tmp_path / "c.toml")
    fourth = load_setup(tmp_path / "c.toml")
    _assert_same_setup(third, fourth)
    assert fourth.camera.distortion[7] == 0.006
    assert fourth.arm.upper_arm_length == 0.31234567891234


def test_look_at_and_up_in_place_of_rotation(tmp_path: Path) -> None:
    data = _example()
    del data["camera"]["rotation"]
    data["camera"]["look_at"] = [0.0, 0.0, 0.0]
    cam = load_setup(_write(tmp_path, data)).camera
    np.testing.assert_allclose(cam.world2cam, FORMATS_ROTATION, atol=1e-4)
    np.testing.assert_allclose(cam.world2cam[2], -cam.position / np.linalg.norm(cam.position), atol=1e-15)
    # an explicit up: a camera on the side of the person, image up along world +x
    data["camera"]["position"] = [0.0, -2.0, 0.0]
    data["camera"]["up"] = [1.0, 0.0, 0.0]
    cam = load_setup(_write(tmp_path, data)).camera
    np.testing.assert_allclose(
        cam.world2cam, [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], atol=1e-15
    )
    uv_px, _ = cam.project(np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]))
    assert uv_px[1, 1] < uv_px[0, 1] - 10.0  # +x is up in the image


def _write_opencv_yaml(path: Path, *, with_size: bool = True) -> None:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if with_size:
        fs.write("image_width", 800)
        fs.write("image_height", 600)
    fs.write("camera_matrix", np.array([[610.0, 0.0, 401.5], [0.0, 612.0, 299.25], [0.0, 0.0, 1.0]]))
    fs.write("distortion_coefficients", np.array([[-0.2, 0.05, 0.001, -0.002, 0.01]]))
    fs.release()


def test_intrinsics_from_opencv_yaml(tmp_path: Path) -> None:
    _write_opencv_yaml(tmp_path / "calib.yaml")
    data = _example()
    for key in ("width", "height", "fx", "fy", "cx", "cy", "distortion"):
        del data["camera"][key]
    data["camera"]["intrinsics"] = "calib.yaml"  # relative to the setup file
    other_dir = tmp_path / "elsewhere"
    other_dir.mkdir()
    cam = load_setup(_write(tmp_path, data)).camera
    assert (cam.width, cam.height) == (800, 600)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (610.0, 612.0, 401.5, 299.25)
    np.testing.assert_array_equal(cam.distortion, [-0.2, 0.05, 0.001, -0.002, 0.01, 0.0, 0.0, 0.0])
    # keys written in the setup take precedence over the file's
    data["camera"]["fx"] = 600.0
    data["camera"]["distortion"] = [0.0, 0.0, 0.0, 0.0]
    data["camera"]["width"] = 640
    cam = load_setup(_write(tmp_path, data)).camera
    assert (cam.fx, cam.fy, cam.width, cam.height) == (600.0, 612.0, 640, 600)
    np.testing.assert_array_equal(cam.distortion, np.zeros(8))
    # an absolute path works from anywhere
    data["camera"]["intrinsics"] = str(tmp_path / "calib.yaml")
    cam = load_setup(_write(other_dir, data)).camera
    assert cam.cx == 401.5
    # a file without the image size: the setup must give it
    _write_opencv_yaml(tmp_path / "nosize.yaml", with_size=False)
    data = _example()
    data["camera"]["intrinsics"] = "nosize.yaml"
    del data["camera"]["height"]
    with pytest.raises(SetupError, match=r"\[camera\] height is missing"):
        load_setup(_write(tmp_path, data))


def test_intrinsics_yaml_errors(tmp_path: Path) -> None:
    data = _example()
    data["camera"]["intrinsics"] = "absent.yaml"
    path = _write(tmp_path, data)
    with pytest.raises(SetupError) as err:
        load_setup(path)
    assert str(err.value).startswith(str(path)) and "absent.yaml" in str(err.value)
    assert "does not exist" in str(err.value)
    # a YAML file that is not a calibration
    fs = cv2.FileStorage(str(tmp_path / "other.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("something", 3)
    fs.release()
    data["camera"]["intrinsics"] = "other.yaml"
    with pytest.raises(SetupError, match="camera_matrix must be a 3x3 matrix, got None"):
        load_setup(_write(tmp_path, data))


def test_setup_from_dict_without_file() -> None:
    setup = setup_from_dict(_example())
    assert setup.path is None
    assert setup.camera.fx == 502.3
    with pytest.raises(SetupError, match=r"^<setup>: \[arm\] side must be"):
        bad = _example()
        bad["arm"]["side"] = "middle"
        setup_from_dict(bad)


# ---------------------------------------------------------------------------------- bad cases
def _set(section: str, key: str, value: Any) -> Any:
    def edit(data: dict[str, Any]) -> None:
        data[section][key] = value

    return edit


def _delete(section: str, key: str | None = None) -> Any:
    def edit(data: dict[str, Any]) -> None:
        if key is None:
            del data[section]
        else:
            del data[section][key]

    return edit


_ROT = FORMATS_ROTATION.tolist()

#: (id, edit of the example, section, key, expected, found) for each bad value
BAD_CASES = [
    (
        "missing key",
        _delete("arm", "forearm_length"),
        "arm",
        "forearm_length",
        "a positive number",
        "missing",
    ),
    ("missing fx", _delete("camera", "fx"), "camera", "fx", "a positive number", "missing"),
    ("string for a number", _set("camera", "fx", "502.3"), "camera", "fx", "a number", "'502.3'"),
    ("bool for a number", _set("arm", "hand_length", True), "arm", "hand_length", "a number", "True"),
    ("bool for an integer", _set("camera", "width", True), "camera", "width", "a whole number", "True"),
    ("float for an integer", _set("camera", "width", 640.5), "camera", "width", "a whole number", "640.5"),
    ("negative length", _set("arm", "forearm_length", -0.2), "arm", "forearm_length", "positive", "-0.2"),
    ("zero length", _set("arm", "upper_arm_length", 0.0), "arm", "upper_arm_length", "positive", "0.0"),
    (
        "negative diameter",
        _set("arm", "forearm_diameter", [0.08, -0.05]),
        "arm",
        "forearm_diameter",
        "positive numbers",
        "-0.05",
    ),
    ("negative fps", _set("camera", "fps", -30.0), "camera", "fps", "positive", "-30.0"),
    ("nan fx", _set("camera", "fx", float("nan")), "camera", "fx", "a number", "nan"),
    ("zero width", _set("camera", "width", 0), "camera", "width", "at least 1", "0"),
    ("negative frame", _set("start", "frame", -1), "start", "frame", "at least 0", "-1"),
    (
        "scaled rotation",
        _set("camera", "rotation", (2.0 * FORMATS_ROTATION).tolist()),
        "camera",
        "rotation",
        "orthonormal",
        "deviation 3",
    ),
    (
        "reflected rotation",
        _set("camera", "rotation", [_ROT[0], [-v for v in _ROT[1]], _ROT[2]]),
        "camera",
        "rotation",
        "determinant +1",
        "-1",
    ),
    ("2x3 rotation", _set("camera", "rotation", _ROT[:2]), "camera", "rotation", "3x3", "[[0.0, 1.0, 0.0]"),
    (
        "rotation of strings",
        _set("camera", "rotation", [["a", "b", "c"]] * 3),
        "camera",
        "rotation",
        "3x3 list of numbers",
        "'a'",
    ),
    (
        "nan in rotation",
        _set("camera", "rotation", [[float("nan"), 1.0, 0.0], _ROT[1], _ROT[2]]),
        "camera",
        "rotation",
        "finite",
        "NaN",
    ),
    (
        "3 distortion values",
        _set("camera", "distortion", [-0.1, 0.0, 0.0]),
        "camera",
        "distortion",
        "4 or 5 or 8",
        "3 values",
    ),
    (
        "6 distortion values",
        _set("camera", "distortion", [0.0] * 6),
        "camera",
        "distortion",
        "4 or 5 or 8",
        "6 values",
    ),
    (
        "short position",
        _set("camera", "position", [1.0, 0.0]),
        "camera",
        "position",
        "a list of 3 numbers",
        "2 values",
    ),
    ("no rotation", _delete("camera", "rotation"), "camera", "rotation", "look_at", "missing"),
    (
        "both rotation and look_at",
        _set("camera", "look_at", [0.0, 0.0, 0.0]),
        "camera",
        "look_at",
        "not both",
        "got both",
    ),
    ("side middle", _set("arm", "side", "middle"), "arm", "side", '"right" or "left"', "'middle'"),
    ("side as number", _set("arm", "side", 1), "arm", "side", "a string", "1"),
    ("elbow without hand", _delete("start", "hand"), "start", "hand", "both elbow and hand", "only elbow"),
    ("hand without elbow", _delete("start", "elbow"), "start", "elbow", "both elbow and hand", "only hand"),
    ("missing section", _delete("arm"), "arm", "", "section", "missing"),
    ("missing camera", _delete("camera"), "camera", "", "section", "missing"),
    ("section not a table", lambda d: d.update(arm=5), "arm", "", "a table", "5"),
]


@pytest.mark.parametrize(
    "edit, section, key, expected, found",
    [case[1:] for case in BAD_CASES],
    ids=[case[0] for case in BAD_CASES],
)
def test_bad_values_name_file_section_key_expected_and_found(
    tmp_path: Path, edit: Any, section: str, key: str, expected: str, found: str
) -> None:
    data = copy.deepcopy(_example())
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(SetupError) as err:
        load_setup(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    assert f"[{section}]" in message
    if key:
        assert f"] {key} " in message
    assert expected in message
    assert found in message
    assert len(message) < 250


def test_look_at_with_parallel_up_is_a_setup_error(tmp_path: Path) -> None:
    data = _example()
    del data["camera"]["rotation"]
    data["camera"]["position"] = [0.0, 0.0, 2.0]
    data["camera"]["look_at"] = [0.0, 0.0, 0.0]
    path = _write(tmp_path, data)
    with pytest.raises(SetupError, match=r"\[camera\] look_at/up: up must not be parallel"):
        load_setup(path)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere" / "setup.toml"
    with pytest.raises(SetupError) as err:
        load_setup(path)
    assert str(err.value) == f"{path}: setup file not found"


@pytest.mark.parametrize(
    "text, detail",
    [
        ("[camera\nwidth = 640\n", "at line 1"),
        ('[camera]\nwidth = "640\n', "Illegal character"),
        ("[camera]\nwidth = 640\nwidth = 641\n", "line 3"),
        (FORMATS_EXAMPLE.replace("fx = 502.3", "fx = 502,3"), "line 4"),
    ],
)
def test_invalid_toml(tmp_path: Path, text: str, detail: str) -> None:
    path = tmp_path / "setup.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SetupError) as err:
        load_setup(path)
    message = str(err.value)
    assert message.startswith(f"{path}: not valid TOML (")
    assert detail in message and "\n" not in message


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "setup.toml"
    path.write_bytes(b'[camera]\nname = "\xff\xfe"\n')
    with pytest.raises(SetupError, match="not valid TOML"):
        load_setup(path)


# ---------------------------------------------------------------------------------- the CLI
def _checking_parser() -> argparse.ArgumentParser:
    """A stand-in for the real parser: one command that loads a setup file."""
    parser = argparse.ArgumentParser(prog="armtrack")
    sub = parser.add_subparsers(dest="command")
    check = sub.add_parser("check-setup")
    check.add_argument("setup")
    check.set_defaults(func=lambda args: load_setup(args.setup) and 0)
    return parser


def test_cli_reports_setup_error_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _example()
    data["arm"]["forearm_length"] = -0.2
    path = _write(tmp_path, data)
    monkeypatch.setattr(cli_main, "build_parser", _checking_parser)
    status = cli_main.main(["check-setup", str(path)])
    captured = capsys.readouterr()
    assert status == 2
    assert captured.err == f"armtrack: {path}: [arm] forearm_length must be positive, got -0.2\n"
    assert captured.out == ""
    # a good file goes through
    (tmp_path / "good.toml").write_text(FORMATS_EXAMPLE, encoding="utf-8")
    assert cli_main.main(["check-setup", str(tmp_path / "good.toml")]) == 0


def test_cli_exit_status_and_no_traceback_in_a_real_process(tmp_path: Path) -> None:
    """The console script's own path: sys.exit(main()), stderr holds one line."""
    path = tmp_path / "broken.toml"
    path.write_text(FORMATS_EXAMPLE.replace("fx = 502.3", 'fx = "wide"'), encoding="utf-8")
    script = textwrap.dedent(
        """\
        import argparse, sys
        from armtrack.cli import main as m
        from armtrack.io.setup import load_setup

        def parser():
            p = argparse.ArgumentParser(prog="armtrack")
            sub = p.add_subparsers(dest="command")
            c = sub.add_parser("check-setup")
            c.add_argument("setup")
            c.set_defaults(func=lambda a: load_setup(a.setup) and 0)
            return p

        m.build_parser = parser
        sys.exit(m.main(sys.argv[1:]))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, "check-setup", str(path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert lines == [f"armtrack: {path}: [camera] fx must be a number, got 'wide'"]


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        (
            "elbow = [0.05, -0.10, -0.28]",
            "elbow = [0.0, 0.0, 0.005]",
            "[start] elbow must lie away from [arm] shoulder",
        ),
        (
            "hand = [0.28, -0.05, -0.40]",
            "hand = [0.05, -0.10, -0.27]",
            "[start] hand must lie away from [start] elbow",
        ),
    ],
)
def test_degenerate_start_pose_is_a_setup_error(tmp_path: Path, old: str, new: str, words: str) -> None:
    assert old in FORMATS_EXAMPLE
    path = tmp_path / "bad.toml"
    path.write_text(FORMATS_EXAMPLE.replace(old, new), encoding="utf-8")
    with pytest.raises(SetupError) as info:
        load_setup(path)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_unknown_tables_and_keys_are_warned_of_and_read_past(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A misspelt ``[strat]`` left the tracker to search for the arm without a word: each table
    or key a setup does not read is a warning naming it and the nearest known name, and the
    setup loads all the same (a file of other tools may carry more)."""
    data = _example()
    data["strat"] = data.pop("start")
    data["arm"]["hand_lenght"] = 0.2
    data["notes"] = {"who": "me"}
    path = _write(tmp_path, data)
    with pytest.warns(SetupWarning) as caught:
        setup = load_setup(path)
    lines = [str(w.message) for w in caught]
    assert lines == [
        f"{path}: unknown key [arm] hand_lenght is ignored (did you mean hand_length?)",
        f"{path}: unknown table [strat] is ignored (did you mean [start]?)",
        f"{path}: unknown table [notes] is ignored",
    ]
    assert setup.start is None and setup.arm.hand_length == 0.18
    # the FORMATS.md example draws no warning, nor the keys this project reads beyond it
    _write_opencv_yaml(tmp_path / "calib.yaml")
    beyond = _example()
    del beyond["camera"]["rotation"]
    beyond["camera"].update(look_at=[0.0, 0.0, 0.0], up=[0.0, 0.0, 1.0], intrinsics="calib.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_setup(_write(tmp_path, _example(), "plain.toml"))
        load_setup(_write(tmp_path, beyond, "beyond.toml"))
    # a key above every table
    loose = _example()
    loose["fps"] = 30.0
    with pytest.warns(SetupWarning, match="unknown key fps outside any table"):
        load_setup(_write(tmp_path, loose, "loose.toml"))
    # on the command line, one line each
    none = str(tmp_path / "none.csv")
    code = cli_main.main(["eval", none, "--setup", str(path), "--truth", none])
    assert code == 2
    err = capsys.readouterr().err
    assert f"armtrack: warning: {path}: unknown table [strat] is ignored" in err
