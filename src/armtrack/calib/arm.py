"""The arm's calibration from a clip: track it, pick held poses that differ, fit the shoulder.

``armtrack calibrate arm`` runs :func:`calibrate_arm` on a clip of the calibration routine (the
empty scene, then the start pose and a few poses held still, README section 4): the tracker,
told the setup as measured, follows the arm; frames where the tracked hand stands still are the
candidates; of those, the ones whose arm directions differ most are kept; and
:func:`armtrack.calib.arm_fit.fit_arm` fits the shoulder to them. A second round tracks the clip
again with the fitted setup (its track is better) and fits again from its poses.

The setup written has its world origin at the fitted shoulder (FORMATS.md: the origin is the
shoulder joint): the camera and the ``[start]`` points are given relative to the found shoulder,
so that they stay where they were in the room and the camera sees the arm as before.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from armtrack.calib.arm_fit import ArmFit, ArmFitOptions, PoseView, fit_arm
from armtrack.errors import UserError
from armtrack.geometry.arm import ArmPose, ArmShape, pose_from_positions
from armtrack.geometry.setup import Setup
from armtrack.tracking.result import FrameResult
from armtrack.tracking.tracker import Tracker, TrackerOptions
from armtrack.vision.background import classify

FloatArray = NDArray[np.float64]
U8Array = NDArray[np.uint8]

Frames = Callable[[], Iterable[tuple[U8Array, float, int]]]


@dataclass(frozen=True)
class ArmCalibrationOptions:
    """How the clip is used.

    Attributes
    ----------
    views : int
        Held frames fitted (at most; fewer where the clip has fewer still, tracked frames).
    still_m : float
        A frame is held where the tracked hand tip moved less than this over ``still_frames``.
    still_frames : int
        See ``still_m``.
    rounds : int
        Track-and-fit rounds (each tracks the clip with the last round's setup).
    fit : ArmFitOptions
    tracker : TrackerOptions
    """

    views: int = 12
    still_m: float = 0.01
    still_frames: int = 5
    rounds: int = 2
    fit: ArmFitOptions = field(default_factory=ArmFitOptions)
    tracker: TrackerOptions = field(default_factory=TrackerOptions)


@dataclass(frozen=True, eq=False)
class ArmCalibration:
    """The result: the new ``setup``; the last round's ``fit`` (in the frame of the round before's
    setup); per round, the mean overlap of outline and mask before and after its fit
    (:attr:`ArmFit.agreement_before`, ``agreement_after``); the frames the last round used; the
    tracked share of the clip per round; and where the shoulder was found, in the given setup's
    world frame.

    :meth:`applied` carries the calibration over to another setup of the same camera and person
    (another clip's start pose, say)."""

    setup: Setup
    fit: ArmFit
    agreement: list[tuple[float, float]]
    frames: list[int]
    tracked_share: list[float]
    shoulder_world: FloatArray

    def applied(self, other: Setup) -> Setup:
        """``other`` (stated in the same world frame as the calibrated setup was) with the fitted
        arm and its origin at the found shoulder."""
        return recentred(other, self.shoulder_world, self.setup.arm)


#: A move of the shoulder along the line of sight beyond this (m) is more than a misplaced shoulder
#: gives: on synthetic sequences, arm lengths stated 2 cm long moved it 6.4 cm, a shoulder 3 cm
#: off 2 to 3 cm (docs/figures.md, "A setup measured a little wrong").
SUSPECT_DEPTH_MOVE_M = 0.05


def depth_move(setup: Setup, found_world: FloatArray) -> float:
    """How far the shoulder moved from ``setup``'s to ``found_world`` along the camera's line of
    sight to it, metres, positive away from the camera."""
    ray = setup.arm.shoulder_world - setup.camera.position
    ray = ray / np.linalg.norm(ray)
    return float((np.asarray(found_world, dtype=float) - setup.arm.shoulder_world) @ ray)


def recentred(setup: Setup, shoulder_world: FloatArray, arm: ArmShape) -> Setup:
    """``setup`` with ``arm``'s numbers and its world origin at ``shoulder_world`` (a point of
    ``setup``'s world frame): the camera and the start pose moved by minus that point, the
    shoulder at (0, 0, 0). The camera sees the arm as before; only the frame moved."""
    s = np.asarray(shoulder_world, dtype=float)
    cam = setup.camera
    camera = replace(cam, position=np.asarray(cam.position, dtype=float) - s)
    arm = replace(arm, shoulder=(0.0, 0.0, 0.0))
    start = setup.start
    if start is not None and start.elbow is not None and start.hand is not None:
        start = replace(
            start,
            elbow=tuple(float(v) for v in np.asarray(start.elbow) - s),  # type: ignore[arg-type]
            hand=tuple(float(v) for v in np.asarray(start.hand) - s),  # type: ignore[arg-type]
        )
    return replace(setup, camera=camera, arm=arm, start=start)


def held_views(
    frames: Iterable[tuple[U8Array, float, int]], setup: Setup, options: ArmCalibrationOptions
) -> tuple[list[PoseView], list[int], float]:
    """Track ``frames`` with ``setup`` and pick the held poses to fit: the views, their frame
    indices, and the share of the frames after the background that were tracked."""
    tracker = Tracker(setup, options.tracker)
    results: list[FrameResult] = []
    candidates: list[tuple[int, NDArray[np.uint8], ArmPose]] = []
    for image, time_s, index in frames:
        result = tracker.process(image, time_s, index)
        results.append(result)
        if result.status != "tracking" or result.elbow_world is None or result.hand_world is None:
            continue
        back = len(results) - 1 - options.still_frames
        if back < 0:
            continue
        before = results[back]
        if before.status != "tracking" or before.hand_world is None:
            continue
        if float(np.linalg.norm(result.hand_world - before.hand_world)) >= options.still_m:
            continue
        assert tracker.background is not None
        mask = classify(tracker.background, image).mask
        pose = pose_from_positions(setup.arm, result.elbow_world, result.hand_world)
        candidates.append((index, np.packbits(mask), pose))
    after = [r for r in results if r.status != "init" or r.reason != "learning the background"]
    tracked = sum(r.status == "tracking" for r in after) / max(len(after), 1)
    picked = _spread(candidates, options.views)
    shape = (setup.camera.height, setup.camera.width)
    views = [
        PoseView(np.unpackbits(candidates[i][1], count=shape[0] * shape[1]).reshape(shape), candidates[i][2])
        for i in picked
    ]
    return views, [candidates[i][0] for i in picked], float(tracked)


def _spread(candidates: list[tuple[int, NDArray[np.uint8], ArmPose]], n: int) -> list[int]:
    """Indices of up to ``n`` candidates whose arm directions differ most (greedy farthest point,
    from the candidate farthest from the mean pose), in frame order."""
    if not candidates:
        return []
    dirs = np.array([np.concatenate([c[2].upper_dir, c[2].fore_dir]) for c in candidates])
    first = int(np.argmax(np.linalg.norm(dirs - dirs.mean(axis=0), axis=1)))
    picked = [first]
    dist = np.linalg.norm(dirs - dirs[first], axis=1)
    while len(picked) < min(n, len(candidates)):
        nxt = int(np.argmax(dist))
        if dist[nxt] <= 0.0:
            break
        picked.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(dirs - dirs[nxt], axis=1))
    return sorted(picked)


