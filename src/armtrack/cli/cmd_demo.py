"""``armtrack demo``: render a built-in synthetic sequence, track it and score it, in under a minute."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armtrack.cli import DefaultsFormatter
from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.errors import UserError


def speed_factor(text: str) -> float:
    """A positive speed factor from ``"0.5"`` or ``"1/3"`` (argparse type)."""
    from armtrack.eval.sweep import parse_factor

    try:
        value = parse_factor(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a factor like 0.5 or 1/3, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"the speed factor must be positive, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "demo",
        help="render a built-in synthetic sequence, track it and print the figures (no camera, no download)",
        description=(
            "Render a synthetic sequence (the paper's camera and pace, shadows and sensor noise on) in "
            "memory, track it from its start pose, score the track against the ground truth and print the "
            "figures (errors in cm and % of the camera distance) and the tracker's frames/s. "
            "Exits 0 whenever it ran, whatever the figures."
        ),
        formatter_class=DefaultsFormatter,
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="also write the sequence folder (video.mp4, frames/, setup.toml, truth.csv) and track.csv here",
    )
    p.add_argument("--seconds", type=float, default=6.0, help="duration of the motion after the 1 s hold, s")
    p.add_argument(
        "--motion",
        choices=("reach", "repeat", "wave", "mocap"),
        default="reach",
        help="reach: minimum-jerk reaches; repeat: moves between 4 marks (adds repeatability); wave; "
        "mocap: a BVH clip (--bvh, default the first clip in ../shared/data/mocap)",
    )
    p.add_argument("--bvh", type=Path, default=None, metavar="FILE", help="BVH clip for --motion mocap")
    p.add_argument(
        "--speed",
        type=speed_factor,
        default="1/3",
        help="time scale of the motion: 1 is natural speed, 1/3 the paper's slow pace",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the sequence")
    p.add_argument(
        "--plots", action="store_true", help="write PNG plots of the errors into DIR/plots (needs --out)"
    )
    p.add_argument("--json", action="store_true", help="print the evaluation as one JSON object instead")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--width", type=int, default=640, help=argparse.SUPPRESS)
    p.add_argument("--height", type=int, default=480, help=argparse.SUPPRESS)
    add_tracker_arguments(p)
    p.set_defaults(func=run)


def _read_frames(folder: Path, n: int) -> Iterator[NDArray[np.uint8]]:
    import cv2

    for i in range(n):
        path = folder / f"{i:06d}.png"
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise UserError(f"{path}: cannot read the frame just written")
        yield np.asarray(image, dtype=np.uint8)


def run(args: argparse.Namespace) -> int:
    from armtrack.eval.bench import score_track, track_sequence, usable_cores
    from armtrack.eval.report import format_table
    from armtrack.synth.sequence import SynthOptions, make_sequence, rendered_in_parallel, write_sequence

    if args.plots and args.out is None:
        raise UserError("demo: --plots writes into DIR/plots; give --out DIR")
    bvh = args.bvh
    if args.motion == "mocap" and bvh is None:
        from armtrack.eval.sweep import default_mocap_dir, mocap_clips

        clips = mocap_clips(default_mocap_dir())
        if not clips:
            raise UserError(f"demo: no BVH clips in {default_mocap_dir().resolve()}; give --bvh FILE")
        bvh = clips[0]
    tracker_options = tracker_options_from_args(args)
    synth = SynthOptions(
        motion=args.motion,
        seconds=args.seconds,
        speed=args.speed,
        seed=args.seed,
        bvh=bvh,
        width=args.width,
        height=args.height,
        **({} if args.background_frames is None else {"background_frames": args.background_frames}),
    )
    t_start = time.perf_counter()
    seq = make_sequence(synth)
    show = not args.no_progress and sys.stderr.isatty()
    renderers = 0
    if args.out is not None:
        # Render once: write the folder, then track its lossless PNG frames.
        write_sequence(seq, args.out, progress=show)
        images = _read_frames(Path(args.out) / "frames", len(seq))
    else:
        # Rendering is most of the demo's time: other processes render ahead, one per core this
        # process may use (at most 4; more would mostly cost their start), while this one tracks
        # (and, on a first run, compiles the tracker's kernels meanwhile).
        renderers = min(usable_cores() or 1, 4)
        images = rendered_in_parallel(seq, renderers)
    bar: Any = None
    if show:
        from tqdm import tqdm

        bar = tqdm(
            total=len(seq), desc="demo" if args.out is None else "tracking", unit="frame", file=sys.stderr
        )

    def tick(result: Any) -> None:
        bar.update(1)
        bar.set_postfix_str(result.status, refresh=False)

    try:
        track = track_sequence(
            seq, tracker_options, images=images, on_frame=tick if bar is not None else None
        )
    finally:
        if bar is not None:
            bar.close()
    ev = score_track(seq, track.results, out_dir=args.out)
    wall_s = time.perf_counter() - t_start
    first = seq.setup.background_frames
    fps = track.tracker_fps(first)
    n_tracked = len(seq) - first
    speed = "1/3" if abs(args.speed - 1 / 3) < 1e-9 else f"{args.speed:g}"
    what = (
        f"{args.motion}{'' if bvh is None else ' ' + Path(bvh).stem} at {speed}x natural speed, "
        f"{args.seconds:g} s of motion after a 1 s hold (seed {args.seed}), {synth.width}x{synth.height}, "
        f"{len(seq)} frames ({first} of empty room first)"
    )
    plots: list[Path] = []
    if args.plots:
        plots = _write_plots(args.out, seq.setup)
    if args.json:
        demo = {
            "sequence": what,
            "motion": args.motion,
            "speed": args.speed,
            "seconds": args.seconds,
            "seed": args.seed,
            "frames": len(seq),
            "tracker_fps": fps if np.isfinite(fps) else None,
            "wall_s": wall_s,
        }
        print(json.dumps({**ev.to_dict(), "demo": demo}, allow_nan=False))
        return 0
    print(f"armtrack demo: {what}")
    print(format_table(ev, track_path=None if args.out is None else Path(args.out) / "track.csv"))
    print(
        f"tracker: {fps:.0f} frames/s over {n_tracked} frames (whole per-frame path, this process"
        f"{f' beside {renderers} rendering' if renderers else ''}; `armtrack bench` times it on one "
        f"core); {'reading' if args.out else 'waiting for frames'} {track.render_s:.1f} s; "
        f"whole run {wall_s:.1f} s"
    )
    if args.out is not None:
        print(f"wrote {args.out} (sequence folder and track.csv)")
    if plots:
        print("plots: " + ", ".join(str(p) for p in plots))
    return 0


def _write_plots(out: Path, setup: Any) -> list[Path]:
    from armtrack.eval.metrics import align, score
    from armtrack.eval.plots import write_plots
    from armtrack.io.track_csv import JOINT_COLUMNS, read_table

    truth = read_table(out / "truth.csv", required=("frame", *JOINT_COLUMNS))
    track = read_table(out / "track.csv", required=("frame", *JOINT_COLUMNS))
    aligned = align(truth, track, setup)
    return write_plots(aligned, score(aligned, setup), setup, out / "plots")
