"""The robustness sweep of ``armtrack bench --sweep``: how tracking degrades with the motion's speed.

For each speed factor (1 is natural speed, 1/3 the paper's pace), every mocap clip and a few
minimum-jerk reaches are rendered, tracked and scored. Per speed, over the sequences:

``tracked_share``
    The share of all scored frames whose hand-tip error is under 10 cm (pooled over frames).
``hand_in_view_share``, ``tracked_in_view_share``
    The share of all scored frames whose true hand tip is in the image, and the tracked share
    over those frames alone (pooled likewise): where the hand is out of view the tracker can only
    carry the forearm on from what it sees of it.
``no_loss_share``
    The share of sequences with no such loss at all (``time_to_first_loss_s`` is None).
``hand_rms_median_m``
    The median over sequences of the hand-tip 3D RMS error.

Tracking *fails* at a speed where fewer than half the sequences are free of loss or the
tracked share is under 90 %; the first failing speed is the lowest such speed.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armtrack.errors import UserError
from armtrack.tracking.tracker import TrackerOptions

#: The paper's pace: its users moved about three times slower than normal.
PAPER_SPEED = 1.0 / 3.0
DEFAULT_SPEEDS = (0.33, 0.5, 1.0, 1.5, 2.0, 3.0)
MIN_NO_LOSS_SHARE = 0.5
MIN_TRACKED_SHARE = 0.9


def default_mocap_dir() -> Path:
    """``../shared/data/mocap`` beside the project root."""
    import armtrack

    return Path(armtrack.__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"


@dataclass(frozen=True)
class SweepJob:
    """One sequence at one speed (seconds of motion, after the background and the hold)."""

    name: str
    motion: str
    speed: float
    seconds: float
    seed: int = 0
    bvh: str | None = None
    width: int = 640
    height: int = 480


@dataclass(frozen=True)
class SeqResult:
    """The figures of one tracked sequence (metres, seconds, shares in 0..1)."""

    name: str
    speed: float
    n_frames: int
    tracked_share: float
    time_to_first_loss_s: float | None
    hand_rms_m: float | None
    los_p95_pct: float | None
    status_lost_share: float | None
    hand_in_view_share: float
    tracked_in_view_share: float | None
    wall_s: float = 0.0

    @property
    def no_loss(self) -> bool:
        return self.time_to_first_loss_s is None


@dataclass(frozen=True)
class SpeedRow:
    """The sweep's figures at one speed factor."""

    speed: float
    n_sequences: int
    tracked_share: float
    no_loss_share: float
    hand_rms_median_m: float | None
    hand_in_view_share: float
    tracked_in_view_share: float | None
    fails: bool


def parse_factor(text: str) -> float:
    """A number from ``"0.5"`` or a fraction such as ``"1/3"``.

    Raises
    ------
    ValueError
        If the text is neither (or the fraction divides by zero).
    """
    if "/" in text:
        num, den = text.split("/", 1)
        if float(den) == 0.0:
            raise ValueError(f"division by zero in {text!r}")
        return float(num) / float(den)
    return float(text)


def parse_speeds(text: str) -> tuple[float, ...]:
    """``"0.33,0.5,1"`` (fractions like ``1/3`` allowed) to sorted unique positive factors."""
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            value = parse_factor(part)
        except ValueError:
            raise UserError(f"--speeds expects factors like 0.33,0.5,1, got {text!r}") from None
        if not value > 0 or not math.isfinite(value):
            raise UserError(f"--speeds factors must be positive, got {part!r}")
        out.append(value)
    if not out:
        raise UserError("--speeds is empty")
    return tuple(sorted(set(out)))


def mocap_clips(mocap_dir: str | Path) -> list[Path]:
    """The BVH files in ``mocap_dir``, sorted by name (empty if the folder is missing)."""
    folder = Path(mocap_dir)
    return sorted(folder.glob("*.bvh")) if folder.is_dir() else []


def sweep_jobs(
    speeds: Iterable[float],
    *,
    clips: Sequence[str | Path],
    reach_seeds: Sequence[int] = (0, 1, 2),
    seconds: float = 8.0,
    width: int = 640,
    height: int = 480,
) -> list[SweepJob]:
    """One job per (sequence, speed): every clip (mocap) and every reach seed at every speed."""
    jobs = []
    for speed in speeds:
        for clip in clips:
            name = Path(clip).stem
            jobs.append(SweepJob(name, "mocap", speed, seconds, 0, str(clip), width, height))
        for seed in reach_seeds:
            jobs.append(SweepJob(f"reach-{seed}", "reach", speed, seconds, seed, None, width, height))
    return jobs


