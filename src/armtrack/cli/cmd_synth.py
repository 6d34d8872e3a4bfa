"""`armtrack synth OUT_DIR`: render a synthetic sequence with ground truth."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from armtrack.cli import DefaultsFormatter


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "synth",
        help="render a synthetic sequence with ground truth (video.mp4, frames/, setup.toml, truth.csv)",
        description=(
            "Render a person moving an arm in a textured room, as seen by the paper's camera, with "
            "ground truth. The first frames show the empty room, then the person holds the start "
            "pose, then moves. Times are seconds, lengths metres, angles degrees."
        ),
        formatter_class=DefaultsFormatter,
    )
    p.add_argument(
        "out_dir",
        metavar="OUT_DIR",
        help="folder to write (created if missing; an earlier sequence in it is replaced)",
    )
    p.add_argument(
        "--motion",
        choices=("reach", "repeat", "wave", "mocap", "calibrate"),
        default="reach",
        help="reach: minimum-jerk reaches between random targets; repeat: moves between 4 marks "
        "with 1 s holds (truth has a mark column); wave: waving; mocap: a BVH clip (--bvh); calibrate: "
        "the routine of 'armtrack calibrate arm', six poses held 1.5 s (27 s at --speed 0.333: give "
        "--seconds 28)",
    )
    p.add_argument("--bvh", metavar="FILE", help="BVH clip for --motion mocap (CMU skeleton or CC rig)")
    p.add_argument("--start-time", type=float, default=0.0, help="seconds into the BVH clip to start at")
    p.add_argument("--seconds", type=float, default=10.0, help="duration of the motion after the hold, s")
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="time scale of the motion; 1/3 is the paper's slow pace (3x longer)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed: the same seed gives the same frames")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate, frames/s")
    p.add_argument("--width", type=int, default=640, help="image width, pixels")
    p.add_argument("--height", type=int, default=480, help="image height, pixels")
    p.add_argument("--side", choices=("right", "left"), default="right", help="which arm is tracked")
    p.add_argument(
        "--other-arm",
        choices=("still", "moving"),
        default="still",
        help="the other arm hangs still or moves (a mocap clip's own other arm; else a slow sway)",
    )
    p.add_argument(
        "--sleeves",
        choices=("short", "long"),
        default="short",
        help="bare forearms, or long sleeves of the shirt's colour down to the wrists",
    )
    p.add_argument(
        "--look",
        type=int,
        default=0,
        help="the scene's colours and light: 0 the default; N > 0 skin, clothes, walls and light "
        "drawn from N; -1 drawn from the seed",
    )
    p.add_argument("--camera-distance", type=float, default=1.3, help="camera to shoulder distance, m")
    p.add_argument("--camera-tilt", type=float, default=30.0, help="camera looks down by this, degrees")
    p.add_argument("--hfov", type=float, default=65.0, help="horizontal field of view, degrees")
    p.add_argument(
        "--camera-azimuth",
        type=float,
        default=0.0,
        help="camera swung about the vertical through the shoulder, degrees (0 = in front)",
    )
    p.add_argument("--background-frames", type=int, default=40, help="frames of the empty room first")
    p.add_argument("--hold", type=float, default=1.0, help="seconds the person holds the start pose")
    p.add_argument("--no-shadows", action="store_true", help="no cast shadows")
    p.add_argument("--noise", type=float, default=2.0, help="sensor noise std, grey levels")
    p.add_argument("--flicker", type=float, default=0.01, help="frame-to-frame gain std (0.01 = 1%%)")
    p.add_argument(
        "--exposure-drift",
        type=float,
        default=0.0,
        metavar="SHARE",
        help="auto exposure reacting to the person: the gain rises by up to SHARE (0.2 = 20%%), then sways",
    )
    p.add_argument(
        "--white-balance-drift",
        type=float,
        default=0.0,
        metavar="SHARE",
        help="auto white balance reacting to the person: red up and blue down by up to SHARE, then sways",
    )
    p.add_argument(
        "--motion-blur",
        type=int,
        default=0,
        metavar="N",
        help="average N sub-frames over half the frame interval (0 = off)",
    )
    p.add_argument(
        "--jpeg",
        type=int,
        default=None,
        metavar="QUALITY",
        help="JPEG-compress every frame at this quality, 1..100 (default: off)",
    )
    p.add_argument(
        "--wrist-bend",
        type=float,
        default=12.0,
        help="largest wrist flexion, degrees (0 keeps the hand on the forearm axis)",
    )
    p.add_argument(
        "--cut-at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="seconds after the hold at which the arm jumps to another pose (default: none)",
    )
    p.add_argument(
        "--leave-at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="seconds after the hold at which the arm leaves the view for about 1 s (default: none)",
    )
    p.add_argument("--no-frames", action="store_true", help="do not write frames/*.png")
    p.add_argument("--no-video", action="store_true", help="do not write video.mp4")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from armtrack.synth.sequence import SynthOptions, make_sequence, write_sequence

    opts = SynthOptions(
        motion=args.motion,
        seconds=args.seconds,
        speed=args.speed,
        seed=args.seed,
        fps=args.fps,
        width=args.width,
        height=args.height,
        bvh=args.bvh,
        start_time=args.start_time,
        shadows=not args.no_shadows,
        noise=args.noise,
        flicker=args.flicker,
        exposure_drift=args.exposure_drift,
        white_balance_drift=args.white_balance_drift,
        motion_blur=args.motion_blur,
        jpeg_quality=args.jpeg,
        background_frames=args.background_frames,
        hold_s=args.hold,
        cut_at=args.cut_at,
        leave_at=args.leave_at,
        camera_distance=args.camera_distance,
        camera_tilt_deg=args.camera_tilt,
        hfov_deg=args.hfov,
        camera_azimuth_deg=args.camera_azimuth,
        side=args.side,
        wrist_bend_deg=args.wrist_bend,
        other_arm=args.other_arm,
        sleeves=args.sleeves,
        look=args.look,
    )
    t0 = time.perf_counter()
    seq = make_sequence(opts)
    out = write_sequence(
        seq, Path(args.out_dir), video=not args.no_video, frames=not args.no_frames, progress=not args.quiet
    )
    dt = time.perf_counter() - t0
    print(
        f"armtrack synth: wrote {len(seq)} frames ({opts.motion}) to {out} in {dt:.1f} s "
        f"({dt / max(len(seq), 1) * 1000:.0f} ms/frame); person appears at frame "
        f"{seq.setup.background_frames}, motion starts at frame {seq.motion_start_frame}"
    )
    return 0
