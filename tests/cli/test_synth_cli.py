"""`armtrack synth`: the command writes a sequence folder, and its options reach the renderer."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from armtrack.cli.main import main
from armtrack.io.track_csv import read_table

TINY = ["--seconds", "0.5", "--width", "96", "--height", "72", "--background-frames", "2", "--hold", "0.1"]


def _frames(folder: Path) -> list[np.ndarray]:
    return [cv2.imread(str(p)) for p in sorted((folder / "frames").glob("*.png"))]


def test_synth_writes_the_folder_and_other_arm_moving_changes_only_the_person(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    common = [*TINY, "--no-video", "--quiet", "--noise", "0", "--flicker", "0"]
    assert main(["synth", str(tmp_path / "still"), *common]) == 0
    assert main(["synth", str(tmp_path / "moving"), *common, "--other-arm", "moving"]) == 0
    capsys.readouterr()
    for name in ("still", "moving"):
        folder = tmp_path / name
        assert (folder / "setup.toml").is_file()
        truth = read_table(folder / "truth.csv")
        assert len(truth) == len(_frames(folder)) == 2 + 3 + 15
    still, moving = _frames(tmp_path / "still"), _frames(tmp_path / "moving")
    # the empty room is the same; with the person in, the other arm is elsewhere
    assert np.array_equal(still[0], moving[0])
    assert (np.abs(still[-1].astype(int) - moving[-1].astype(int)).sum(axis=2) > 30).sum() > 20
    # the tracked arm's truth does not depend on the other arm
    a, b = read_table(tmp_path / "still" / "truth.csv"), read_table(tmp_path / "moving" / "truth.csv")
    np.testing.assert_array_equal(a.joint("hand"), b.joint("hand"))


def test_synth_rejects_an_unknown_other_arm(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["synth", str(tmp_path / "x"), *TINY, "--other-arm", "waving"])
    assert "--other-arm" in capsys.readouterr().err


def test_synth_long_sleeves_reach_the_frames(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    common = [*TINY, "--no-video", "--quiet", "--noise", "0", "--flicker", "0"]
    assert main(["synth", str(tmp_path / "long"), *common, "--sleeves", "long"]) == 0
    assert main(["synth", str(tmp_path / "short"), *common]) == 0
    capsys.readouterr()
    long, short = _frames(tmp_path / "long"), _frames(tmp_path / "short")
    assert np.array_equal(long[0], short[0])
    # the forearm's skin turns to the shirt's blue: fewer red-dominant pixels in the person
    skin = [(f[..., 2].astype(int) > f[..., 0].astype(int) + 30).sum() for f in (long[-1], short[-1])]
    assert skin[1] - skin[0] > 40


def test_synth_replaces_an_earlier_sequence_whole(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A shorter sequence into the folder of a longer one leaves none of the longer one's frames
    or its video (they were read with the new truth), and other files alone; a file given as the
    folder is a one-line error."""
    folder = tmp_path / "seq"
    assert main(["synth", str(folder), *TINY, "--quiet"]) == 0
    assert (folder / "video.mp4").is_file() and len(_frames(folder)) == 20
    (folder / "notes.txt").write_text("mine", encoding="utf-8")
    shorter = [*TINY[:1], "0.2", *TINY[2:]]
    assert main(["synth", str(folder), *shorter, "--quiet", "--no-video"]) == 0
    assert len(_frames(folder)) == len(read_table(folder / "truth.csv")) == 2 + 3 + 6
    assert not (folder / "video.mp4").exists()
    assert (folder / "notes.txt").read_text(encoding="utf-8") == "mine"
    # without frames at all: no frames/ folder is left to be read before the new video
    assert main(["synth", str(folder), *TINY, "--quiet"]) == 0
    assert main(["synth", str(folder), *shorter, "--quiet", "--no-frames"]) == 0
    assert not (folder / "frames").exists() and (folder / "video.mp4").is_file()
    capsys.readouterr()
    assert main(["synth", str(folder / "notes.txt"), *TINY, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "is a file, not a folder" in err