def run_job(job: SweepJob, tracker_options: TrackerOptions | None = None) -> SeqResult:
    """Render, track and score one sequence."""
    from armtrack.eval.bench import score_synthetic
    from armtrack.synth.sequence import SynthOptions

    t0 = time.perf_counter()
    options = SynthOptions(
        motion=job.motion,
        speed=job.speed,
        seconds=job.seconds,
        seed=job.seed,
        bvh=job.bvh,
        width=job.width,
        height=job.height,
    )
    ev = score_synthetic(options, tracker_options)
    return SeqResult(
        name=job.name,
        speed=job.speed,
        n_frames=ev.n_frames,
        tracked_share=ev.tracked_share,
        time_to_first_loss_s=ev.time_to_first_loss_s,
        hand_rms_m=ev.hand_rms_m if math.isfinite(ev.hand_rms_m) else None,
        los_p95_pct=ev.los_p95_pct if math.isfinite(ev.los_p95_pct) else None,
        status_lost_share=ev.status_lost_share,
        hand_in_view_share=ev.hand_in_view_share,
        tracked_in_view_share=ev.tracked_in_view_share,
        wall_s=time.perf_counter() - t0,
    )


def _init_worker() -> None:
    import cv2

    cv2.setNumThreads(1)  # the pool already uses every core


def _run_job_star(args: tuple[SweepJob, TrackerOptions | None]) -> SeqResult:
    return run_job(*args)


def run_sweep(
    jobs: Sequence[SweepJob],
    tracker_options: TrackerOptions | None = None,
    *,
    workers: int = 2,
    on_result: Callable[[SeqResult], None] | None = None,
) -> list[SeqResult]:
    """Run the jobs on a pool of ``workers`` processes (1: in this process), in the jobs' order."""
    payload = [(job, tracker_options) for job in jobs]
    results: list[SeqResult] = []
    if workers <= 1 or len(jobs) <= 1:
        for item in payload:
            results.append(_run_job_star(item))
            if on_result is not None:
                on_result(results[-1])
        return results
    import multiprocessing

    by_key: dict[tuple[str, float], SeqResult] = {}
    with multiprocessing.get_context("spawn").Pool(workers, initializer=_init_worker) as pool:
        for result in pool.imap_unordered(_run_job_star, payload):
            by_key[(result.name, result.speed)] = result
            if on_result is not None:
                on_result(result)
    return [by_key[(job.name, job.speed)] for job in jobs]


def aggregate(
    results: Iterable[SeqResult],
    *,
    min_no_loss_share: float = MIN_NO_LOSS_SHARE,
    min_tracked_share: float = MIN_TRACKED_SHARE,
) -> list[SpeedRow]:
    """The per-speed figures (see the module docstring), sorted by speed."""
    by_speed: dict[float, list[SeqResult]] = {}
    for r in results:
        by_speed.setdefault(r.speed, []).append(r)
    rows = []
    for speed in sorted(by_speed):
        group = by_speed[speed]
        frames = np.array([r.n_frames for r in group], dtype=float)
        shares = np.array([r.tracked_share for r in group], dtype=float)
        tracked = float(np.average(shares, weights=frames)) if np.sum(frames) > 0 else 0.0
        no_loss = float(np.mean([r.no_loss for r in group]))
        errors = [r.hand_rms_m for r in group if r.hand_rms_m is not None and math.isfinite(r.hand_rms_m)]
        rms = float(np.median(errors)) if errors else None
        fails = no_loss < min_no_loss_share or tracked < min_tracked_share
        # the frames with the hand in view, and the tracked share over them, pooled likewise (a
        # sequence with none in view has no share there, and weighs nothing)
        in_view_shares = np.array([r.hand_in_view_share for r in group], dtype=float)
        in_view = float(np.average(in_view_shares, weights=frames)) if np.sum(frames) > 0 else 0.0
        seen = frames * in_view_shares
        shares_in_view = np.array([r.tracked_in_view_share or 0.0 for r in group], dtype=float)
        tracked_in_view = float(np.average(shares_in_view, weights=seen)) if np.sum(seen) > 0 else None
        rows.append(SpeedRow(speed, len(group), tracked, no_loss, rms, in_view, tracked_in_view, fails))
    return rows


def first_failing_speed(rows: Iterable[SpeedRow]) -> float | None:
    """The lowest speed at which tracking fails (None if it holds at every speed swept)."""
    failing = [row.speed for row in rows if row.fails]
    return min(failing) if failing else None


def _speed_label(speed: float) -> str:
    return "1/3" if abs(speed - PAPER_SPEED) < 1e-9 else f"{speed:g}"