def calibrate_arm(
    frames: Frames, setup: Setup, options: ArmCalibrationOptions | None = None
) -> ArmCalibration:
    """Fit the shoulder to the held poses of a clip; see the module docstring.

    Parameters
    ----------
    frames : callable
        Makes a fresh iterator over the clip's (image, time_s, frame index) on each call, one per
        round.
    setup : Setup
        The setup as measured.
    options : ArmCalibrationOptions, optional

    Returns
    -------
    ArmCalibration

    Raises
    ------
    UserError
        Where a round finds fewer than three held, tracked frames.
    """
    opts = options or ArmCalibrationOptions()
    current = setup
    total = np.zeros(3)
    shares: list[float] = []
    fit: ArmFit | None = None
    used: list[int] = []
    agreement: list[tuple[float, float]] = []
    for _ in range(max(1, opts.rounds)):
        views, used, share = held_views(frames(), current, opts)
        shares.append(share)
        if len(views) < 3:
            raise UserError(
                f"calibrate arm: only {len(views)} held, tracked frames in the clip ({100 * share:.0f} % "
                "of its frames after the background tracked): the clip must start with the empty scene "
                "for [start] frame frames, and each pose be held still for a second and a half"
            )
        fit = fit_arm(current.camera, current.arm, views, opts.fit)
        agreement.append((float(np.mean(fit.agreement_before)), float(np.mean(fit.agreement_after))))
        total += fit.arm.shoulder_world - current.arm.shoulder_world
        current = recentred(current, fit.arm.shoulder_world, fit.arm)
    assert fit is not None
    return ArmCalibration(current, fit, agreement, used, shares, setup.arm.shoulder_world + total)


__all__ = [
    "ArmCalibration",
    "ArmCalibrationOptions",
    "calibrate_arm",
    "held_views",
    "recentred",
]
