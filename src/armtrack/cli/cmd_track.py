"""``armtrack track SOURCE --setup FILE --out TRACK_CSV``: track an arm in a video, folder or camera."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from armtrack.cli import DefaultsFormatter
from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.errors import UserError
from armtrack.io.setup import Setup, StartPose, load_setup
from armtrack.io.track_csv import TrackWriter
from armtrack.io.video import FileSource, Frame, sequence_media
from armtrack.tracking.result import FrameResult
from armtrack.tracking.run import run_tracker
from armtrack.tracking.tracker import Tracker


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "track",
        help="track the arm in a video file, an image folder or a webcam",
        description="Track the arm in SOURCE and write the track CSV of FORMATS.md (world frame, metres, "
        "radians). The frames before the setup's [start] frame (default 40) must show the empty scene.",
        formatter_class=DefaultsFormatter,
    )
    p.add_argument(
        "source", help="video file, folder of images, sequence folder, webcam index (0) or /dev/videoN"
    )
    p.add_argument(
        "--setup", type=Path, help="setup file (TOML); default: SOURCE/setup.toml for a sequence folder"
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="track CSV to write ('-' = stdout); an existing file is replaced once the first row is due",
    )
    p.add_argument(
        "--jsonl", default=None, metavar="FILE", help="write one JSON object per frame ('-' = stdout)"
    )
    p.add_argument(
        "--background",
        type=Path,
        default=None,
        help="a separate clip (video or folder) of the empty scene to learn the background from",
    )
    p.add_argument(
        "--fps", type=float, default=None, help="frame rate for timestamps, frames/s (default: the source's)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="read a video file or image folder as a webcam is read: paced at its frame rate in a capture "
        "thread, frames the tracker misses dropped (the CSV gives each a row with nothing known, "
        "status lost; --jsonl has no line for them)",
    )
    add_tracker_arguments(p)
    from armtrack.live.cli_options import add_live_arguments

    add_live_arguments(p)
    p.set_defaults(func=run)


def _is_camera(source: str) -> bool:
    return source.isdigit() or source.startswith("/dev/")


def _camera_frames(capture: object) -> Iterator[Frame]:
    from armtrack.live.capture import LatestFrameCapture

    assert isinstance(capture, LatestFrameCapture)
    while True:
        got = capture.read(timeout=10.0)
        if got is None:
            if capture.error:
                print(f"armtrack: {capture.error}; the track written so far is kept", file=sys.stderr)
            return
        yield Frame(got.index, got.time_s, got.image)


def run(args: argparse.Namespace) -> int:
    source = str(args.source)
    setup_path = args.setup
    if setup_path is None:
        guess = Path(source) / "setup.toml"
        if not guess.is_file():
            raise UserError("give --setup FILE (no setup.toml beside the source)")
        setup_path = guess
    if args.fps is not None and not args.fps > 0:
        raise UserError(f"--fps must be positive, got {args.fps}")
    if args.background_frames is not None and args.background_frames < 0:
        raise UserError(f"--background-frames must be 0 or more, got {args.background_frames}")
    setup = load_setup(setup_path)
    if args.background_frames is not None:
        setup = setup.with_start(_with_frame(setup, args.background_frames))
    if setup.background_frames == 0 and args.background is None:
        why = "--background-frames 0" if args.background_frames == 0 else "the setup's [start] frame is 0"
        raise UserError(
            f"no frames of empty scene to learn the background from ({why}): "
            "give --background FILE or --background-frames N"
        )
    options = tracker_options_from_args(args)
    # exactly "-" (not "./-", a file of that name)
    to_stdout = args.out == "-"
    out_path = None if args.out is None or to_stdout else Path(args.out)
    if to_stdout and args.jsonl == "-":
        raise UserError("--out - and --jsonl - both want standard output: send one of them to a file")
    if out_path is not None:
        _check_writable(out_path, "--out")
    if args.jsonl is not None and args.jsonl != "-":
        _check_writable(Path(args.jsonl), "--jsonl")
    from armtrack.live.cli_options import build_sinks

    live = build_sinks(args, setup.camera, setup.arm, fps=args.fps)
    if len(live):
        from dataclasses import replace

        options = replace(options, want_outline=True)
    track_out = _LazyFile(out_path)
    json_out = _LazyFile(None if args.jsonl in (None, "-") else Path(args.jsonl))
    writer: TrackWriter | None = None
    capture = None
    progress = None
    file_source: FileSource | None = None
    try:
        tracker = Tracker(setup, options)
        if args.background is not None:
            _learn_background(tracker, args.background)
        if _is_camera(source) or args.realtime:
            from armtrack.live.capture import LatestFrameCapture

            capture = LatestFrameCapture(
                int(source) if source.isdigit() else str(sequence_media(Path(source))),
                fps=args.fps or (None if _is_camera(source) else setup.camera.fps),
                realtime=True,
            )
            frames: Iterator[Frame] = _camera_frames(capture)
            total = None
        else:
            file_source = FileSource(source, fps=args.fps or setup.camera.fps)
            frames = iter(file_source)
            total = file_source.frame_count or None
        first_row = setup.background_frames
        # the last row written: its frame and time
        last_row: list[tuple[int, float]] = []
        frame_s = 1.0 / (args.fps or setup.camera.fps or 30.0)

        noted = 0  # how many of the tracker's notes are printed

        def open_writer() -> TrackWriter:
            return TrackWriter(sys.stdout if to_stdout else track_out.open())

        def write(image: object, result: FrameResult) -> None:
            nonlocal writer, noted
            for note in tracker.notes[noted:]:
                if progress is not None:
                    progress.write(f"armtrack: note: {note}", file=sys.stderr)  # above the bar
                else:
                    print(f"armtrack: note: {note}", file=sys.stderr, flush=True)
            noted = len(tracker.notes)
            if result.frame >= first_row or tracker.background is not None:
                if args.out is not None:
                    if writer is None:
                        # opened at the first row: a setup or source that fails before it leaves
                        # an earlier track of the same name as it was
                        writer = open_writer()
                    # a live capture drops frames the tracker could not take: FORMATS.md wants a
                    # row for every frame, so those get rows with nothing known, their times
                    # between those of the rows around them
                    for row in dropped_rows(last_row[0] if last_row else None, result, first_row, frame_s):
                        writer.write(row)
                    writer.write(result)
                    if not last_row or result.frame > last_row[0][0]:
                        last_row[:] = [(result.frame, result.time_s)]
                json_fh = sys.stdout if args.jsonl == "-" else json_out.open() if args.jsonl else None
                if json_fh is not None:
                    json_fh.write(json.dumps(result.to_json_dict()) + "\n")
                    json_fh.flush()
            live.handle(image, result)  # type: ignore[arg-type]
            if progress is not None:
                progress.update(1)
                progress.set_postfix_str(result.status, refresh=False)

        if not args.no_progress and total and sys.stderr.isatty():
            from tqdm import tqdm

            progress = tqdm(total=total, unit="frame", desc="tracking", file=sys.stderr)
        summary = run_tracker(
            tracker,
            frames,
            sinks=[write],
            should_stop=lambda: live.wants_stop,
            should_search=live.take_search_request,
        )
        if args.out is not None and writer is None and summary.stopped:
            # stopped before the first row: the header alone, as for a track of no frames
            writer = open_writer()
    finally:
        if progress is not None:
            progress.close()
        if capture is not None:
            capture.close()
        if file_source is not None:
            file_source.close()
        track_out.close()
        json_out.close()
        live.close()
    n = summary.tracked + summary.lost
    dropped = f", {capture.dropped} dropped by the capture" if capture is not None and capture.dropped else ""
    speed = f"; tracker {summary.fps:.0f} frames/s" if n else ""
    wrote = f"; wrote {out_path}" if out_path is not None else ""
    print(
        ("armtrack: interrupted; " if summary.stopped == "interrupted" else "armtrack: ")
        + f"{summary.frames} frames{dropped}, {summary.tracked} tracking, {summary.lost} lost{speed}{wrote}",
        file=sys.stderr,
    )
    if summary.stopped == "interrupted":
        return 130
    if not n and not summary.stopped:
        print(
            "armtrack: the arm was never found: every frame after the background period stayed "
            "'init' (is the person in view, and do the setup's camera pose and shoulder place them "
            "where the camera sees them?)",
            file=sys.stderr,
        )
        return 1
    return 0


def dropped_rows(
    last: tuple[int, float] | None, result: FrameResult, first_row: int, frame_s: float
) -> list[FrameResult]:
    """Rows with nothing known (status ``lost``) for the frames a live capture dropped between
    the last row written (its frame and time; None: none yet, the rows start at ``first_row``)
    and ``result``: their times evenly between the two rows' (a camera's clock need not tick at
    the nominal rate), or ``frame_s`` apart before the first row."""
    start = first_row if last is None else max(last[0] + 1, first_row)
    rows = []
    for missing in range(start, result.frame):
        if last is None:
            t = result.time_s - (result.frame - missing) * frame_s
        else:
            t = last[1] + (missing - last[0]) * (result.time_s - last[1]) / (result.frame - last[0])
        rows.append(FrameResult(missing, t, "lost", "frame dropped by the capture"))
    return rows


def _check_writable(path: Path, what: str) -> None:
    """Raise a UserError now, before any tracking, where ``path`` cannot be written."""
    if path.is_dir():
        raise UserError(f"cannot write {what} {path}: it is a folder (give a file name)")
    if path.exists():
        writable = os.access(path, os.W_OK)  # its folder need not be (/dev/null)
    else:
        folder = path.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        writable = folder.is_dir() and os.access(folder, os.W_OK)
    if not writable:
        raise UserError(f"cannot write {what} {path}: no permission, or a file where a folder should be")


class _LazyFile:
    """A text file opened for writing (its folders made) when first asked for, so that a run
    that fails before its first row leaves an existing file of the same name untouched."""

    def __init__(self, path: Path | None):
        self.path = path
        self._fh: IO[str] | None = None

    def open(self) -> IO[str]:
        assert self.path is not None
        if self._fh is None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._fh = self.path.open("w", encoding="utf-8", newline="")
            except OSError as exc:
                raise UserError(f"cannot write {exc.filename}: {exc.strerror}") from None
        return self._fh

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _learn_background(tracker: Tracker, path: Path) -> None:
    """Learn the tracker's background model from a separate clip of the empty scene."""
    from armtrack.tracking.run import check_frame_size

    camera = tracker.setup.camera
    count = 0
    with FileSource(path) as bg:
        for frame in bg:
            check_frame_size(
                frame.image,
                camera.width,
                camera.height,
                what=f"--background {path}: the frames",
                setup_path=tracker.setup.path,
            )
            tracker.learn_background(frame.image)
            count += 1
    if count == 0:
        raise UserError(f"--background {path}: the clip gave no frames")
    tracker.finish_background()


def _with_frame(setup: Setup, frames: int) -> StartPose:
    """The setup's start pose with its frame (the end of the background period) set to ``frames``."""
    start = setup.start
    if start is None:
        return StartPose(frames)
    return StartPose(frames, start.elbow, start.hand)