def format_sweep(
    rows: Sequence[SpeedRow], *, sequences: Sequence[str] = (), wall_s: float | None = None
) -> str:
    """The sweep as an aligned plain-text table, with the first failing speed beside the paper's 1/3."""
    head = (
        "speed",
        "sequences",
        "tracked (<10 cm)",
        "hand in view",
        "tracked in view",
        "no loss",
        "hand RMS (median)",
        "",
    )
    body = [
        (
            f"{_speed_label(r.speed)}x",
            str(r.n_sequences),
            f"{100 * r.tracked_share:.1f} %",
            f"{100 * r.hand_in_view_share:.1f} %",
            "-" if r.tracked_in_view_share is None else f"{100 * r.tracked_in_view_share:.1f} %",
            f"{100 * r.no_loss_share:.0f} %",
            "-" if r.hand_rms_median_m is None else f"{100 * r.hand_rms_median_m:.2f} cm",
            "FAILS" if r.fails else "",
        )
        for r in rows
    ]
    widths = [max(len(h), *(len(b[k]) for b in body)) if body else len(h) for k, h in enumerate(head)]
    lines = []
    if sequences:
        lines.append(f"robustness sweep over {len(sequences)} sequences: {', '.join(sequences)}")
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip())
    lines.append("  ".join("-" * w for w in widths[:-1]))
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)).rstrip() for b in body]
    fail = first_failing_speed(rows)
    top = max((r.speed for r in rows), default=float("nan"))
    verdict = (
        f"tracking first fails at {_speed_label(fail)}x natural speed"
        if fail is not None
        else f"tracking holds at every speed swept (up to {top:g}x)"
    )
    lines.append(
        f"{verdict}; the paper's users moved at about 1/3x "
        f"(fails: < {100 * MIN_NO_LOSS_SHARE:.0f} % of sequences free of loss, "
        f"or < {100 * MIN_TRACKED_SHARE:.0f} % of frames tracked)"
    )
    if wall_s is not None:
        lines.append(f"sweep took {wall_s:.0f} s")
    return "\n".join(lines)


def sweep_to_dict(
    rows: Sequence[SpeedRow], results: Sequence[SeqResult], *, wall_s: float | None = None
) -> dict[str, Any]:
    """One JSON-ready object: per-speed rows, per-sequence results, the first failing speed."""

    def clean(d: dict[str, Any]) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}

    return {
        "speeds": [clean(asdict(r)) for r in rows],
        "first_failing_speed": first_failing_speed(rows),
        "paper_speed": PAPER_SPEED,
        "criteria": {"min_no_loss_share": MIN_NO_LOSS_SHARE, "min_tracked_share": MIN_TRACKED_SHARE},
        "sequences": [clean({**asdict(r), "no_loss": r.no_loss}) for r in results],
        "wall_s": wall_s,
    }


def sweep_json(rows: Sequence[SpeedRow], results: Sequence[SeqResult], *, wall_s: float | None = None) -> str:
    return json.dumps(sweep_to_dict(rows, results, wall_s=wall_s), allow_nan=False)


def plot_sweep(rows: Sequence[SpeedRow], path: str | Path) -> Path:
    """A PNG of tracked share and hand-tip error against the speed factor, the paper's 1/3 marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = np.array([r.speed for r in rows])
    tracked = np.array([100 * r.tracked_share for r in rows])
    no_loss = np.array([100 * r.no_loss_share for r in rows])
    rms = np.array([np.nan if r.hand_rms_median_m is None else 100 * r.hand_rms_median_m for r in rows])
    fig, (ax0, ax1) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    ax0.plot(speeds, tracked, "o-", label="frames tracked (hand error < 10 cm)")
    ax0.plot(speeds, no_loss, "s--", label="sequences with no loss")
    seen = np.array(
        [np.nan if r.tracked_in_view_share is None else 100 * r.tracked_in_view_share for r in rows]
    )
    ax0.plot(speeds, seen, "^:", color="C0", label="frames tracked of those with the hand in view")
    ax0.axhline(100 * MIN_TRACKED_SHARE, color="grey", lw=0.8, ls=":")
    ax0.set_ylabel("share, %")
    # room above 100 % for the legend, clear of the lines
    ax0.set_ylim(-3, 135)
    ax0.set_yticks([0, 20, 40, 60, 80, 100])
    ax0.legend(loc="upper right", fontsize=8)
    ax1.plot(speeds, rms, "o-", color="C3")
    ax1.set_ylabel("hand-tip RMS error, cm\n(median over sequences)")
    ax1.set_xlabel("speed factor (1 = natural speed)")
    ax1.set_xscale("log")
    ax1.set_xticks(speeds)
    ax1.set_xticklabels([_speed_label(s) for s in speeds])
    ax1.minorticks_off()
    lo = min(float(speeds.min()), PAPER_SPEED) if len(speeds) else PAPER_SPEED
    hi = max(float(speeds.max()), PAPER_SPEED) if len(speeds) else 1.0
    ax1.set_xlim(lo / 1.25, hi * 1.25)
    fail = first_failing_speed(rows)
    for ax in (ax0, ax1):
        ax.axvline(PAPER_SPEED, color="k", lw=1.0, ls="--")
        if fail is not None:
            ax.axvline(fail, color="C3", lw=1.0, ls=":")
        ax.grid(True, alpha=0.3)
    ax0.text(PAPER_SPEED, 50, " paper's pace (1/3x)", fontsize=8, va="center")
    if fail is not None:
        ax0.text(fail, 20, f" first fails ({_speed_label(fail)}x)", fontsize=8, color="C3")
    ax0.set_title("armtrack robustness sweep")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
