"""Scoring a track against ground truth: the paper's figures and those it could not measure.

Frames are matched by ``frame``. The frames scored are the truth's frames from ``[start]
frame`` on (0 where the setup has no ``[start]``), less the first ``round(skip_seconds * fps)``
of them, and less any whose truth hand is unknown. A scored frame with no track row, or whose
track value is empty, is *not tracked*: its error counts as infinite for the tracked share and
the losses, and it is left out of the error statistics. Times are the truth's ``time_s``
(``frame / fps`` where it is absent); ``fps`` is the setup's ``[camera] fps``, else the rate
of the truth's ``time_s``. With ``e_hand = track_hand - truth_hand`` (world frame, metres):

``hand_rms_m``, ``hand_median_m``, ``hand_max_m``
    Root mean square, median and maximum of ``|e_hand|`` over the scored frames whose track
    hand is known; ``elbow_*`` the same for the elbow centre.
``los_max_pct``, ``los_p95_pct``, ``los_mean_pct``
    The line-of-sight error ``e_los = e_hand . u``, with ``u`` the unit vector from the camera
    centre to the truth hand tip (positive: the track is too far from the camera), as a
    percentage of the camera-to-shoulder distance ``|camera.position - arm.shoulder|``:
    the maximum and the 95th percentile (linear interpolation) of ``|e_los|``, and the signed
    mean (the depth bias). The paper's figure is 8 % maximum.
``tracked_share``
    The share of scored frames with ``|e_hand| < loss_threshold_m`` (10 cm), whatever the
    tracker's status. ``status_tracking_share`` and ``status_lost_share``: the share of scored
    frames whose track status is ``tracking`` / ``lost`` (None if the track has no status).
``hand_in_view_share``, ``tracked_in_view_share``
    The share of scored frames whose truth hand tip is in the image (:meth:`Camera.in_image`),
    and the tracked share over those frames alone (None if there are none): where the hand is
    out of view a tracker can only carry the forearm on from what it sees of it, and the second
    tells how well it does on the frames where it can see the hand.
``time_to_first_loss_s``
    Time from the first scored frame to the first scored frame that is not tracked (None if
    none is). A *loss episode* is a run of consecutive scored frames that are not tracked;
    ``loss_episodes`` counts them. The recovery time of an episode is the time from its first
    frame to the next tracked frame; ``longest_recovery_s`` is the longest over the episodes
    that recovered (None if none did), and ``lost_at_end`` says whether the last frame scored
    is not tracked. ``longest_recovery_in_view_s`` leaves out of each recovery the time the
    truth hand tip spent out of the image (:meth:`Camera.in_image`): a tracker cannot find a
    hand it cannot see, and an arm that leaves the view for a second would otherwise count
    that second against its recovery. Each frame of an episode with the hand in view counts its
    time to the next frame, the others nothing, so an episode that ends on the first frame back
    in view recovered in 0 s, and one in view throughout counts as ``longest_recovery_s`` does.
Repeatability (truth with a ``mark`` column)
    A *hold* is a run of consecutive scored frames with the same ``mark >= 0``. Its first
    ``round(hold_settle_s * fps)`` frames (0.3 s) are dropped as settling, and the track hand
    over the rest (frames with a known value) is averaged into one point per hold, i.e. per
    round. For each mark with at least two rounds, ``std_axes_m`` is the per-axis sample
    standard deviation (ddof = 1) of those points across rounds, and
    ``std_3d_m = sqrt(trace(cov) / 3)``, the RMS over the axes of the per-axis standard
    deviations. ``repeatability_std_m`` is the mean of ``std_3d_m`` over the marks: the
    figure to compare with the paper's "about 1 cm". ``offset_m`` is the distance between the
    mean of a mark's track points and the mean of its truth points.
``jitter_std_m``, ``jitter_std_axes_m``
    The spread of the track within holds (after settling): per axis, the pooled standard
    deviation of the track hand about each hold's mean (sum of squares over all holds divided
    by ``n_frames - n_holds``); ``jitter_std_m`` is its RMS over the axes. The paper's
    "resolution" (about 1 cm) is the closest figure it gives.
The reported uncertainty (tracks with ``hand_std_x``, ``hand_std_y``, ``hand_std_z``; None otherwise)
    Over the scored frames whose track hand and standard deviations ``s`` are known (``s > 0``),
    with ``z = |e_hand| / s`` per axis: ``hand_std_within_2_share``, the share of the axes' ``z``
    at most 2 (95.4 % for an honest Gaussian); ``hand_std_z_median``, the median of ``z`` over
    frames and axes (0.67 for an honest Gaussian); and ``hand_std_auc``, the chance that a frame
    that is not tracked reports a larger uncertainty (the RMS of ``s`` over the axes) than a
    tracked one, ties counting half: 0.5 says the figure tells nothing of the error, 1 that it
    tells the wrong frames apart (None without both kinds of frame).
``n_frames``, ``fps``, ``duration_s``
    The number of frames scored, the frame rate, and ``n_frames / fps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import rankdata

from armtrack.errors import UserError
from armtrack.io.setup import Setup
from armtrack.io.track_csv import Table

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The paper's figures (Di Bernardo, Goncalves and Perona 1996), for the table.
PAPER_LOS_MAX_PCT = 8.0
PAPER_REPEATABILITY_STD_M = 0.01
PAPER_RESOLUTION_STD_M = 0.01


@dataclass(frozen=True)
class EvalOptions:
    """How to score.

    Attributes
    ----------
    skip_seconds : float
        Settling period skipped after the start frame, seconds.
    hold_settle_s : float
        Settling period dropped at the start of each hold, seconds.
    loss_threshold_m : float
        Hand error at and above which a frame is not tracked, metres.
    """

    skip_seconds: float = 0.0
    hold_settle_s: float = 0.3
    loss_threshold_m: float = 0.10

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0:
                flags = {"skip_seconds": "--skip-seconds", "hold_settle_s": "--hold-settle"}
                flag = flags.get(f.name, "--loss-threshold")
                raise UserError(f"{flag} must be a non-negative number, got {value}")
        if self.loss_threshold_m <= 0:
            raise UserError(f"--loss-threshold must be positive, got {self.loss_threshold_m}")


@dataclass(frozen=True, eq=False)
class Aligned:
    """Truth and track on the scored frames, N of them.

    Attributes
    ----------
    frame : (N,) int array
        Frame indices.
    time_s : (N,) array
        Truth times, seconds since the source's first frame.
    truth_elbow_world, truth_hand_world : (N, 3) arrays
        Truth, world frame, metres.
    track_elbow_world, track_hand_world : (N, 3) arrays
        Track, world frame, metres; NaN rows where the track has no value.
    track_hand_std_world : (N, 3) array or None
        The track's reported standard deviation of the hand tip per axis, metres (NaN rows where
        unknown); None if the track has no ``hand_std_*`` columns.
    status : tuple of str, length N, or None
        Track status per frame ("" where the track has no row); None if it has no status column.
    mark : (N,) int array or None
        Truth mark (-1 while moving); None if the truth has no mark column.
    fps : float
        Frame rate, frames per second.
    """

    frame: IntArray
    time_s: FloatArray
    truth_elbow_world: FloatArray
    truth_hand_world: FloatArray
    track_elbow_world: FloatArray
    track_hand_world: FloatArray
    status: tuple[str, ...] | None
    mark: IntArray | None
    fps: float
    track_hand_std_world: FloatArray | None = None

    def __len__(self) -> int:
        return len(self.frame)


@dataclass(frozen=True, eq=False)
class FrameErrors:
    """Per-frame errors on the scored frames, N of them (NaN where the track has no value).

    Attributes
    ----------
    hand_m, elbow_m : (N,) arrays
        3D error of the hand tip and the elbow centre, metres.
    los_m : (N,) array
        Signed hand error along the camera's line of sight to the truth hand, metres.
    los_pct : (N,) array
        ``los_m`` as a percentage of the camera-to-shoulder distance.
    tracked : (N,) bool array
        Hand error under the loss threshold (False where unknown).
    """

    hand_m: FloatArray
    elbow_m: FloatArray
    los_m: FloatArray
    los_pct: FloatArray
    tracked: NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class MarkRepeatability:
    """Repeatability at one marked place.

    Attributes
    ----------
    mark : int
        The mark index.
    points_world : (R, 3) array
        Mean track hand of each round's hold, world frame, metres.
    truth_points_world : (R, 3) array
        Mean truth hand of each round's hold, world frame, metres.
    std_axes_m : (3,) array
        Per-axis sample standard deviation of ``points_world`` (NaN if R < 2), metres.
    std_3d_m : float
        ``sqrt(trace(cov) / 3)``, metres.
    offset_m : float
        Distance between the means of ``points_world`` and ``truth_points_world``, metres.
    """

    mark: int
    points_world: FloatArray
    truth_points_world: FloatArray
    std_axes_m: FloatArray
    std_3d_m: float
    offset_m: float

    @property
    def rounds(self) -> int:
        return len(self.points_world)

    def to_dict(self) -> dict[str, Any]:
        return {
            "mark": self.mark,
            "rounds": self.rounds,
            "std_3d_m": _num(self.std_3d_m),
            "std_axes_m": [_num(v) for v in self.std_axes_m],
            "offset_m": _num(self.offset_m),
            "points": [[_num(v) for v in p] for p in self.points_world],
            "truth_centroid": [_num(v) for v in np.mean(self.truth_points_world, axis=0)]
            if self.rounds
            else None,
        }


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The figures of a track against truth; see the module docstring for their definitions."""

    n_frames: int
    fps: float
    duration_s: float
    hand_rms_m: float
    hand_median_m: float
    hand_max_m: float
    elbow_rms_m: float
    elbow_median_m: float
    elbow_max_m: float
    los_max_pct: float
    los_p95_pct: float
    los_mean_pct: float
    camera_to_shoulder_m: float
    loss_threshold_m: float
    tracked_share: float
    hand_in_view_share: float
    tracked_in_view_share: float | None
    status_tracking_share: float | None
    status_lost_share: float | None
    time_to_first_loss_s: float | None
    loss_episodes: int
    longest_recovery_s: float | None
    longest_recovery_in_view_s: float | None
    lost_at_end: bool
    marks: tuple[MarkRepeatability, ...]
    repeatability_std_m: float
    jitter_std_m: float
    jitter_std_axes_m: FloatArray
    hand_std_within_2_share: float | None = None
    hand_std_z_median: float | None = None
    hand_std_auc: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready figures: floats, ints, bools, lists and None (for NaN or infinity)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "marks":
                out[f.name] = [m.to_dict() for m in value]
            elif isinstance(value, np.ndarray):
                out[f.name] = [_num(v) for v in value]
            elif isinstance(value, bool) or value is None:
                out[f.name] = value
            elif isinstance(value, (int, np.integer)):
                out[f.name] = int(value)
            else:
                out[f.name] = _num(value)
        return out


