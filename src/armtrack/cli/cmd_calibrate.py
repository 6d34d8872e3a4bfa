"""`armtrack calibrate`: the camera's intrinsics from checkerboard views, its pose to the shoulder,
and the shoulder's place from held arm poses.

``armtrack calibrate intrinsics`` finds a checkerboard in images or a video, calibrates
fx, fy, cx, cy and k1, k2, p1, p2, k3, and writes them into a setup file's ``[camera]``.
``armtrack calibrate pose`` finds the camera's position and rotation relative to the
shoulder, from a board laid at a measured place (``--board-image``) or from measured
distances and angles (``--guided``). ``armtrack calibrate arm`` refines the shoulder's place
from a clip of the calibration routine (:mod:`armtrack.calib.arm`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from armtrack.calib.checkerboard import Board, canonical_order, find_corners, parse_board
from armtrack.calib.guided import (
    GuidedAnswers,
    answers_reader,
    ask_guided,
    defaults_from_position,
    pose_from_answers,
    stream_reader,
)
from armtrack.calib.intrinsics import (
    MIN_VIEWS,
    calibrate_intrinsics,
    detect_views,
    iter_image_frames,
    iter_video_frames,
    list_images,
    select_views,
    video_fps,
    write_opencv_yaml,
)
from armtrack.calib.pose import TABLE_X_WORLD, TABLE_Y_WORLD, BoardPlacement, pose_from_board
from armtrack.cli import DefaultsFormatter
from armtrack.errors import UserError
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.io.setup import Setup, load_setup, paper_camera, save_setup

#: Default frame step for a video (a 30 fps video gives two candidate views a second).
VIDEO_EVERY = 15


class _Formatter(DefaultsFormatter):
    """:class:`DefaultsFormatter` with room for the calibration steps' longer option names."""

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=36)


