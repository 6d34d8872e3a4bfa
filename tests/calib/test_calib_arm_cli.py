"""`armtrack calibrate arm` end to end on a rendered clip of the routine, and its one-line errors."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from armtrack.cli.main import main
from armtrack.io.setup import load_setup, save_setup


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first three held poses of the routine (out to the side, raised, forward and out), small."""
    folder = tmp_path_factory.mktemp("routine") / "clip"
    argv = ["synth", str(folder), "--motion", "calibrate", "--speed", "0.5", "--seconds", "9"]
    assert main([*argv, "--width", "320", "--height", "240", "--no-video", "--quiet"]) == 0
    return folder


def _shoulder_in_camera(setup_path: Path) -> np.ndarray:
    """The shoulder in the camera's own axes (the camera's rotation is not fitted)."""
    setup = load_setup(setup_path)
    return setup.camera.world2cam @ (setup.arm.shoulder_world - setup.camera.position)


def test_calibrate_arm_moves_a_low_shoulder_up(
    clip: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    truth = load_setup(clip / "setup.toml")
    told_path, out = tmp_path / "told.toml", tmp_path / "calibrated.toml"
    save_setup(replace(truth, arm=replace(truth.arm, shoulder=(0.0, 0.0, -0.03)), path=None), told_path)
    argv = ["calibrate", "arm", str(clip), "--setup", str(told_path), "--out", str(out)]
    rc = main([*argv, "--rounds", "1", "--views", "6", "--json"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    summary = json.loads(captured.out)
    assert len(summary["frames"]) == 6 and summary["tracked_share"][0] > 0.9
    calibrated = load_setup(out)
    assert calibrated.arm.shoulder == (0.0, 0.0, 0.0)
    truth_cam = _shoulder_in_camera(clip / "setup.toml")
    ray = truth_cam / np.linalg.norm(truth_cam)
    before = _shoulder_in_camera(told_path) - truth_cam
    after = _shoulder_in_camera(out) - truth_cam
    assert np.linalg.norm(before) == pytest.approx(0.03)
    # across the line of sight the image places the shoulder; along it, the outline's size
    across_before = np.linalg.norm(before - (before @ ray) * ray)
    across_after = np.linalg.norm(after - (after @ ray) * ray)
    assert across_before > 0.025 and across_after < 0.01, (across_before, across_after)
    assert abs(after @ ray) < 0.04, after @ ray
    assert abs(summary["depth_move_m"]) < 0.05  # no warning of lengths off
    ((overlap_before, overlap_after),) = summary["agreement_per_round"]
    assert overlap_after > overlap_before


def test_calibrate_arm_refuses_bad_input(
    clip: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    setup = clip / "setup.toml"
    out = tmp_path / "x.toml"
    cases = [
        (["--views", "2"], "at least 3"),
        (["--views", "0"], "--views: at least 3 held poses are needed, got 0"),
        (["--rounds", "0"], "--rounds"),
        (["--fps", "-30"], "--fps must be positive"),
    ]
    for extra, message in cases:
        assert main(["calibrate", "arm", str(clip), "--setup", str(setup), "--out", str(out), *extra]) == 2
        assert message in capsys.readouterr().err
    wrong = load_setup(setup)
    wrong_path = tmp_path / "wrong.toml"
    save_setup(replace(wrong, camera=replace(wrong.camera, width=640, height=480), path=None), wrong_path)
    assert main(["calibrate", "arm", str(clip), "--setup", str(wrong_path), "--out", str(out)]) == 2
    assert "320x240" in capsys.readouterr().err
    assert main(["calibrate", "arm", str(tmp_path / "none"), "--setup", str(setup), "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
    # a clip that is all background for the setup: nothing tracked, nothing held
    late = tmp_path / "late.toml"
    base = load_setup(setup)
    assert base.start is not None
    save_setup(replace(base, start=replace(base.start, frame=10_000), path=None), late)
    assert (
        main(["calibrate", "arm", str(clip), "--setup", str(late), "--out", str(out), "--rounds", "1"]) == 2
    )
    assert "only 0 held, tracked frames" in capsys.readouterr().err
    assert not out.exists()
