"""``armtrack bench``: the tracker's speed on one core, and (``--sweep``) its robustness against speed."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from armtrack.cli import DefaultsFormatter
from armtrack.cli.cmd_demo import speed_factor
from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.errors import UserError

#: Options of the timing alone and of the sweep alone (by argparse ``dest``); a value other than
#: the default given to the other mode is refused (the default given explicitly passes unseen).
_TIMING = ("frames", "warmup", "speed", "seed", "repeat", "in_process")
_SWEEP = ("speeds", "plot", "mocap_dir", "reaches", "workers", "quick")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "bench",
        help="frames per second of the tracker on one core; --sweep: tracking against motion speed",
        description=(
            "Time the tracker's whole per-frame path (decoded frame to new state) over a 640x480 "
            "synthetic sequence rendered beforehand, on one CPU core, and report frames/s, per-frame "
            "milliseconds and the milliseconds of each stage. With --sweep, track the mocap clips and "
            "a few reaches at several speed factors and report tracked share and hand-tip error "
            "against speed. Times in seconds unless stated."
        ),
        formatter_class=DefaultsFormatter,
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--frames", type=int, default=300, help="frames timed (after background and warm-up)")
    p.add_argument(
        "--warmup", type=int, default=10, help="frames tracked but not timed after the background frames"
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="motion duration of each sequence, s (None: for the timing just enough for --frames; "
        "for the sweep 8, or 4 with --quick)",
    )
    p.add_argument(
        "--speed", type=speed_factor, default="1/3", help="bench: speed factor of the motion (1 = natural)"
    )
    p.add_argument("--seed", type=int, default=0, help="bench: random seed of the sequence")
    p.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="bench: track the same frames this many times and report the fastest run (the tracks "
        "are the same; on a shared machine the slower runs were disturbed)",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="bench: measure in this process (cv2.setNumThreads(1) only) instead of a subprocess "
        "pinned to one core with BLAS/OpenMP threads capped at 1",
    )
    p.add_argument("--width", type=int, default=640, help=argparse.SUPPRESS)
    p.add_argument("--height", type=int, default=480, help=argparse.SUPPRESS)
    g = p.add_argument_group("robustness sweep")
    g.add_argument("--sweep", action="store_true", help="run the robustness sweep instead of the timing")
    g.add_argument(
        "--speeds",
        default="0.33,0.5,1,1.5,2,3",
        help="speed factors to sweep, comma-separated (1 = natural speed; fractions like 1/3 allowed)",
    )
    g.add_argument("--plot", type=Path, default=None, metavar="FILE.png", help="write the sweep's plot here")
    g.add_argument(
        "--mocap-dir",
        type=Path,
        default=None,
        help="folder of BVH clips (None: ../shared/data/mocap beside the project root)",
    )
    g.add_argument("--reaches", type=int, default=3, help="reach sequences per speed (seeds 0..N-1)")
    g.add_argument("--workers", type=int, default=2, help="worker processes over (sequence, speed) jobs")
    g.add_argument("--quick", action="store_true", help="2 clips, 1 reach, 4 s each (for tests and CI)")
    add_tracker_arguments(p)
    p.set_defaults(func=run)
    # the defaults as parsed (a string default goes through its option's type, as "1/3" does)
    defaults = vars(p.parse_args([]))
    p.set_defaults(mode_defaults={dest: defaults[dest] for dest in _TIMING + _SWEEP})


def _refuse_other_mode(args: argparse.Namespace) -> None:
    """A timing option given to the sweep, or a sweep option to the timing, is a mistake the
    user should hear of rather than have ignored."""
    other = _TIMING if args.sweep else _SWEEP
    given = [d for d in other if getattr(args, d) != args.mode_defaults[d]]
    if given:
        flags = ", ".join("--" + d.replace("_", "-") for d in given)
        mode = "the timing (without --sweep)" if args.sweep else "the sweep (--sweep)"
        verb = "applies" if len(given) == 1 else "apply"
        raise UserError(f"bench: {flags} {verb} only to {mode}")


def _progress_bar(total: int, desc: str) -> Any:
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame" if desc != "sweep" else "seq", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    if args.background_frames is not None:
        raise UserError("bench: --background-frames does not apply (the synthetic sequence has 40)")
    _refuse_other_mode(args)
    tracker_options = tracker_options_from_args(args)
    if args.sweep:
        return _run_sweep(args, tracker_options)
    return _run_bench(args, tracker_options)


def _run_bench(args: argparse.Namespace, tracker_options: Any) -> int:
    from armtrack.eval.bench import BenchOptions, limit_threads, measure, run_isolated

    opts = BenchOptions(
        frames=args.frames,
        warmup=args.warmup,
        seconds=args.seconds,
        speed=args.speed,
        seed=args.seed,
        width=args.width,
        height=args.height,
        repeat=args.repeat,
    )
    opts.validate()
    t0 = time.perf_counter()
    if args.in_process:
        n_bg = opts.synth_options().background_frames
        bar = _progress_bar((1 + opts.repeat) * (n_bg + opts.warmup + opts.frames), "bench")

        def progress(stage: str, done: int, total: int) -> None:
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(stage, refresh=False)

        note = "in this process, not pinned; " + limit_threads()
        try:
            result = measure(opts, tracker_options, pinning=note, progress=progress)
        finally:
            if bar is not None:
                bar.close()
    else:
        if sys.stderr.isatty():
            print(
                "armtrack bench: rendering and timing in a subprocess pinned to one core...", file=sys.stderr
            )
        result = run_isolated(opts, tracker_options)
    wall_s = time.perf_counter() - t0
    if args.json:
        print(json.dumps({**result.to_dict(), "wall_s": wall_s}, allow_nan=False))
        return 0
    print(_bench_table(result, wall_s))
    return 0


def _bench_table(r: Any, wall_s: float) -> str:
    m = r.machine
    speed = "1/3" if abs(r.speed - 1 / 3) < 1e-9 else f"{r.speed:g}"
    lines = [
        f"armtrack bench: {r.frames} frames of {r.width}x{r.height} ({r.motion} at {speed}x, seed {r.seed}), "
        f"after {r.background_frames} background and {r.warmup} warm-up frames",
        f"one core: {r.pinning}",
        f"tracker: {r.fps:.0f} frames/s over the whole per-frame path "
        f"(mean {r.frame_ms_mean:.2f} ms, p50 {r.frame_ms_p50:.2f} ms, p95 {r.frame_ms_p95:.2f} ms); "
        f"status tracking on {100 * r.tracked_share:.0f} % of the frames timed",
    ]
    if len(r.fps_runs) > 1:
        runs = ", ".join(f"{f:.0f}" for f in r.fps_runs)
        lines.append(f"the fastest of {len(r.fps_runs)} runs over the same frames ({runs} frames/s)")
    lines += [
        "",
        f"{'stage':<14}{'mean ms':>9}",
        f"{'-' * 14}{'-' * 9:>9}",
    ]
    for key, ms in r.stage_ms.items():
        lines.append(f"{key:<14}{ms:>9.3f}")
    other = r.frame_ms_mean - sum(r.stage_ms.values())
    lines.append(f"{'(other)':<14}{other:>9.3f}")
    lines.append(f"{'whole frame':<14}{r.frame_ms_mean:>9.3f}")
    lines.append("")
    lines.append(
        f"machine: {m.get('cpu_count')} CPUs ({m.get('cpu')}), Python {m.get('python')}, "
        f"numpy {m.get('numpy')}, OpenCV {m.get('opencv')}; rendering took {r.render_s:.1f} s, "
        f"the whole run {wall_s:.1f} s"
    )
    return "\n".join(lines)


def _run_sweep(args: argparse.Namespace, tracker_options: Any) -> int:
    from armtrack.eval.sweep import (
        aggregate,
        default_mocap_dir,
        format_sweep,
        mocap_clips,
        parse_speeds,
        plot_sweep,
        run_sweep,
        sweep_jobs,
        sweep_json,
    )

    speeds = parse_speeds(args.speeds)
    if args.mocap_dir is not None and not Path(args.mocap_dir).is_dir():
        raise UserError(f"bench: --mocap-dir {args.mocap_dir} is not a folder")
    if args.plot is not None:
        _check_plot_path(args.plot)
    mocap_dir = args.mocap_dir if args.mocap_dir is not None else default_mocap_dir()
    clips = mocap_clips(mocap_dir)
    n_reach = args.reaches
    if n_reach < 0 or args.workers < 1:
        raise UserError("bench: --reaches must be 0 or more and --workers at least 1")
    seconds = args.seconds if args.seconds is not None else (4.0 if args.quick else 8.0)
    if args.quick:
        clips = clips[:2]
        n_reach = min(n_reach, 1)
    if not clips:
        print(
            f"armtrack bench: no mocap clips (*.bvh) in {Path(mocap_dir).resolve()}; "
            "sweeping the reaches only (give --mocap-dir DIR)",
            file=sys.stderr,
        )
    if not clips and n_reach == 0:
        raise UserError("bench: nothing to sweep (no mocap clips and --reaches 0)")
    jobs = sweep_jobs(
        speeds, clips=clips, reach_seeds=range(n_reach), seconds=seconds, width=args.width, height=args.height
    )
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="sweep", unit="seq", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        results = run_sweep(
            jobs, tracker_options, workers=args.workers, on_result=(lambda _r: bar.update(1)) if bar else None
        )
    finally:
        if bar is not None:
            bar.close()
    wall_s = time.perf_counter() - t0
    rows = aggregate(results)
    names = list(dict.fromkeys(job.name for job in jobs))
    if args.json:
        print(sweep_json(rows, results, wall_s=wall_s))
    else:
        print(format_sweep(rows, sequences=names, wall_s=wall_s))
    if args.plot is not None:
        written = plot_sweep(rows, args.plot)
        if not args.json:
            print(f"plot: {written}")
    return 0


def _check_plot_path(path: Path) -> None:
    """Raise a UserError before the sweep (minutes of it) where its plot could not be saved."""
    from matplotlib.figure import Figure

    kinds = Figure().canvas.get_supported_filetypes()
    kind = path.suffix.lower().lstrip(".")
    if kind not in kinds:
        endings = ", ".join("." + k for k in sorted(kinds))
        raise UserError(f"bench: --plot {path}: give a file name ending in one of {endings}")
    if path.is_dir():
        raise UserError(f"bench: --plot {path} is a folder: give a file name")
