"""Run a tracker over a frame source, writing the track and feeding any live outputs."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.tracking.result import FrameResult
from armtrack.tracking.tracker import Tracker


@dataclass(frozen=True, eq=False)
class Frame:
    """One frame of a source: its ``index`` in the source, its time in seconds since the
    source's first frame, and the ``image``, (H, W, 3) uint8 BGR."""

    index: int
    time_s: float
    image: NDArray[np.uint8]


FrameSink = Callable[[NDArray[np.uint8], FrameResult], None]


@dataclass
class RunSummary:
    """What happened over a run."""

    frames: int = 0
    tracked: int = 0
    lost: int = 0
    init: int = 0
    seconds: float = 0.0
    stage_ms: dict[str, float] = field(default_factory=dict)
    stopped: str = ""

    @property
    def fps(self) -> float:
        """Frames per second of the tracker's own per-frame path (decode and output excluded)."""
        total = sum(self.stage_ms.values())
        n = self.tracked + self.lost
        return 1e3 * n / total if total > 0 and n else float("nan")


def check_frame_size(
    image: NDArray[np.uint8], width: int, height: int, *, what: str, setup_path: Path | None = None
) -> None:
    """Raise a one-line UserError when ``image`` (H, W[, 3]) is not ``width`` x ``height`` pixels
    (the setup's camera, from ``setup_path`` where it came from a file)."""
    h, w = image.shape[:2]
    if (w, h) != (width, height):
        where = f" ({setup_path}: [camera] width, height)" if setup_path is not None else ""
        raise UserError(
            f"{what} are {w}x{h} but the setup's camera is {width}x{height}{where}: "
            "use the setup of this camera (or calibrate it)"
        )


def run_tracker(
    tracker: Tracker,
    frames: Iterable[Frame],
    *,
    sinks: Iterable[FrameSink] = (),
    should_stop: Callable[[], bool] = lambda: False,
    should_search: Callable[[], bool] = lambda: False,
) -> RunSummary:
    """Track every frame of ``frames`` and hand each result to every sink.

    After each frame, ``should_stop`` says whether to end the run (a window closed) and
    ``should_search`` whether to drop the estimate and search the next frame for the arm
    (:meth:`Tracker.request_search`: a key in the window, a button in the browser page).

    A Ctrl-C (``KeyboardInterrupt``, from the source, the tracker or a sink) ends the run
    cleanly: the summary comes back with ``stopped == "interrupted"`` and the frames done so far,
    and the caller closes its outputs as after a normal end.

    Raises
    ------
    UserError
        When the frames' size is not the setup's, when the source gives no frame at all, or
        when it ends before the background period does.
    """
    camera = tracker.setup.camera
    summary = RunSummary()
    sink_list = list(sinks)
    start = time.perf_counter()
    try:
        for frame in frames:
            check_frame_size(
                frame.image,
                camera.width,
                camera.height,
                what="the source's frames",
                setup_path=tracker.setup.path,
            )
            result = tracker.process(frame.image, frame.time_s, frame.index)
            summary.frames += 1
            if result.status == "tracking":
                summary.tracked += 1
            elif result.status == "lost":
                summary.lost += 1
            else:
                summary.init += 1
            for key, ms in result.stage_ms.items():
                summary.stage_ms[key] = summary.stage_ms.get(key, 0.0) + ms
            for sink in sink_list:
                sink(frame.image, result)
            if should_stop():
                summary.stopped = "stopped by the display"
                break
            if should_search():
                tracker.request_search()
    except KeyboardInterrupt:
        summary.stopped = "interrupted"
    summary.seconds = time.perf_counter() - start
    if summary.stopped:
        return summary
    if summary.frames == 0:
        raise UserError("the source gave no frames (an empty or unreadable video?)")
    if tracker.background is None:
        needed = tracker.setup.background_frames
        raise UserError(
            f"the source ended after {summary.frames} frames, before the {needed} frames of empty scene "
            "that the background model learns from"
        )
    return summary
