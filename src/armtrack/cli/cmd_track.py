"""``armtrack track SOURCE --setup FILE --out TRACK_CSV``: track an arm in a video, folder or camera."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO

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
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "source", help="video file, folder of images, sequence folder, webcam index (0) or /dev/videoN"
    )
    p.add_argument(
        "--setup", type=Path, help="setup file (TOML); default: SOURCE/setup.toml for a sequence folder"
    )
    p.add_argument("--out", type=Path, default=None, help="track CSV to write (default: none)")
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
        raise UserError(
            "no frames of empty scene to learn the background from ([start] frame is 0): "
            "give --background FILE or --background-frames N"
        )
    options = tracker_options_from_args(args)
    from armtrack.live.cli_options import build_sinks

    live = build_sinks(args, setup.camera, setup.arm, fps=args.fps)
    if len(live):
        from dataclasses import replace

        options = replace(options, want_outline=True)
    out_fh: IO[str] | None = None
    json_fh: IO[str] | None = None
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
        try:
            if args.out is not None:
                args.out.parent.mkdir(parents=True, exist_ok=True)
                out_fh = args.out.open("w", encoding="utf-8", newline="")
                writer = TrackWriter(out_fh)
            if args.jsonl is not None and args.jsonl != "-":
                json_fh = open(args.jsonl, "w", encoding="utf-8")  # noqa: SIM115
        except OSError as exc:
            raise UserError(f"cannot write {exc.filename}: {exc.strerror}") from None
        if args.jsonl == "-":
            json_fh = sys.stdout
        first_row = setup.background_frames
        last_row = [first_row - 1]

        def write(image: object, result: FrameResult) -> None:
            if result.frame >= first_row or tracker.background is not None:
                if out_fh is not None:
                    # a live capture drops frames the tracker could not take: FORMATS.md wants a
                    # row for every frame, so those get rows with nothing known
                    for missing in range(max(last_row[0] + 1, first_row), result.frame):
                        t = missing / (setup.camera.fps or 30.0)
                        writer.write(FrameResult(missing, t, "lost", "frame dropped by the capture"))
                    writer.write(result)
                    last_row[0] = max(last_row[0], result.frame)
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
    finally:
        if progress is not None:
            progress.close()
        if capture is not None:
            capture.close()
        if file_source is not None:
            file_source.close()
        if out_fh is not None:
            out_fh.close()
        if json_fh is not None and json_fh is not sys.stdout:
            json_fh.close()
        live.close()
    n = summary.tracked + summary.lost
    dropped = f", {capture.dropped} dropped by the capture" if capture is not None and capture.dropped else ""
    print(
        ("armtrack: interrupted; " if summary.stopped == "interrupted" else "armtrack: ")
        + f"{summary.frames} frames{dropped}, {summary.tracked} tracking, {summary.lost} lost; "
        f"tracker {summary.fps:.0f} frames/s" + (f"; wrote {args.out}" if args.out else ""),
        file=sys.stderr,
    )
    if summary.stopped == "interrupted":
        return 130
    return 0 if n else 1


def _learn_background(tracker: Tracker, path: Path) -> None:
    """Learn the tracker's background model from a separate clip of the empty scene."""
    from armtrack.tracking.run import check_frame_size

    camera = tracker.setup.camera
    count = 0
    with FileSource(path) as bg:
        for frame in bg:
            check_frame_size(
                frame.image, camera.width, camera.height, what=f"--background {path}: the frames"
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
