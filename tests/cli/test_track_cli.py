"""``armtrack track`` on good and bad inputs, in-process through ``armtrack.cli.main.main``.

Bad inputs give one line on stderr and exit 2, or a ``lost`` / ``init`` status in the track;
never a traceback, never a NaN in the output. The decisions, case by case:

- missing source, unreadable source, a video with fewer frames than the background period,
  a setup whose image size is not the video's: exit 2 with one line (nothing can be tracked);
- an empty foreground (the person never comes) and a diverging filter (noise frames): the run
  completes (exit 0), the statuses turn ``lost`` within ``lose_frames`` frames and the unknown
  cells are empty.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
import threading
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from armtrack.cli.main import main
from armtrack.errors import UserError
from armtrack.io.setup import Setup, StartPose, save_setup
from armtrack.io.track_csv import EXTRA_COLUMNS, read_table
from armtrack.live.outputs import SinkGroup
from armtrack.synth.sequence import Sequence, SynthOptions, make_sequence, write_sequence
from armtrack.tracking.result import STATUSES, FrameResult
from armtrack.tracking.tracker import TrackerOptions

#: The fixed columns of FORMATS.md, in order.
FORMATS_COLUMNS = [
    "frame",
    "time_s",
    "status",
    *(f"{joint}_{axis}" for joint in ("elbow", "wrist", "hand") for axis in "xyz"),
]
W, H = 320, 240
LOSE_FRAMES = TrackerOptions().lose_frames


@dataclass
class Scene:
    seq: Sequence
    dir: Path  # the sequence folder (video.mp4, frames/, setup.toml, truth.csv)
    setup: Path
    work: Path

    @property
    def start(self) -> int:
        return self.seq.setup.background_frames


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Scene:
    work = tmp_path_factory.mktemp("track_cli")
    seq = make_sequence(
        SynthOptions(motion="reach", seconds=1.0, hold_s=0.3, speed=1.0 / 3.0, seed=1, width=W, height=H)
    )
    folder = write_sequence(seq, work / "seq", progress=False)
    return Scene(seq, folder, folder / "setup.toml", work)


def _write_video(path: Path, frames: list[np.ndarray], fps: float = 30.0) -> Path:
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (w, h))
    assert writer.isOpened()
    for f in frames:
        writer.write(f)
    writer.release()
    return path


def _background(scene: Scene, n: int) -> list[np.ndarray]:
    return [scene.seq.render(i % scene.start) for i in range(n)]


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["track", *argv, "--no-progress"])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("armtrack: ")
    return lines[0]


def _rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _assert_no_nan_cells(path: Path) -> None:
    header, rows = _rows(path)
    assert all(len(r) == len(header) for r in rows)
    for r in rows:
        for cell in r[3:]:
            assert cell == "" or math.isfinite(float(cell)), r
    assert "nan" not in path.read_text(encoding="utf-8").lower()


def _strict_json(line: str) -> dict[str, object]:
    def no_constants(name: str) -> None:
        raise AssertionError(f"non-JSON constant {name} in {line!r}")

    value = json.loads(line, parse_constant=no_constants)
    assert isinstance(value, dict)
    return value


# ---------------------------------------------------------------------------- sources that fail


def test_missing_source(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(capsys, str(scene.work / "nothing.mp4"), "--setup", str(scene.setup))
    assert code == 2
    assert "nothing.mp4: no such file or folder" in _one_line(err)


def test_unreadable_source_gives_one_line(scene: Scene) -> None:
    """A text file named .mp4; in a fresh process, so that FFmpeg's own log would show on stderr."""
    fake = scene.work / "notes.mp4"
    fake.write_text("not a video\n", encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, "-m", "armtrack.cli.main", "track", str(fake), "--setup", str(scene.setup)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    line = _one_line(proc.stderr)
    assert "notes.mp4: cannot open video" in line
    assert proc.stdout == ""


def test_video_shorter_than_the_background_period(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    """10 frames, [start] frame 40: nothing can be tracked, so exit 2 with one line (not a track of
    ``init`` rows), and no track file is written: an earlier one of the same name stays as it was."""
    short = _write_video(scene.work / "short.mp4", _background(scene, 10))
    assert scene.start == 40
    out = scene.work / "short.csv"
    code, _, err = _run(capsys, str(short), "--setup", str(scene.setup), "--out", str(out))
    assert code == 2
    line = _one_line(err)
    assert "after 10 frames" in line and "40 frames of empty scene" in line
    assert not out.exists()
    out.write_text("an earlier track\n", encoding="utf-8")
    code, _, err = _run(capsys, str(short), "--setup", str(scene.setup), "--out", str(out))
    assert code == 2 and out.read_text(encoding="utf-8") == "an earlier track\n"


def test_setup_size_differs_from_the_video(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    big = _write_video(scene.work / "big.mp4", [cv2.resize(f, (2 * W, 2 * H)) for f in _background(scene, 5)])
    kept = scene.work / "kept.csv"
    kept.write_text("an earlier track\n", encoding="utf-8")
    code, _, err = _run(capsys, str(big), "--setup", str(scene.setup), "--out", str(kept))
    assert code == 2
    line = _one_line(err)
    assert f"{2 * W}x{2 * H}" in line and f"{W}x{H}" in line
    # the earlier track of the same name is left as it was; the message names the setup file
    assert kept.read_text(encoding="utf-8") == "an earlier track\n"
    assert f"({scene.setup}: [camera] width, height)" in line
    # the same for a separate background clip (it used to end in a ValueError traceback)
    code, _, err = _run(capsys, str(scene.dir), "--setup", str(scene.setup), "--background", str(big))
    assert code == 2
    line = _one_line(err)
    assert "--background" in line and f"{2 * W}x{2 * H}" in line and f"{W}x{H}" in line


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--background-frames", "0"],
            "no frames of empty scene to learn the background from (--background-frames 0)",
        ),
        (["--background-frames", "-3"], "--background-frames must be 0 or more"),
        (["--fps", "0"], "--fps must be positive"),
        (["--velocity-damping", "-1"], "--velocity-damping must be zero or positive"),
        (["--accel-density", "0"], "--accel-density must be positive"),
        (["--accel-density", "inf"], "--accel-density must be positive and finite"),
        (["--levels", "2,4"], "--levels go from coarse to fine"),
        (["--osc-bundle"], "give --osc HOST:PORT as well"),
        (["--velocity-damping", "inf"], "--velocity-damping must be zero or positive"),
        (["--mirror-check", "-1"], "--mirror-check must be zero (off) or a number of frames"),
    ],
)
def test_bad_options(
    scene: Scene, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    code, _, err = _run(capsys, str(scene.dir), "--setup", str(scene.setup), *extra)
    assert code == 2
    assert message in _one_line(err)


# ---------------------------------------------------------------------------- scenes that fail


def test_empty_foreground_is_lost_with_empty_cells(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    """The background goes on and nobody comes: within ``lose_frames`` frames every status is
    ``lost``, its joint cells empty, and each frame says why (the JSON ``reason``)."""
    n = scene.start + 40
    video = _write_video(scene.work / "empty.mp4", _background(scene, n))
    out, jsonl = scene.work / "empty.csv", scene.work / "empty.jsonl"
    code, _, err = _run(
        capsys, str(video), "--setup", str(scene.setup), "--out", str(out), "--jsonl", str(jsonl)
    )
    assert code == 0
    assert "Traceback" not in err
    _assert_no_nan_cells(out)
    header, rows = _rows(out)
    assert [int(r[0]) for r in rows] == list(range(scene.start, n))
    statuses = [r[2] for r in rows]
    assert set(statuses[LOSE_FRAMES - 1 :]) == {"lost"}
    hand = header.index("hand_x")
    assert all(r[hand : hand + 3] == ["", "", ""] for r in rows if r[2] == "lost")
    objs = [_strict_json(line) for line in jsonl.read_text(encoding="utf-8").splitlines()]
    assert len(objs) == len(rows)
    assert all(o["reason"] for o in objs)
    assert all(o["hand"] is None for o in objs if o["status"] == "lost")


def test_diverging_filter_on_noise(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    """Frames of random noise after the background period: foreground everywhere, no edges."""
    rng = np.random.default_rng(0)
    noise = [rng.integers(0, 256, (H, W, 3), dtype=np.uint8) for _ in range(30)]
    video = _write_video(scene.work / "noise.mp4", _background(scene, scene.start) + noise)
    out = scene.work / "noise.csv"
    code, _, err = _run(capsys, str(video), "--setup", str(scene.setup), "--out", str(out))
    assert code == 0
    assert "Traceback" not in err
    _assert_no_nan_cells(out)
    _, rows = _rows(out)
    assert len(rows) == 30
    statuses = [r[2] for r in rows]
    assert set(statuses) <= set(STATUSES)
    assert set(statuses[LOSE_FRAMES - 1 :]) <= {"lost", "init"}


# ---------------------------------------------------------------------------- good input, outputs


def test_out_has_the_formats_columns_and_a_row_per_frame(
    scene: Scene, capsys: pytest.CaptureFixture[str]
) -> None:
    out = scene.work / "track.csv"
    code, _, err = _run(capsys, str(scene.dir / "video.mp4"), "--setup", str(scene.setup), "--out", str(out))
    assert code == 0, err
    header, rows = _rows(out)
    assert header == FORMATS_COLUMNS + list(EXTRA_COLUMNS)
    frames = [int(r[0]) for r in rows]
    assert frames == list(range(scene.start, len(scene.seq)))
    np.testing.assert_allclose([float(r[1]) for r in rows], np.array(frames) / 30.0, atol=1e-6)
    _assert_no_nan_cells(out)
    assert {r[2] for r in rows} == {"tracking"}
    # the track is a track of this sequence: the hand within a few cm of the truth
    track = read_table(out)
    err_m = np.linalg.norm(track.joint("hand") - scene.seq.truth.hand[frames], axis=1)
    assert np.median(err_m) < 0.03


def test_jsonl_to_stdout_one_object_per_frame(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, str(scene.dir / "frames"), "--setup", str(scene.setup), "--jsonl", "-")
    assert code == 0, err
    lines = out.splitlines()
    objs = [_strict_json(line) for line in lines]
    assert [o["frame"] for o in objs] == list(range(scene.start, len(scene.seq)))
    for o in objs:
        assert o["status"] in STATUSES
        hand = o["hand"]
        assert isinstance(hand, list) and len(hand) == 3
    assert objs[0]["time_s"] == pytest.approx(scene.start / 30.0)


# ---------------------------------------------------------------------------- the webcam path


def _capture_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "armtrack-capture" and t.is_alive()]


def test_realtime_file_through_the_capture_thread(scene: Scene, capsys: pytest.CaptureFixture[str]) -> None:
    """``--realtime`` reads the file as the webcam path does (LatestFrameCapture, paced, dropping)."""
    out = scene.work / "realtime.csv"
    video = str(scene.dir / "video.mp4")
    code, _, err = _run(capsys, video, "--setup", str(scene.setup), "--out", str(out), "--realtime")
    assert code == 0, err
    assert not _capture_threads()
    header, rows = _rows(out)
    assert header == FORMATS_COLUMNS + list(EXTRA_COLUMNS)
    _assert_no_nan_cells(out)
    frames = np.array([int(r[0]) for r in rows])
    # frames in order, from the start frame to the end; a slow machine may drop some
    assert frames[0] >= scene.start and frames[-1] == len(scene.seq) - 1
    assert (np.diff(frames) > 0).all()
    assert len(frames) >= 0.8 * (len(scene.seq) - scene.start)
    np.testing.assert_allclose([float(r[1]) for r in rows], frames / 30.0, atol=2e-3)
    track = read_table(out)
    err_m = np.linalg.norm(track.joint("hand") - scene.seq.truth.hand[frames], axis=1)
    assert np.nanmedian(err_m) < 0.03


class _InterruptingSink:
    """A live output whose ``handle`` raises KeyboardInterrupt at one frame (a Ctrl-C mid-run)."""

    def __init__(self, at_frame: int) -> None:
        self.at_frame = at_frame
        self.closed = False

    def handle(self, frame_bgr: np.ndarray | None, result: FrameResult) -> None:
        if result.frame == self.at_frame:
            raise KeyboardInterrupt

    def close(self) -> None:
        self.closed = True


@pytest.mark.parametrize("realtime", [False, True])
def test_ctrl_c_keeps_the_rows_written_so_far(
    scene: Scene, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, realtime: bool
) -> None:
    import armtrack.live.cli_options as cli_options

    at = scene.start + 20
    sink = _InterruptingSink(at)
    monkeypatch.setattr(cli_options, "build_sinks", lambda *a, **k: SinkGroup([sink]))
    out, jsonl = scene.work / f"ctrl_c_{realtime}.csv", scene.work / f"ctrl_c_{realtime}.jsonl"
    argv = [
        str(scene.dir / "video.mp4"),
        "--setup",
        str(scene.setup),
        "--out",
        str(out),
        "--jsonl",
        str(jsonl),
    ]
    code, _, err = _run(capsys, *argv, *(["--realtime"] if realtime else []))
    assert code == 130
    assert "Traceback" not in err and "interrupted" in err
    assert sink.closed and not _capture_threads()
    header, rows = _rows(out)
    assert header == FORMATS_COLUMNS + list(EXTRA_COLUMNS)
    _assert_no_nan_cells(out)
    frames = [int(r[0]) for r in rows]
    # every row up to and including the interrupted frame (written before the sink saw it), complete
    assert frames[-1] == at
    if not realtime:
        assert frames == list(range(scene.start, at + 1))
    assert all(len(r) == len(header) for r in rows)
    objs = [_strict_json(line) for line in jsonl.read_text(encoding="utf-8").splitlines()]
    tracked = [o["frame"] for o in objs]
    assert tracked[-1] == at
    if realtime:
        # a loaded machine's capture drops frames the tracker could not take in time: they get
        # CSV rows with nothing known (FORMATS.md wants a row per frame) and no JSON line
        seen = set(tracked)
        assert seen <= set(frames)
        dropped = [r for r in rows if int(r[0]) not in seen]
        assert all(r[2] == "lost" and r[3:12] == [""] * 9 for r in dropped)
    else:
        assert tracked == frames
        assert all(r[2] == "tracking" for r in rows)


def test_background_from_a_separate_clip(
    scene: Scene, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``--background FILE``: the source starts with the person in view at frame 0."""
    clip = _write_video(tmp_path / "empty_room.mp4", _background(scene, scene.start))
    person = [scene.seq.render(i) for i in range(scene.start, len(scene.seq))]
    source = _write_video(tmp_path / "person.mp4", person)
    setup = replace(scene.seq.setup, start=replace_start(scene.seq.setup, 0))
    save_setup(setup, tmp_path / "setup.toml")
    out = tmp_path / "track.csv"
    code, _, err = _run(
        capsys,
        str(source),
        "--setup",
        str(tmp_path / "setup.toml"),
        "--background",
        str(clip),
        "--out",
        str(out),
    )
    assert code == 0, err
    track = read_table(out)
    assert len(track) == len(person)
    err_m = np.linalg.norm(track.joint("hand") - scene.seq.truth.hand[scene.start :], axis=1)
    assert np.median(err_m) < 0.03


def test_a_background_learned_while_the_person_moved_is_noted(
    scene: Scene, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Learned from a clip with the person in view and the arm moving, the background says
    where the picture changed, once; the scene's own empty frames say nothing of it (the
    compressed video's test above)."""
    person = [scene.seq.render(i) for i in range(scene.start, len(scene.seq))]
    clip = _write_video(tmp_path / "not_empty.mp4", person)
    setup = replace(scene.seq.setup, start=replace_start(scene.seq.setup, 0))
    save_setup(setup, tmp_path / "setup.toml")
    argv = [str(scene.dir / "frames"), "--setup", str(tmp_path / "setup.toml"), "--background", str(clip)]
    code, _, err = _run(capsys, *argv)
    assert code == 0, err
    prefix = "armtrack: note: while the empty scene was learned "
    notes = [line for line in err.splitlines() if line.startswith(prefix)]
    assert len(notes) == 1, err
    assert "of the picture changed, pixels " in notes[0] and "--background FILE" in notes[0]


def replace_start(setup: Setup, frame: int) -> StartPose:
    start = setup.start
    assert start is not None
    return StartPose(frame, start.elbow, start.hand)


def test_unwritable_out_and_jsonl_give_one_line(
    scene: Scene, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Checked before any tracking: a folder, and a path through a file; missing folders are
    made, for --jsonl as for --out."""
    (tmp_path / "a_file").write_text("", encoding="utf-8")
    for option in ("--out", "--jsonl"):
        for target, why in ((tmp_path, "it is a folder"), (tmp_path / "a_file" / "x", "a file where")):
            code, _, err = _run(capsys, str(scene.dir), option, str(target))
            assert code == 2
            line = _one_line(err)
            assert line.startswith(f"armtrack: cannot write {option}") and why in line
    # a file that can be written in a folder that cannot (/dev/null for a user who is not root)
    from armtrack.cli import cmd_track

    kept = tmp_path / "locked" / "kept.jsonl"
    kept.parent.mkdir()
    kept.write_text("", encoding="utf-8")
    real_access = os.access
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cmd_track.os, "access", lambda p, mode: Path(p) != kept.parent and real_access(p, mode))
        cmd_track._check_writable(kept, "--jsonl")
        with pytest.raises(UserError, match="no permission"):
            cmd_track._check_writable(kept.parent / "new.jsonl", "--jsonl")
    jsonl = tmp_path / "no" / "such" / "x.jsonl"
    code, _, err = _run(capsys, str(scene.dir), "--jsonl", str(jsonl))
    assert code == 0, err
    assert len(jsonl.read_text(encoding="utf-8").splitlines()) == len(scene.seq) - scene.start


def test_dropped_rows_fall_between_the_rows_around_them() -> None:
    """A live capture's dropped frames get rows whose times lie evenly between those of the rows
    written around them, whatever rate the times were taken at (``--fps 90`` gave them the
    setup's 30 frames/s, so that time ran backwards)."""
    from armtrack.cli.cmd_track import dropped_rows

    now = FrameResult(45, 45 / 90.0, "tracking", "")
    rows = dropped_rows((41, 41 / 90.0), now, 40, 1 / 90.0)
    assert [r.frame for r in rows] == [42, 43, 44]
    np.testing.assert_allclose([r.time_s for r in rows], np.arange(42, 45) / 90.0)
    assert all(r.status == "lost" and r.hand_world is None for r in rows)
    # before the first row: back from it at the frame interval
    first = dropped_rows(None, FrameResult(43, 1.0, "tracking", ""), 40, 0.1)
    np.testing.assert_allclose([r.time_s for r in first], [0.7, 0.8, 0.9])
    assert dropped_rows((44, 0.5), now, 40, 0.1) == []


def test_track_to_standard_output(
    scene: Scene, capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--out -`` writes the CSV to standard output (the summary stays on standard error), not to
    a file named ``-``; with ``--jsonl -`` as well it is refused, since both cannot share it."""
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(capsys, str(scene.dir), "--setup", str(scene.setup), "--out", "-")
    assert code == 0, err
    rows = list(csv.reader(out.splitlines()))
    assert rows[0] == FORMATS_COLUMNS + list(EXTRA_COLUMNS)
    assert [int(r[0]) for r in rows[1:]] == list(range(scene.start, len(scene.seq)))
    assert list(tmp_path.iterdir()) == []
    code, _, err = _run(capsys, str(scene.dir), "--setup", str(scene.setup), "--out", "-", "--jsonl", "-")
    assert code == 2 and "standard output" in _one_line(err)
    # "./-" is a file of that name
    code, out, err = _run(capsys, str(scene.dir), "--setup", str(scene.setup), "--out", "./-")
    assert code == 0 and out == "" and (tmp_path / "-").is_file()


def test_an_arm_never_found_says_so(scene: Scene, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """No start pose and nobody in view: every row stays ``init``; exit 1 with a line that says
    the arm was never found (it used to print only "tracker nan frames/s")."""
    setup = replace(scene.seq.setup, start=StartPose(scene.start))
    save_setup(setup, tmp_path / "setup.toml")
    video = _write_video(tmp_path / "empty.mp4", _background(scene, scene.start + 10))
    out = tmp_path / "track.csv"
    code, _, err = _run(capsys, str(video), "--setup", str(tmp_path / "setup.toml"), "--out", str(out))
    assert code == 1
    assert "nan" not in err and "Traceback" not in err
    assert "the arm was never found" in err and "0 tracking, 0 lost" in err
    _, rows = _rows(out)
    assert [r[2] for r in rows] == ["init"] * 10


def test_dropped_frames_in_a_live_run_get_rows_whose_times_run_forward(
    scene: Scene, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A capture that drops frames, its times at 90 frames/s (``--fps 90``) where the setup says
    30: the dropped frames' rows come in order, their times between their neighbours' (they took
    the setup's rate, and time ran backwards)."""
    import armtrack.live.capture as capture_module
    from armtrack.live.capture import CapturedFrame, LatestFrameCapture

    drop = {scene.start + 5, scene.start + 6, scene.start + 20}

    class DroppingCapture(LatestFrameCapture):
        def __init__(self, source: object, *, fps: float | None = None, realtime: bool = True) -> None:
            self.error = None
            self._frames = (i for i in range(len(scene.seq)) if i not in drop)

        def read(self, timeout: float | None = None) -> CapturedFrame | None:
            i = next(self._frames, None)
            return None if i is None else CapturedFrame(scene.seq.render(i), i, i / 90.0, 0)

        @property
        def dropped(self) -> int:
            return len(drop)

        def close(self) -> None:
            pass

    monkeypatch.setattr(capture_module, "LatestFrameCapture", DroppingCapture)
    out = scene.work / "dropping.csv"
    argv = [str(scene.dir / "video.mp4"), "--setup", str(scene.setup), "--out", str(out), "--realtime"]
    code, _, err = _run(capsys, *argv, "--fps", "90")
    assert code == 0, err
    _, rows = _rows(out)
    frames = [int(r[0]) for r in rows]
    assert frames == list(range(scene.start, len(scene.seq)))
    np.testing.assert_allclose([float(r[1]) for r in rows], np.array(frames) / 90.0, atol=1e-6)
    assert all(r[2] == "lost" and r[3] == "" for r in rows if int(r[0]) in drop)


def test_a_compressed_video_is_noted_once_and_lossless_frames_are_not(
    scene: Scene, capsys: pytest.CaptureFixture[str]
) -> None:
    # the sequence's video is MPEG-4 (its chroma's noise quantised away), its frames PNG
    for source, compressed in ((scene.dir / "video.mp4", True), (scene.dir / "frames", False)):
        code, _, err = _run(capsys, str(source), "--setup", str(scene.setup))
        assert code == 0, err
        notes = [line for line in err.splitlines() if line.startswith("armtrack: note: ")]
        assert notes == (["armtrack: note: " + NOTE] if compressed else []), err
        # told it is not compressed, the tracker does not look
        code, _, err = _run(capsys, str(source), "--setup", str(scene.setup), "--compressed", "no")
        assert code == 0 and "note:" not in err, err


NOTE = (
    "the video looks compressed (the empty scene's colours do not flicker): the colour test allows "
    "3 grey levels of noise (--compressed)"
)