def _formatter(prog: str) -> argparse.HelpFormatter:
    return _Formatter(prog)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "calibrate",
        help="calibrate the camera: intrinsics from a checkerboard, pose relative to the shoulder, "
        "the shoulder from held arm poses",
        description="Calibrate in three steps: 'intrinsics' (focal lengths, principal point and "
        "distortion from checkerboard views, written into a setup's [camera]), 'pose' (the camera's "
        "position and rotation relative to the shoulder, from a board at a measured place or from "
        "measured distances and angles with --guided) and 'arm' (the shoulder's place refined from a "
        "clip of a few held arm poses).",
        formatter_class=_formatter,
    )
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])
    steps = p.add_subparsers(dest="step", metavar="STEP")

    pi = steps.add_parser(
        "intrinsics",
        help="focal lengths, principal point and distortion from checkerboard images or a video",
        formatter_class=_formatter,
    )
    src = pi.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--images", metavar="DIR_OR_GLOB", help="folder of images or a glob such as 'calib/*.png'"
    )
    src.add_argument(
        "--video", metavar="FILE", help="video file of the board moved about in front of the camera"
    )
    _board_args(pi)
    pi.add_argument(
        "--every",
        type=int,
        default=None,
        metavar="N",
        help=f"use every N-th image or frame (default: {VIDEO_EVERY} for a video, 1 for images)",
    )
    pi.add_argument(
        "--max-views", type=int, default=40, metavar="N", help="most views given to the calibration"
    )
    pi.add_argument(
        "--fix-k3", action="store_true", help="hold k3 at 0 (steadier for narrow lenses or few views)"
    )
    pi.add_argument(
        "--setup",
        metavar="BASE.toml",
        help="setup whose arm, start and camera pose are kept (default: none; a default arm and the "
        "paper's camera pose are written)",
    )
    pi.add_argument("--out", required=True, metavar="SETUP.toml", help="setup file to write")
    pi.add_argument("--yaml", metavar="FILE", help="also write the intrinsics as OpenCV FileStorage YAML")
    pi.set_defaults(func=run_intrinsics)

    pp = steps.add_parser(
        "pose",
        help="camera position and rotation relative to the shoulder (board at a measured place, or --guided)",
        formatter_class=_formatter,
    )
    mode = pp.add_mutually_exclusive_group(required=True)
    mode.add_argument(
        "--board-image", metavar="IMG", help="image of a checkerboard lying at a measured place"
    )
    mode.add_argument("--guided", action="store_true", help="enter measured distances and angles instead")
    pp.add_argument(
        "--board", default=None, metavar="COLSxROWS", help="inner corners of the board (--board-image)"
    )
    pp.add_argument(
        "--square",
        type=float,
        default=None,
        metavar="METRES",
        help="side of a square, metres (--board-image)",
    )
    pp.add_argument(
        "--board-origin",
        metavar="X,Y,Z",
        help="world position (m, relative to the shoulder) of the board's first inner corner, the one next "
        "to the black corner square (top-left as printed)",
    )
    pp.add_argument(
        "--board-x",
        metavar="DX,DY,DZ",
        default=",".join(f"{v:g}" for v in TABLE_X_WORLD),
        help="world direction of the board's rows (first corner toward the next in its row); the default "
        "is a board lying face up in front of the person, read by the person: rows to their right",
    )
    pp.add_argument(
        "--board-y",
        metavar="DX,DY,DZ",
        default=",".join(f"{v:g}" for v in TABLE_Y_WORLD),
        help="world direction of the board's columns; the default runs toward the person",
    )
    pp.add_argument(
        "--answers",
        metavar="D,H,S,TILT[,PAN]",
        help="--guided without questions: distance (m), height (m), sideways (m), tilt (deg or 'look'), "
        "pan (deg); an empty field keeps the default (answers that start with a minus sign need "
        "the = form: --answers=-0.2,...)",
    )
    pp.add_argument(
        "--draw",
        metavar="PNG",
        help="write the board image with found corners (green) and reprojection (red)",
    )
    pp.add_argument(
        "--setup",
        metavar="SETUP.toml",
        help="setup with the camera's intrinsics (required with --board-image; with --guided the paper's "
        "intrinsics and a default arm are used without it)",
    )
    pp.add_argument(
        "--out", required=True, metavar="OUT.toml", help="setup file to write (may equal --setup)"
    )
    pp.set_defaults(func=run_pose)

    pa = steps.add_parser(
        "arm",
        help="the shoulder's place from a clip of held arm poses",
        description="Track SOURCE, a clip of the calibration routine (the empty scene for [start] frame "
        "frames, then the start pose and six poses held still for a second and a half each: the arm out "
        "to the side, out and raised, forward and out, the elbow out with the forearm raised, hanging, "
        "forward with the forearm across; README section 4), pick the held poses that differ "
        "most and fit the shoulder's position to them; write the setup with its world origin at the "
        "fitted shoulder (the camera moved by as much the other way). The lengths and diameters stay as "
        "measured: the images carry no scale.",
        formatter_class=_formatter,
    )
    pa.add_argument("source", help="video file, folder of images or sequence folder (not a live camera)")
    pa.add_argument("--setup", required=True, metavar="SETUP.toml", help="the setup as measured")
    pa.add_argument(
        "--out", required=True, metavar="OUT.toml", help="setup file to write (may equal --setup)"
    )
    pa.add_argument("--views", type=int, default=12, metavar="N", help="held frames fitted, at most")
    pa.add_argument("--rounds", type=int, default=2, metavar="N", help="track-and-fit rounds")
    pa.add_argument(
        "--fps", type=float, default=None, help="frame rate for timestamps (default: the source's)"
    )
    pa.add_argument("--json", action="store_true", help="print the result as one JSON object")
    pa.set_defaults(func=run_arm)


def _board_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--board", required=True, metavar="COLSxROWS", help="inner corners, e.g. 9x6 for 10x7 squares"
    )
    p.add_argument("--square", type=float, required=True, metavar="METRES", help="side of a square, metres")


