"""Running the tracker over synthetic sequences: scoring a run, and timing it on one core.

:func:`track_sequence` and :func:`score_track` serve ``armtrack demo`` and the robustness
sweep; :func:`measure` and :func:`run_isolated` serve ``armtrack bench``.

The benchmark times the whole per-frame path, from a decoded frame held in memory to the new
state: the wall-clock time of each :meth:`Tracker.process` call (``time.perf_counter``). The
frames are rendered beforehand with a fixed seed, so repeated runs see the same pixels; the
background-learning frames and ``warmup`` frames after them (which include building the
background model and learning the limb colours) are not timed. Nothing is cached on disk.
The frames are tracked ``repeat`` times (3 by default), each time by a new tracker, and the
fastest run is reported, as ``timeit`` reports the best of its repeats: the code's cost is the
same in every run (so are the tracks), and other work on a shared machine only adds to it.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.eval.metrics import EvalOptions, Evaluation, evaluate
from armtrack.eval.setup_error import SetupError, misstate
from armtrack.geometry.setup import Setup
from armtrack.io.track_csv import JOINT_COLUMNS, TrackWriter, read_table, write_truth
from armtrack.synth.sequence import Sequence, SynthOptions, make_sequence
from armtrack.tracking.result import FrameResult
from armtrack.tracking.tracker import Tracker, TrackerOptions

#: Environment variables that cap the thread pools of BLAS, OpenMP and friends at one thread;
#: they only take effect before numpy is imported, hence the subprocess.
THREAD_ENV = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "BLIS_NUM_THREADS",
)


# ---------------------------------------------------------------------------- tracking a sequence
@dataclass
class TrackRun:
    """The tracker's results over a sequence and the wall-clock time of its per-frame path.

    Attributes
    ----------
    results : list of FrameResult
        One per frame, in order.
    frame_s : (N,) array
        Seconds spent in ``Tracker.process`` per frame.
    render_s : float
        Seconds spent rendering (or reading) the frames.
    """

    results: list[FrameResult]
    frame_s: NDArray[np.float64]
    render_s: float

    def tracker_fps(self, first_frame: int) -> float:
        """Frames per second of the tracker over the frames from ``first_frame`` on (NaN if none)."""
        total = float(np.sum(self.frame_s[first_frame:]))
        n = len(self.frame_s) - first_frame
        return n / total if n > 0 and total > 0 else float("nan")


def track_sequence(
    seq: Sequence,
    tracker_options: TrackerOptions | None = None,
    *,
    images: Iterable[NDArray[np.uint8]] | None = None,
    on_frame: Callable[[FrameResult], None] | None = None,
    setup: Setup | None = None,
) -> TrackRun:
    """Track every frame of ``seq``, rendering each once (or taking it from ``images``).

    Parameters
    ----------
    seq : Sequence
        The synthetic sequence.
    tracker_options : TrackerOptions, optional
        Default: ``TrackerOptions()``.
    images : iterable of (H, W, 3) uint8 BGR arrays, optional
        The sequence's frames already rendered (e.g. read back from its folder), from its first
        on; where they end before the sequence does, so does the track. Default: render them.
    on_frame : callable, optional
        Called with each result (for a progress bar).
    setup : Setup, optional
        What the tracker is told of the scene (default: the sequence's own, the truth; see
        :func:`armtrack.eval.setup_error.misstate` for one a user would measure).
    """
    tracker = Tracker(setup if setup is not None else seq.setup, tracker_options or TrackerOptions())
    fps = seq.opts.fps
    results: list[FrameResult] = []
    frame_s = np.zeros(len(seq))
    render_s = 0.0
    source = iter(images) if images is not None else None
    for i in range(len(seq)):
        t0 = time.perf_counter()
        image = seq.render(i) if source is None else next(source, None)
        if image is None:
            frame_s = frame_s[:i]
            break
        t1 = time.perf_counter()
        result = tracker.process(image, i / fps, i)
        frame_s[i] = time.perf_counter() - t1
        render_s += t1 - t0
        results.append(result)
        if on_frame is not None:
            on_frame(result)
    return TrackRun(results, frame_s, render_s)


def score_synthetic(
    options: SynthOptions, tracker_options: TrackerOptions | None = None, *, error: SetupError | None = None
) -> Evaluation:
    """Render the sequence ``options`` describe, track it and score it (:func:`track_sequence`,
    :func:`score_track`); with ``error``, the tracker is told the setup that far off the truth."""
    seq = make_sequence(options)
    setup = misstate(seq.setup, error) if error is not None else None
    return score_track(seq, track_sequence(seq, tracker_options, setup=setup).results)


def write_track(path: str | Path, results: Iterable[FrameResult], *, first_frame: int = 0) -> Path:
    """Write the track CSV of FORMATS.md from the results of frames ``first_frame`` on."""
    path = Path(path)
    with path.open("w", encoding="utf-8", newline="") as fh:
        writer = TrackWriter(fh)
        for result in results:
            if result.frame >= first_frame:
                writer.write(result)
    return path


def write_truth_of(seq: Sequence, path: str | Path) -> Path:
    """Write the truth CSV of ``seq`` (as :func:`write_sequence` does, without rendering a frame)."""
    tr = seq.truth
    write_truth(
        path,
        (
            (
                int(tr.frame[i]),
                float(tr.time_s[i]),
                tr.elbow[i],
                tr.wrist[i],
                tr.hand[i],
                int(tr.mark[i]) if tr.mark[i] >= 0 else None,
            )
            for i in range(len(tr))
        ),
    )
    return Path(path)


def score_track(
    seq: Sequence,
    results: Iterable[FrameResult],
    *,
    out_dir: str | Path | None = None,
    options: EvalOptions | None = None,
) -> Evaluation:
    """Score the results against the sequence's truth with :func:`armtrack.eval.metrics.evaluate`.

    The track and truth go through their CSV files (in ``out_dir`` when given, else in a
    temporary folder that is removed), so the figures are exactly those of ``armtrack eval``.
    When ``out_dir`` is given it must already hold ``truth.csv`` (see
    :func:`armtrack.synth.sequence.write_sequence`).
    """
    first = seq.setup.background_frames
    if out_dir is not None:
        out = Path(out_dir)
        track_path = write_track(out / "track.csv", results, first_frame=first)
        truth = read_table(out / "truth.csv", required=("frame", *JOINT_COLUMNS))
        track = read_table(track_path, required=("frame", *JOINT_COLUMNS))
        return evaluate(truth, track, seq.setup, options=options)
    with tempfile.TemporaryDirectory(prefix="armtrack-") as tmp:
        write_truth_of(seq, Path(tmp) / "truth.csv")
        track_path = write_track(Path(tmp) / "track.csv", results, first_frame=first)
        truth = read_table(Path(tmp) / "truth.csv", required=("frame", *JOINT_COLUMNS))
        track = read_table(track_path, required=("frame", *JOINT_COLUMNS))
        return evaluate(truth, track, seq.setup, options=options)


# ---------------------------------------------------------------------------- the benchmark
@dataclass(frozen=True)
class BenchOptions:
    """What ``armtrack bench`` times.

    Attributes
    ----------
    frames : int
        Frames timed (after the background and warm-up frames).
    warmup : int
        Frames tracked but not timed after the background-learning frames.
    seconds : float or None
        Motion duration of the sequence, s; None: just long enough for the frames.
    speed : float
        Time scale of the motion (1/3 is the paper's pace).
    repeat : int
        Times the same frames are tracked, each time by a new tracker; the figures are those of
        the fastest run (on a shared machine the others were slowed by other work: the tracks
        are the same every time).
    """

    frames: int = 300
    warmup: int = 10
    seconds: float | None = None
    speed: float = 1.0 / 3.0
    motion: str = "reach"
    seed: int = 0
    width: int = 640
    height: int = 480
    repeat: int = 3

    def validate(self) -> None:
        """Raise UserError with one line for the first bad value."""
        if self.repeat < 1:
            raise UserError(f"bench: --repeat must be at least 1, got {self.repeat}")
        if self.frames < 1:
            raise UserError(f"bench: --frames must be at least 1, got {self.frames}")
        if self.warmup < 0:
            raise UserError(f"bench: --warmup must be 0 or more, got {self.warmup}")
        if self.seconds is not None and not self.seconds > 0:
            raise UserError(f"bench: --seconds must be positive, got {self.seconds}")
        if not self.speed > 0:
            raise UserError(f"bench: --speed must be positive, got {self.speed}")

    def synth_options(self) -> SynthOptions:
        """The sequence: background, hold and motion long enough for warm-up plus timed frames."""
        base = SynthOptions(
            motion=self.motion, speed=self.speed, seed=self.seed, width=self.width, height=self.height
        )
        hold = int(round(base.hold_s * base.fps))
        needed_s = max((self.warmup + self.frames - hold) / base.fps, 1.0)
        seconds = math.ceil(needed_s * 10.0) / 10.0 if self.seconds is None else self.seconds
        opts = replace(base, seconds=seconds)
        have = hold + int(round(seconds * base.fps))
        if have < self.warmup + self.frames:
            raise UserError(
                f"bench: --seconds {seconds:g} gives {have} frames after the background, fewer than "
                f"--warmup {self.warmup} + --frames {self.frames}; give a longer --seconds or omit it"
            )
        return opts


@dataclass(frozen=True)
class BenchResult:
    """The timing of the tracker's per-frame path (milliseconds, frames per second).

    ``stage_ms`` holds each stage's mean over all timed frames, counting 0 for a frame without
    it (the search runs only while the arm is lost or the outline agrees poorly). With repeated
    runs, every figure is the fastest run's; ``fps_runs`` holds each run's frames per second.
    """

    fps: float
    frame_ms_mean: float
    frame_ms_p50: float
    frame_ms_p95: float
    stage_ms: dict[str, float]
    frames: int
    warmup: int
    background_frames: int
    tracked_share: float
    render_s: float
    width: int
    height: int
    motion: str
    speed: float
    seed: int
    pinning: str
    machine: dict[str, Any] = field(default_factory=dict)
    fps_runs: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (NaN as None)."""
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        out["stage_ms"] = {k: (v if math.isfinite(v) else None) for k, v in self.stage_ms.items()}
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BenchResult:
        values: dict[str, Any] = {k: (float("nan") if v is None else v) for k, v in data.items()}
        values["stage_ms"] = {k: float("nan" if v is None else v) for k, v in data["stage_ms"].items()}
        return cls(**values)


def usable_cores() -> int:
    """How many CPUs this process may run on (its affinity where the OS has one), 0 if unknown."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 0


def machine_info() -> dict[str, Any]:
    """CPU count and the versions that matter for speed."""
    import cv2

    return {
        "cpu_count": os.cpu_count(),
        "cpus_usable": usable_cores(),
        "cpu": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "platform": platform.platform(),
    }


def limit_threads() -> str:
    """Make this process's libraries use one thread (what can be done after numpy's import)."""
    import cv2

    cv2.setNumThreads(1)
    notes = ["cv2.setNumThreads(1)"]
    try:
        from threadpoolctl import threadpool_limits  # optional

        threadpool_limits(1)
        notes.append("threadpoolctl limits 1")
    except ImportError:
        pass
    if all(os.environ.get(name) == "1" for name in THREAD_ENV):
        notes.append("OMP_NUM_THREADS, OPENBLAS_NUM_THREADS, MKL_NUM_THREADS etc. = 1")
    try:
        cores = sorted(os.sched_getaffinity(0))
        notes.append(f"CPU affinity {{{','.join(str(c) for c in cores)}}}")
    except AttributeError:
        pass
    return "; ".join(notes)


def measure(
    opts: BenchOptions,
    tracker_options: TrackerOptions | None = None,
    *,
    pinning: str = "",
    progress: Callable[[str, int, int], None] | None = None,
) -> BenchResult:
    """Render the frames, then time the tracker over them in this process.

    Parameters
    ----------
    progress : callable, optional
        Called as ``progress(stage, done, total)`` while rendering and tracking.
    """
    opts.validate()
    seq = make_sequence(opts.synth_options())
    n_bg = seq.setup.background_frames
    n = n_bg + opts.warmup + opts.frames
    t0 = time.perf_counter()
    images = []
    for i in range(n):
        images.append(seq.render(i))
        if progress is not None:
            progress("render", i + 1, n)
    render_s = time.perf_counter() - t0
    timed = slice(n_bg + opts.warmup, n)

    def tracked(result: FrameResult) -> None:
        if progress is not None:
            progress("track", result.frame + 1, n)

    runs = [track_sequence(seq, tracker_options, images=images, on_frame=tracked) for _ in range(opts.repeat)]
    fps_runs = [run.tracker_fps(timed.start) for run in runs]
    fastest = int(np.argmax(fps_runs))
    results, frame_s = runs[fastest].results, runs[fastest].frame_s
    ms = 1e3 * frame_s[timed]
    timed_results = results[timed]
    keys: list[str] = []
    for r in timed_results:
        keys += [k for k in r.stage_ms if k not in keys]
    # per timed frame, 0 where a frame had no such stage (a search runs on few frames), so that the
    # stages add up to no more than the frame's mean
    stage_ms = {k: float(np.mean([r.stage_ms.get(k, 0.0) for r in timed_results])) for k in keys}
    return BenchResult(
        fps=fps_runs[fastest],
        frame_ms_mean=float(np.mean(ms)),
        frame_ms_p50=float(np.percentile(ms, 50)),
        frame_ms_p95=float(np.percentile(ms, 95)),
        stage_ms=stage_ms,
        frames=len(ms),
        warmup=opts.warmup,
        background_frames=n_bg,
        tracked_share=float(np.mean([r.status == "tracking" for r in timed_results])),
        render_s=render_s,
        width=seq.setup.camera.width,
        height=seq.setup.camera.height,
        motion=opts.motion,
        speed=opts.speed,
        seed=opts.seed,
        pinning=pinning,
        machine=machine_info(),
        fps_runs=fps_runs,
    )


def _pick_core() -> int | None:
    try:
        return max(os.sched_getaffinity(0))
    except (AttributeError, ValueError):
        return None


def run_isolated(
    opts: BenchOptions, tracker_options: TrackerOptions | None = None, *, core: int | None = None
) -> BenchResult:
    """Time the tracker in a fresh Python pinned to one CPU core, its thread pools capped at one.

    The child gets ``OMP_NUM_THREADS=1`` and the like before numpy loads, and
    ``os.sched_setaffinity`` to ``core`` (default: the last usable core) where the system has it.

    Raises
    ------
    UserError
        If the child fails (its last error line is quoted).
    """
    opts.validate()
    if core is None:
        core = _pick_core()
    env = dict(os.environ)
    env.update({name: "1" for name in THREAD_ENV})
    preexec = None
    if core is not None and hasattr(os, "sched_setaffinity"):
        chosen = core

        def preexec() -> None:
            os.sched_setaffinity(0, {chosen})

    else:
        core = None
    payload = pickle.dumps((opts, tracker_options or TrackerOptions(), core))
    proc = subprocess.run(
        [sys.executable, "-m", "armtrack.eval.bench"],
        input=payload,
        capture_output=True,
        env=env,
        preexec_fn=preexec,  # noqa: PLW1509 (the parent runs no threads here)
        check=False,
    )
    if proc.returncode != 0:
        lines = proc.stderr.decode("utf-8", "replace").strip().splitlines()
        raise UserError(f"bench: the measuring subprocess failed: {lines[-1] if lines else proc.returncode}")
    try:
        return BenchResult.from_dict(json.loads(proc.stdout.decode("utf-8")))
    except (ValueError, TypeError) as exc:
        raise UserError(f"bench: the measuring subprocess gave no result ({exc})") from None


def _child_main() -> int:
    # Run as ``python -m``, this file is ``__main__``: use the package's module so the options
    # unpickled from the parent and the functions here are the same classes.
    from armtrack.eval import bench

    opts, tracker_options, core = pickle.loads(sys.stdin.buffer.read())
    note = bench.limit_threads()
    where = (
        f"subprocess pinned to CPU core {core}" if core is not None else "subprocess (no CPU pinning here)"
    )
    result = bench.measure(opts, tracker_options, pinning=f"{where}; {note}")
    sys.stdout.write(json.dumps(result.to_dict(), allow_nan=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(_child_main())
