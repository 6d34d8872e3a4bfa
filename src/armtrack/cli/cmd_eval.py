"""`armtrack eval`: score a track CSV against a sequence's ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armtrack.cli import DefaultsFormatter
from armtrack.errors import UserError
from armtrack.eval.metrics import EvalOptions, align, score
from armtrack.eval.report import format_table, to_json
from armtrack.io.setup import load_setup
from armtrack.io.track_csv import JOINT_COLUMNS, Table, read_table


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "eval",
        help="score a track CSV against ground truth (3D error, line of sight, repeatability, losses)",
        description=(
            "Score TRACK_CSV against the truth.csv and setup.toml of SEQ_DIR (or --truth and --setup). "
            "Errors in metres/percent, times in seconds. A track with hand_std_* columns is also "
            "scored on how honest those standard deviations are."
        ),
        formatter_class=DefaultsFormatter,
    )
    p.add_argument("track", metavar="TRACK_CSV", type=Path, help="track CSV (FORMATS.md)")
    p.add_argument(
        "seq_dir",
        metavar="SEQ_DIR",
        type=Path,
        nargs="?",
        default=None,
        help="sequence folder holding truth.csv and setup.toml",
    )
    p.add_argument(
        "--truth", metavar="FILE", type=Path, default=None, help="truth CSV (instead of SEQ_DIR/truth.csv)"
    )
    p.add_argument(
        "--setup", metavar="FILE", type=Path, default=None, help="setup TOML (instead of SEQ_DIR/setup.toml)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--plots", metavar="DIR", type=Path, default=None, help="write PNG plots into DIR")
    p.add_argument(
        "--skip-seconds",
        metavar="S",
        type=float,
        default=0.0,
        help="settling period skipped after the start frame, seconds",
    )
    p.add_argument(
        "--hold-settle",
        metavar="S",
        type=float,
        default=0.3,
        help="settling period dropped at the start of each hold at a mark, seconds",
    )
    p.add_argument(
        "--loss-threshold",
        metavar="M",
        type=float,
        default=0.10,
        help="hand-tip error at and above which a frame counts as lost, metres",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    seq: Path | None = args.seq_dir
    if seq is not None and not seq.is_dir():
        raise UserError(f"{seq}: sequence folder not found")
    truth_path = args.truth or (seq / "truth.csv" if seq is not None else None)
    setup_path = args.setup or (seq / "setup.toml" if seq is not None else None)
    if truth_path is None or setup_path is None:
        raise UserError("eval: give SEQ_DIR, or both --truth FILE and --setup FILE")
    options = EvalOptions(
        skip_seconds=args.skip_seconds, hold_settle_s=args.hold_settle, loss_threshold_m=args.loss_threshold
    )
    if args.plots is not None and args.plots.exists() and not args.plots.is_dir():
        raise UserError(f"--plots {args.plots} is a file: give a folder for the plots")
    setup = load_setup(setup_path)
    truth = read_table(truth_path, required=("frame", *JOINT_COLUMNS))
    track = read_table(args.track, required=("frame", *JOINT_COLUMNS))
    aligned = align(truth, track, setup, options=options)
    for line in coverage_warnings(truth, track, aligned.frame):
        print(f"armtrack: warning: {line}", file=sys.stderr)
    ev = score(aligned, setup, options=options)
    if args.json:
        print(to_json(ev))
    else:
        print(format_table(ev, track_path=args.track))
    if args.plots is not None:
        from armtrack.eval.plots import write_plots

        written = write_plots(aligned, ev, setup, args.plots, options=options)
        if not args.json:
            print("plots: " + ", ".join(str(p) for p in written))
    return 0


def coverage_warnings(truth: Table, track: Table, scored: NDArray[np.int64]) -> list[str]:
    """What a user should know about how the track's rows meet the truth's: none at all, some of
    the scored frames without a row (they count as lost), rows for frames the truth lacks (the
    track of another sequence?)."""
    frames = track.columns["frame"]
    frames = frames[np.isfinite(frames)].astype(np.int64)
    if len(frames) == 0:
        return ["the track has no rows: every frame scored counts as lost"]
    out = []
    missing = int(np.count_nonzero(~np.isin(scored, frames)))
    if missing:
        out.append(
            f"the track has no row for {missing} of the {len(scored)} frames scored (they count as lost)"
        )
    truth_frames = truth.columns["frame"]
    extra = int(np.count_nonzero(~np.isin(frames, truth_frames[np.isfinite(truth_frames)].astype(np.int64))))
    if extra:
        out.append(
            f"{extra} of the track's {len(frames)} rows are for frames the truth does not have "
            "(is it the track of another sequence?)"
        )
    return out