def _num(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _frames_of(table: Table) -> IntArray:
    frames = table.columns.get("frame")
    if frames is None:
        raise UserError(f"{table.path}: column frame is not numeric")
    bad = ~np.isfinite(frames) | (frames != np.round(frames)) | (frames < 0)
    if np.any(bad):
        row = int(np.flatnonzero(bad)[0])
        raise UserError(
            f"{table.path}: frame must be a whole number >= 0, got {frames[row]!r} on row {row + 2}"
        )
    out: IntArray = frames.astype(np.int64)
    values, counts = np.unique(out, return_counts=True)
    if np.any(counts > 1):
        raise UserError(f"{table.path}: frame {int(values[counts > 1][0])} appears more than once")
    return out


def _joint(table: Table, name: str) -> FloatArray:
    cols = [f"{name}_{a}" for a in "xyz"]
    text = [c for c in cols if c not in table.columns]
    if text:
        raise UserError(f"{table.path}: column {text[0]} is not numeric")
    return table.joint(name)


def _fps(setup: Setup, truth: Table, frames: IntArray) -> float:
    if setup.camera.fps is not None:
        return float(setup.camera.fps)
    t = truth.columns.get("time_s")
    if t is not None and len(t) >= 2:
        df = np.diff(frames.astype(float))
        dt = np.diff(t)
        ok = np.isfinite(dt) & (df > 0) & (dt > 0)
        if np.any(ok):
            return float(1.0 / np.median(dt[ok] / df[ok]))
    raise UserError(
        f"{truth.path}: cannot tell the frame rate: the setup has no [camera] fps and time_s is unusable"
    )


def align(truth: Table, track: Table, setup: Setup, *, options: EvalOptions | None = None) -> Aligned:
    """Match truth and track rows by frame and keep the frames to be scored.

    Parameters
    ----------
    truth, track : Table
        Truth and track CSVs as :func:`armtrack.io.track_csv.read_table` reads them.
    setup : Setup
        The sequence's setup (its ``[start] frame`` and ``[camera] fps``).
    options : EvalOptions, optional
        ``skip_seconds`` is used here.

    Raises
    ------
    UserError
        On non-numeric or repeated frames, non-numeric joint columns, or no frame to score.
    """
    options = options or EvalOptions()
    truth_frames = _frames_of(truth)
    order = np.argsort(truth_frames, kind="stable")
    fps = _fps(setup, truth, truth_frames[order])
    start = setup.start.frame if setup.start is not None else 0
    truth_hand = _joint(truth, "hand")[order]
    truth_elbow = _joint(truth, "elbow")[order]
    truth_frames = truth_frames[order]
    t_col = truth.columns.get("time_s")
    time_s = t_col[order] if t_col is not None else np.full(len(order), np.nan)
    time_s = np.where(np.isfinite(time_s), time_s, truth_frames / fps)

    keep = np.flatnonzero(truth_frames >= start)
    keep = keep[int(round(options.skip_seconds * fps)) :]
    keep = keep[np.all(np.isfinite(truth_hand[keep]), axis=1)]
    if len(keep) == 0:
        raise UserError(
            f"{truth.path}: no frame to score (none with a known hand from start frame {start} "
            f"plus {options.skip_seconds:g} s on)"
        )
    frames = truth_frames[keep]

    track_frames = _frames_of(track)
    t_order = np.argsort(track_frames)
    sorted_frames = track_frames[t_order]
    pos = np.clip(np.searchsorted(sorted_frames, frames), 0, max(len(sorted_frames) - 1, 0))
    found = (sorted_frames[pos] == frames) if len(sorted_frames) else np.zeros(len(frames), bool)
    rows = t_order[pos] if len(sorted_frames) else np.zeros(len(frames), np.int64)

    def track_joint(name: str) -> FloatArray:
        # also the hand tip's reported standard deviations, hand_std_x/y/z
        values = _joint(track, name)[rows] if len(sorted_frames) else np.full((len(frames), 3), np.nan)
        values = np.where(found[:, None], values, np.nan)
        # A partly empty joint is unknown as a whole.
        values[~np.all(np.isfinite(values), axis=1)] = np.nan
        result: FloatArray = values
        return result

    status: tuple[str, ...] | None = None
    if "status" in track.text:
        raw = track.text["status"]
        status = tuple(
            raw[r].strip() if f else "" for r, f in zip(rows.tolist(), found.tolist(), strict=True)
        )

    mark: IntArray | None = None
    if "mark" in truth.columns:
        m = truth.columns["mark"][order][keep]
        mark = np.where(np.isfinite(m), m, -1).astype(np.int64)

    return Aligned(
        frame=frames,
        time_s=time_s[keep],
        truth_elbow_world=truth_elbow[keep],
        truth_hand_world=truth_hand[keep],
        track_elbow_world=track_joint("elbow"),
        track_hand_world=track_joint("hand"),
        status=status,
        mark=mark,
        fps=fps,
        track_hand_std_world=track_joint("hand_std")
        if all(f"hand_std_{a}" in track.columns for a in "xyz")
        else None,
    )


def camera_to_shoulder_m(setup: Setup) -> float:
    """Distance from the camera centre to the shoulder joint, metres."""
    return float(np.linalg.norm(setup.camera.position - setup.arm.shoulder_world))


def frame_errors(aligned: Aligned, setup: Setup, *, options: EvalOptions | None = None) -> FrameErrors:
    """Per-frame hand, elbow and line-of-sight errors (see the module docstring)."""
    options = options or EvalOptions()
    e_hand = aligned.track_hand_world - aligned.truth_hand_world
    hand = np.linalg.norm(e_hand, axis=1)
    elbow = np.linalg.norm(aligned.track_elbow_world - aligned.truth_elbow_world, axis=1)
    sight = aligned.truth_hand_world - setup.camera.position
    sight_unit = sight / np.linalg.norm(sight, axis=1, keepdims=True)
    los = np.einsum("ij,ij->i", e_hand, sight_unit)
    with np.errstate(invalid="ignore"):
        tracked = hand < options.loss_threshold_m
    return FrameErrors(hand, elbow, los, 100.0 * los / camera_to_shoulder_m(setup), tracked)


def _stats(values: FloatArray) -> tuple[float, float, float]:
    v = values[np.isfinite(values)]
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    return float(np.sqrt(np.mean(v**2))), float(np.median(v)), float(np.max(v))


def uncertainty_scores(aligned: Aligned, err: FrameErrors) -> tuple[float | None, float | None, float | None]:
    """``hand_std_within_2_share``, ``hand_std_z_median`` and ``hand_std_auc`` (module docstring)."""
    std = aligned.track_hand_std_world
    if std is None:
        return None, None, None
    with np.errstate(invalid="ignore"):
        known = np.all(np.isfinite(aligned.track_hand_world), axis=1) & np.all(std > 0, axis=1)
    if not known.any():
        return None, None, None
    error = aligned.track_hand_world[known] - aligned.truth_hand_world[known]
    return std_honesty(error, std[known], err.tracked[known])


def std_honesty(
    error: FloatArray, std: FloatArray, right: NDArray[np.bool_]
) -> tuple[float, float, float | None]:
    """The share of the axes' ``|error| / std`` at most 2, its median, and the chance that a frame
    not ``right`` reports a larger RMS ``std`` than a ``right`` one, ties counting half (None
    without both kinds); ``error`` and ``std`` (N, 3), known and ``std > 0``."""
    z = np.abs(error) / std
    auc = None
    if right.any() and not right.all():
        ranks = rankdata(np.sqrt(np.mean(std**2, axis=1)))  # ties share their mean rank
        n_wrong = int(np.sum(~right))
        auc = float((np.sum(ranks[~right]) - n_wrong * (n_wrong + 1) / 2) / (n_wrong * np.sum(right)))
    return float(np.mean(z <= 2.0)), float(np.median(z)), auc


def _runs(mask: NDArray[np.bool_]) -> tuple[IntArray, IntArray]:
    """Start and end (exclusive) indices of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts: IntArray = np.flatnonzero(edges == 1)
    ends: IntArray = np.flatnonzero(edges == -1)
    return starts, ends


def holds(aligned: Aligned, *, options: EvalOptions | None = None) -> list[tuple[int, IntArray]]:
    """The holds after settling: (mark, indices into the scored frames) for each, in time order."""
    options = options or EvalOptions()
    if aligned.mark is None or len(aligned) == 0:
        return []
    mark = aligned.mark
    # A new run starts where the mark changes or a frame is missing.
    new_run = np.concatenate([[True], (np.diff(mark) != 0) | (np.diff(aligned.frame) != 1)])
    starts = np.flatnonzero(new_run)
    ends = np.concatenate([starts[1:], [len(mark)]])
    settle = int(round(options.hold_settle_s * aligned.fps))
    out: list[tuple[int, IntArray]] = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        if mark[s] >= 0 and e - s > settle:
            out.append((int(mark[s]), np.arange(s + settle, e)))
    return out


def repeatability(
    aligned: Aligned, *, options: EvalOptions | None = None
) -> tuple[tuple[MarkRepeatability, ...], float, FloatArray]:
    """Per-mark repeatability and the within-hold jitter.

    Returns
    -------
    marks : tuple of MarkRepeatability
        One per mark index >= 0 with at least one hold whose track is known, sorted by mark.
    jitter_std_m : float
        RMS over the axes of ``jitter_std_axes_m`` (NaN without holds), metres.
    jitter_std_axes_m : (3,) array
        Pooled per-axis standard deviation of the track within holds, metres.
    """
    per_mark: dict[int, tuple[list[FloatArray], list[FloatArray]]] = {}
    sq_sum = np.zeros(3)
    dof = 0
    for mark, idx in holds(aligned, options=options):
        track = aligned.track_hand_world[idx]
        known = np.all(np.isfinite(track), axis=1)
        if not np.any(known):
            continue
        track = track[known]
        mean = track.mean(axis=0)
        sq_sum += np.sum((track - mean) ** 2, axis=0)
        dof += len(track) - 1
        pts, truth_pts = per_mark.setdefault(mark, ([], []))
        pts.append(mean)
        truth_pts.append(aligned.truth_hand_world[idx][known].mean(axis=0))
    marks = []
    for mark in sorted(per_mark):
        pts_world = np.array(per_mark[mark][0])
        truth_world = np.array(per_mark[mark][1])
        if len(pts_world) >= 2:
            std_axes = np.std(pts_world, axis=0, ddof=1)
        else:
            std_axes = np.full(3, np.nan)
        std_3d = float(np.sqrt(np.mean(std_axes**2)))
        offset = float(np.linalg.norm(pts_world.mean(axis=0) - truth_world.mean(axis=0)))
        marks.append(MarkRepeatability(mark, pts_world, truth_world, std_axes, std_3d, offset))
    jitter_axes = np.sqrt(sq_sum / dof) if dof > 0 else np.full(3, np.nan)
    return tuple(marks), float(np.sqrt(np.mean(jitter_axes**2))), jitter_axes


def score(aligned: Aligned, setup: Setup, *, options: EvalOptions | None = None) -> Evaluation:
    """All the figures of :class:`Evaluation` from aligned truth and track."""
    options = options or EvalOptions()
    err = frame_errors(aligned, setup, options=options)
    n = len(aligned)
    t = aligned.time_s
    hand = _stats(err.hand_m)
    elbow = _stats(err.elbow_m)
    los_abs = np.abs(err.los_pct[np.isfinite(err.los_pct)])
    if len(los_abs):
        los_max, los_p95 = float(np.max(los_abs)), float(np.percentile(los_abs, 95))
        los_mean = float(np.mean(err.los_pct[np.isfinite(err.los_pct)]))
    else:
        los_max = los_p95 = los_mean = math.nan

    status_tracking = status_lost = None
    if aligned.status is not None:
        status = np.array(aligned.status, dtype=object)
        status_tracking = float(np.mean(status == "tracking"))
        status_lost = float(np.mean(status == "lost"))

    in_view = setup.camera.in_image(aligned.truth_hand_world)
    starts, ends = _runs(~err.tracked)
    recovered = ends < n
    first_loss = float(t[starts[0]] - t[0]) if len(starts) else None
    recovery = t[ends[recovered]] - t[starts[recovered]]
    longest_recovery = float(np.max(recovery)) if len(recovery) else None
    # each frame's time until the next, counted only where the hand tip is in view
    seen_s = np.concatenate([np.diff(t), [0.0]]) * in_view
    in_view_recovery = [
        float(np.sum(seen_s[s:e])) for s, e in zip(starts[recovered], ends[recovered], strict=True)
    ]
    longest_in_view = max(in_view_recovery) if in_view_recovery else None

    marks, jitter, jitter_axes = repeatability(aligned, options=options)
    mark_stds = np.array([m.std_3d_m for m in marks])
    mark_stds = mark_stds[np.isfinite(mark_stds)]
    rep = float(np.mean(mark_stds)) if len(mark_stds) else math.nan
    within_2, z_median, auc = uncertainty_scores(aligned, err)

    return Evaluation(
        n_frames=n,
        fps=aligned.fps,
        duration_s=n / aligned.fps,
        hand_rms_m=hand[0],
        hand_median_m=hand[1],
        hand_max_m=hand[2],
        elbow_rms_m=elbow[0],
        elbow_median_m=elbow[1],
        elbow_max_m=elbow[2],
        los_max_pct=los_max,
        los_p95_pct=los_p95,
        los_mean_pct=los_mean,
        camera_to_shoulder_m=camera_to_shoulder_m(setup),
        loss_threshold_m=options.loss_threshold_m,
        tracked_share=float(np.mean(err.tracked)),
        hand_in_view_share=float(np.mean(in_view)),
        tracked_in_view_share=float(np.mean(err.tracked[in_view])) if in_view.any() else None,
        status_tracking_share=status_tracking,
        status_lost_share=status_lost,
        time_to_first_loss_s=first_loss,
        loss_episodes=len(starts),
        longest_recovery_s=longest_recovery,
        longest_recovery_in_view_s=longest_in_view,
        lost_at_end=bool(not err.tracked[-1]),
        marks=marks,
        repeatability_std_m=rep,
        jitter_std_m=jitter,
        jitter_std_axes_m=jitter_axes,
        hand_std_within_2_share=within_2,
        hand_std_z_median=z_median,
        hand_std_auc=auc,
    )


def evaluate(truth: Table, track: Table, setup: Setup, *, options: EvalOptions | None = None) -> Evaluation:
    """Score ``track`` against ``truth``: :func:`align` then :func:`score`."""
    return score(align(truth, track, setup, options=options), setup, options=options)
