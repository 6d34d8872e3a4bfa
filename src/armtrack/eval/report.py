"""An evaluation as a table for people and as JSON for programs."""

from __future__ import annotations

import json
import math
from pathlib import Path

from armtrack.eval.metrics import (
    PAPER_LOS_MAX_PCT,
    PAPER_REPEATABILITY_STD_M,
    PAPER_RESOLUTION_STD_M,
    Evaluation,
)


def _cm(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{100.0 * value:.2f} cm"


def _pct(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f} %"


def _s(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f} s"


def format_table(ev: Evaluation, *, track_path: str | Path | None = None) -> str:
    """A plain-text, aligned table of the figures, with the paper's where it gives one."""
    thr = f"{100 * ev.loss_threshold_m:g} cm"
    rows: list[tuple[str, str, str]] = [
        ("frames scored", f"{ev.n_frames} ({ev.duration_s:.2f} s at {ev.fps:g} fps)", ""),
        ("hand tip 3D error RMS", _cm(ev.hand_rms_m), ""),
        ("  median / max", f"{_cm(ev.hand_median_m)} / {_cm(ev.hand_max_m)}", ""),
        ("elbow 3D error RMS", _cm(ev.elbow_rms_m), ""),
        ("  median / max", f"{_cm(ev.elbow_median_m)} / {_cm(ev.elbow_max_m)}", ""),
        (
            f"line-of-sight error max (% of {ev.camera_to_shoulder_m:.2f} m)",
            _pct(ev.los_max_pct),
            f"{PAPER_LOS_MAX_PCT:g} %",
        ),
        ("  95th percentile", _pct(ev.los_p95_pct), ""),
        ("  mean, signed (+ = too far)", _pct(ev.los_mean_pct), ""),
        (f"tracked (hand error < {thr})", _pct(100 * ev.tracked_share), ""),
        (
            "  hand in view / tracked while in view",
            f"{_pct(100 * ev.hand_in_view_share)} / "
            + ("-" if ev.tracked_in_view_share is None else _pct(100 * ev.tracked_in_view_share)),
            "",
        ),
        (
            "status tracking / lost",
            "-"
            if ev.status_tracking_share is None or ev.status_lost_share is None
            else f"{_pct(100 * ev.status_tracking_share)} / {_pct(100 * ev.status_lost_share)}",
            "",
        ),
        (
            "time to first loss",
            "never" if ev.time_to_first_loss_s is None else _s(ev.time_to_first_loss_s),
            "",
        ),
        ("loss episodes", f"{ev.loss_episodes}" + (" (lost at the end)" if ev.lost_at_end else ""), ""),
        ("longest recovery", _s(ev.longest_recovery_s), ""),
        ("  less the time the hand is out of view", _s(ev.longest_recovery_in_view_s), ""),
        (
            "repeatability std (mean over marks)",
            _cm(ev.repeatability_std_m),
            f"~{_cm(PAPER_REPEATABILITY_STD_M)}",
        ),
    ]
    for m in ev.marks:
        axes = " ".join(f"{100 * v:.2f}" if math.isfinite(v) else "-" for v in m.std_axes_m)
        rows.append((f"  mark {m.mark}: {m.rounds} rounds", f"{_cm(m.std_3d_m)} (x y z: {axes} cm)", ""))
        rows.append((f"  mark {m.mark}: offset from truth", _cm(m.offset_m), ""))
    rows.append(
        ("jitter std within holds", _cm(ev.jitter_std_m), f"~{_cm(PAPER_RESOLUTION_STD_M)} (resolution)")
    )

    if ev.hand_std_within_2_share is not None:
        # against what an honest Gaussian gives, and what a figure that tells nothing gives
        z, auc = ev.hand_std_z_median, ev.hand_std_auc
        rows += [
            (
                "hand errors within 2 reported std",
                f"{_pct(100 * ev.hand_std_within_2_share)} (honest: 95.45 %)",
                "",
            ),
            ("  median error / reported std", "-" if z is None else f"{z:.2f} (honest: 0.67)", ""),
            (
                f"  chance a frame off by {thr}+ reports more",
                "-" if auc is None else f"{auc:.2f} (blind: 0.5)",
                "",
            ),
        ]

    head = ("figure", "armtrack", "paper")
    w0 = max(len(head[0]), *(len(r[0]) for r in rows))
    w1 = max(len(head[1]), *(len(r[1]) for r in rows))
    lines = []
    if track_path is not None:
        lines.append(f"evaluation of {track_path}")
    lines.append(f"{head[0]:<{w0}}  {head[1]:<{w1}}  {head[2]}")
    lines.append(f"{'-' * w0}  {'-' * w1}  -----")
    lines += [f"{a:<{w0}}  {b:<{w1}}  {c}".rstrip() for a, b, c in rows]
    return "\n".join(lines)


def to_json(ev: Evaluation) -> str:
    """One JSON object (NaN and infinity as null)."""
    return json.dumps(ev.to_dict(), allow_nan=False)