def _vector(text: str, option: str) -> np.ndarray:
    parts = [s for s in text.replace(" ", "").split(",") if s != ""]
    try:
        values = [float(s) for s in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(np.isfinite(values)):
        raise UserError(f"{option} must be three numbers X,Y,Z, got {text!r}")
    return np.array(values)


def _positive_int(value: int | None, option: str) -> None:
    if value is not None and value < 1:
        raise UserError(f"{option} must be at least 1, got {value}")


def _with_camera_pose(
    intrinsics: Camera, world2cam: np.ndarray, position: np.ndarray, fps: float | None
) -> Camera:
    return Camera(
        intrinsics.width,
        intrinsics.height,
        intrinsics.fx,
        intrinsics.fy,
        intrinsics.cx,
        intrinsics.cy,
        intrinsics.distortion,
        world2cam,
        position,
        fps,
    )


def _check_out(path: str) -> Path:
    out = Path(path)
    if out.parent != Path("") and not out.parent.is_dir():
        raise UserError(f"--out: folder {out.parent} does not exist")
    return out


# ---------------------------------------------------------------------- intrinsics
def run_intrinsics(args: argparse.Namespace) -> int:
    board = parse_board(args.board, args.square)
    _positive_int(args.every, "--every")
    _positive_int(args.max_views, "--max-views")
    out = _check_out(args.out)
    base = load_setup(args.setup) if args.setup else None
    if args.yaml:
        _check_out(args.yaml)
    if args.images is not None:
        files = list_images(args.images)
        every = args.every or 1
        frames = iter_image_frames(files, every=every)
        source = f"{len(files)} images of {args.images}"
        fps = None
    else:
        every = args.every or VIDEO_EVERY
        frames = iter_video_frames(args.video, every=every)
        source = f"frames (every {every}th) of {args.video}"
        fps = video_fps(args.video)
    views, n_frames, size = detect_views(frames, board)
    if n_frames == 0 or size is None:
        raise UserError(f"no frames could be read from {args.images or args.video}")
    if not views:
        raise UserError(
            f"no {board} checkerboard found in any of the {source}; "
            "--board counts inner corners (9x6 for a board of 10x7 squares)"
        )
    if len(views) < MIN_VIEWS:
        raise UserError(
            f"the {board} board was found in only {len(views)} of the {source}; calibration needs at least "
            f"{MIN_VIEWS} (better 10-20, tilted and spread over the image)"
        )
    used = select_views(views, args.max_views)
    result = calibrate_intrinsics(used, board, size, fix_k3=args.fix_k3)
    cam = result.camera
    print(f"board {board}, squares {board.square_m * 1000:g} mm: found in {len(views)} of {n_frames} frames")
    print(f"calibrated from {len(used)} views of {size[0]}x{size[1]} px")
    median = float(np.median(result.per_view_rms_px))
    for view, err in zip(result.views, result.per_view_rms_px, strict=True):
        flag = "   <- high; consider leaving this view out" if err > max(1.0, 3.0 * median) else ""
        print(f"  {view.name:<32s} {err:7.3f} px{flag}")
    std = result.std_intrinsics
    print(f"RMS reprojection error: {result.rms_px:.3f} px")
    print(f"  fx = {cam.fx:.2f} +- {std[0]:.2f} px   fy = {cam.fy:.2f} +- {std[1]:.2f} px")
    print(f"  cx = {cam.cx:.2f} +- {std[2]:.2f} px   cy = {cam.cy:.2f} +- {std[3]:.2f} px")
    print("  distortion (k1 k2 p1 p2 k3) = " + " ".join(f"{v:.5f}" for v in cam.distortion[:5]))
    print(
        f"  corners cover {result.coverage * 100:.0f} % of the image "
        "(views near its edges and corners pin the distortion)"
    )
    if result.rms_px > 1.0:
        print("warning: RMS error above 1 px: check --board and --square, and use sharp, well-lit views")
    if len(used) < 8:
        print(
            f"note: {len(used)} views; 10-20 views, tilted and spread over the image, give steadier results"
        )
    if base is not None:
        b = base.camera
        camera = _with_camera_pose(cam, b.world2cam, b.position, b.fps if b.fps is not None else fps)
        setup = replace(base, camera=camera, path=None)
        kept = f"arm, start and camera pose kept from {args.setup}"
    else:
        paper = paper_camera(width=cam.width, height=cam.height)
        camera = _with_camera_pose(cam, paper.world2cam, paper.position, fps)
        setup = Setup(camera=camera, arm=ArmShape(), start=None)
        kept = (
            "no --setup: wrote a default arm shape and a placeholder camera pose (the paper's: 1.3 m from "
            "the shoulder, 30 deg down); measure yours with `armtrack calibrate pose`"
        )
    save_setup(setup, out)
    print(f"wrote {out} ({kept})")
    if args.yaml:
        write_opencv_yaml(cam, args.yaml, rms_px=result.rms_px)
        print(
            f"wrote {args.yaml} (OpenCV FileStorage; a setup can use it as "
            f'intrinsics = "{Path(args.yaml).name}")'
        )
    return 0


# ---------------------------------------------------------------------- pose
def run_pose(args: argparse.Namespace) -> int:
    out = _check_out(args.out)
    if args.guided:
        return _run_guided(args, out)
    for option, value in (
        ("--board", args.board),
        ("--square", args.square),
        ("--board-origin", args.board_origin),
    ):
        if value is None:
            raise UserError(f"--board-image needs {option}")
    if not args.setup:
        raise UserError(
            "--board-image needs --setup with the camera's intrinsics (armtrack calibrate intrinsics)"
        )
    board = parse_board(args.board, args.square)
    try:
        placement = BoardPlacement(
            _vector(args.board_origin, "--board-origin"),
            _vector(args.board_x, "--board-x"),
            _vector(args.board_y, "--board-y"),
        )
    except ValueError as exc:
        raise UserError(f"--board-x/--board-y: {exc}") from None
    base = load_setup(args.setup)
    image_path = Path(args.board_image)
    if not image_path.is_file():
        raise UserError(f"--board-image: {image_path} not found")
    image = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise UserError(f"--board-image: {image_path} is not an image OpenCV can read")
    cam = base.camera
    if (image.shape[1], image.shape[0]) != (cam.width, cam.height):
        raise UserError(
            f"--board-image is {image.shape[1]}x{image.shape[0]} px but the setup's camera is "
            f"{cam.width}x{cam.height}; use an image from the calibrated camera at its calibrated size"
        )
    if board.cols == board.rows:
        raise UserError(f"--board {board}: a square board's orientation is ambiguous; use e.g. 9x6")
    uv = find_corners(image, board)
    if uv is None:
        raise UserError(f"no {board} checkerboard found in {image_path}")
    uv, certain = canonical_order(image, uv, board)
    result = pose_from_board(cam, uv, board, placement, shoulder_world=base.arm.shoulder_world)
    if not certain:
        print(
            f"warning: a {board} board looks the same turned 180 deg (cols + rows is even); "
            "the corner taken as "
            "first may be the opposite one. Prefer a board such as 9x6."
        )
    solved = result.camera
    print(
        f"board {board} found in {image_path}: "
        f"RMS reprojection {result.rms_px:.3f} px (max {result.max_px:.3f})"
    )
    _print_pose(solved, base.arm.shoulder_world)
    print(f"  camera to board centre {result.board_distance_m:.3f} m")
    if result.rms_px > 1.0:
        print(
            "warning: reprojection above 1 px: check the intrinsics, --board and --square, "
            "and that the board lies flat"
        )
    if args.draw:
        _draw(image, uv, solved, placement, board, base.arm.shoulder_world, args.draw)
        print(f"wrote {args.draw}")
    setup = replace(base, camera=solved, path=None)
    save_setup(setup, out)
    print(f"wrote {out}")
    return 0


# ---------------------------------------------------------------------- arm
def run_arm(args: argparse.Namespace) -> int:
    import json

    from armtrack.calib.arm import SUSPECT_DEPTH_MOVE_M, ArmCalibrationOptions, calibrate_arm, depth_move
    from armtrack.io.video import FileSource
    from armtrack.tracking.run import check_frame_size

    if args.fps is not None and not args.fps > 0:
        raise UserError(f"--fps must be positive, got {args.fps}")
    if args.views < 3:
        raise UserError(f"--views: at least 3 held poses are needed, got {args.views}")
    _positive_int(args.rounds, "--rounds")
    out = _check_out(args.out)
    setup = load_setup(args.setup)
    source = Path(args.source)
    camera = setup.camera

    def frames():  # type: ignore[no-untyped-def]
        with FileSource(source, fps=args.fps or camera.fps) as clip:
            for frame in clip:
                check_frame_size(frame.image, camera.width, camera.height, what=f"{source}: the frames")
                yield frame.image, frame.time_s, frame.index

    options = ArmCalibrationOptions(views=args.views, rounds=args.rounds)
    result = calibrate_arm(frames, setup, options)
    new = replace(result.setup, path=None)
    save_setup(new, out)
    fit = result.fit
    move = depth_move(setup, result.shoulder_world)
    summary = {
        "shoulder_shift_m": [float(v) for v in result.shoulder_world - setup.arm.shoulder_world],
        "shoulder_std_m": [float(v) for v in fit.shoulder_std_m],
        "depth_move_m": move,
        "frames": result.frames,
        "tracked_share": result.tracked_share,
        "agreement_per_round": [list(pair) for pair in result.agreement],
        "out": str(out),
    }
    if args.json:
        print(json.dumps(summary))
        return 0
    dx, dy, dz = (100 * v for v in result.shoulder_world - setup.arm.shoulder_world)
    sx, sy, sz = (100 * v for v in fit.shoulder_std_m)
    print(f"held frames fitted: {len(result.frames)} ({', '.join(str(f) for f in result.frames)})")
    print(
        f"the shoulder moved x {dx:+.1f}  y {dy:+.1f}  z {dz:+.1f} cm (x toward the camera, z up; "
        f"standard deviation about {sx:.1f}, {sy:.1f}, {sz:.1f} cm from the fit alone)"
    )
    overlap = ", ".join(f"{100 * a:.0f} -> {100 * b:.0f} %" for a, b in result.agreement)
    tracked = ", ".join(f"{100 * s:.0f} %" for s in result.tracked_share)
    print(f"outline and mask overlap (intersection over union), per round: {overlap}")
    print(f"clip tracked per round: {tracked}")
    if abs(move) > SUSPECT_DEPTH_MOVE_M:
        print(
            f"warning: the shoulder moved {100 * move:+.1f} cm along the camera's line "
            "of sight (+ away from it), more than a misplaced shoulder gives: check the arm's lengths and "
            "diameters (section 1 of the README's user guide); lengths 2 cm long moved it 6 cm and made "
            "tracking worse"
        )
    print(f"wrote {out} (its world origin at the fitted shoulder)")
    return 0


def _print_pose(camera: Camera, shoulder_world: np.ndarray) -> None:
    rel = camera.position - shoulder_world
    axis = camera.optical_axis_world
    tilt = float(np.degrees(np.arcsin(np.clip(-axis[2], -1.0, 1.0))))
    pan = float(np.degrees(np.arctan2(-axis[1], -axis[0])))
    print(
        f"  camera at x {rel[0]:+.3f}  y {rel[1]:+.3f}  z {rel[2]:+.3f} m from the shoulder "
        f"(distance {np.linalg.norm(rel):.3f} m)"
    )
    print(f"  looking {tilt:.1f} deg down, pan {pan:+.1f} deg")
    uv, _ = camera.project(shoulder_world[None, :])
    if camera.in_image(shoulder_world[None, :])[0]:
        print(f"  the shoulder appears at pixel ({uv[0, 0]:.0f}, {uv[0, 1]:.0f})")
    else:
        print("warning: the shoulder is outside the camera's view")


def _draw(
    image: np.ndarray,
    uv: np.ndarray,
    camera: Camera,
    placement: BoardPlacement,
    board: Board,
    shoulder_world: np.ndarray,
    path: str,
) -> None:
    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    uv_hat, _ = camera.project(placement.pts_world(board))
    for (x, y), (xh, yh) in zip(uv, uv_hat, strict=True):
        cv2.circle(canvas, (int(round(x)), int(round(y))), 4, (0, 200, 0), 1, cv2.LINE_AA)
        cv2.drawMarker(canvas, (int(round(xh)), int(round(yh))), (0, 0, 255), cv2.MARKER_CROSS, 6, 1)
    first = uv[0]
    cv2.putText(
        canvas, "1st", (int(first[0]) + 5, int(first[1]) - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 200, 0)
    )
    axes = shoulder_world + np.vstack([np.zeros(3), 0.15 * np.eye(3)])
    ax_uv, ok = camera.project(axes)
    if ok.all() and np.all(np.isfinite(ax_uv)):
        o = tuple(int(round(v)) for v in ax_uv[0])
        for i, colour in enumerate(((0, 0, 255), (0, 200, 0), (255, 0, 0))):  # x red, y green, z blue
            end = tuple(int(round(v)) for v in ax_uv[i + 1])
            cv2.line(canvas, o, end, colour, 2, cv2.LINE_AA)  # type: ignore[arg-type]
    if not cv2.imwrite(path, canvas):
        raise UserError(f"--draw: could not write {path}")


def _run_guided(args: argparse.Namespace, out: Path) -> int:
    if args.setup:
        base = load_setup(args.setup)
        defaults = defaults_from_position(base.camera.position, shoulder_world=base.arm.shoulder_world)
    else:
        paper = paper_camera()
        base = Setup(camera=paper, arm=ArmShape(), start=None)
        defaults = GuidedAnswers(
            distance_m=round(float(paper.position[0]), 3), height_m=round(float(paper.position[2]), 3)
        )
        print(
            "no --setup: using the paper's intrinsics (640x480, 65 deg wide) and a default arm; "
            "calibrate yours with `armtrack calibrate intrinsics`"
        )
    read: Callable[[], str | None]
    if args.answers is not None:
        read = answers_reader(args.answers)
    else:
        read = stream_reader(sys.stdin)
        print("Measure from the shoulder joint. Press Enter to keep the value in brackets.")
    given = args.answers is not None
    answers = ask_guided(
        defaults, read=read, out=sys.stdout, echo=given or not sys.stdin.isatty(), attempts=1 if given else 3
    )
    if isinstance(read, answers_reader) and read.left:
        raise UserError(
            f"--answers: {', '.join(read.left)} not asked for (a camera that looks at the shoulder "
            "has its pan from that: leave PAN out, or give a TILT)"
        )
    world2cam, position = pose_from_answers(answers, shoulder_world=base.arm.shoulder_world)
    camera = _with_camera_pose(base.camera, world2cam, position, base.camera.fps)
    _print_pose(camera, base.arm.shoulder_world)
    save_setup(replace(base, camera=camera, path=None), out)
    print(f"wrote {out}")
    return 0
