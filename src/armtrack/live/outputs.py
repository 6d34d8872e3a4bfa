"""Where each tracked frame goes: a window, a video file, a browser page, network streams.

Every output is an :class:`OutputSink` with ``handle(frame_bgr, result)`` and ``close()``. The
sinks that show the feedback display share one :class:`ComposedView`, so the display is drawn
once per frame however many of them there are. A :class:`SinkGroup` hands each frame to all
sinks and tells the tracker loop when one of them wants to stop (the window: ``q`` or Esc) or
wants the arm searched for afresh (the window: ``r``; the browser page's button).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Protocol, runtime_checkable

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.tracking.result import FrameResult
from armtrack.viz.display import ComposedView

ImageU8 = NDArray[np.uint8]

__all__ = ["ComposedView", "OutputSink", "SinkGroup", "VideoSink", "WindowSink", "GUI_MISSING"]

GUI_MISSING = "--show needs a GUI build of OpenCV (pip install opencv-python)"


@runtime_checkable
class OutputSink(Protocol):
    """Something that takes each tracked frame."""

    def handle(self, frame_bgr: ImageU8 | None, result: FrameResult) -> None:
        """Take one frame: the camera image (BGR) and the tracker's result for it."""

    def close(self) -> None:
        """Flush and release; called once at the end of the run."""


class WindowSink:
    """Show the feedback display in an OpenCV window; ``q`` or Esc sets :attr:`wants_stop`, ``r``
    sets :attr:`wants_search` (search the frame for the arm afresh).

    Raises
    ------
    UserError
        If this OpenCV build has no GUI (opencv-python-headless).
    """

    def __init__(self, view: ComposedView, *, title: str = "armtrack") -> None:
        self.view = view
        self.title = title
        self.wants_stop = False
        self.wants_search = False
        try:
            cv2.namedWindow(title, cv2.WINDOW_AUTOSIZE)
        except cv2.error as exc:
            raise UserError(GUI_MISSING) from exc

    def handle(self, frame_bgr: ImageU8 | None, result: FrameResult) -> None:
        cv2.imshow(self.title, self.view.get(frame_bgr, result))
        key = cv2.waitKey(1) & 0xFF
        if key in (ord("q"), ord("Q"), 27):
            self.wants_stop = True
        elif key in (ord("r"), ord("R")):
            self.wants_search = True
        try:
            # A window closed with the mouse ends the run as well.
            if cv2.getWindowProperty(self.title, cv2.WND_PROP_VISIBLE) < 1:
                self.wants_stop = True
        except cv2.error:
            self.wants_stop = True

    def take_search(self) -> bool:
        """True once after each ``r``: the request is cleared."""
        asked, self.wants_search = self.wants_search, False
        return asked

    def close(self) -> None:
        try:
            cv2.destroyWindow(self.title)
            cv2.waitKey(1)
        except cv2.error:
            pass


_FOURCC = {".mp4": "mp4v", ".m4v": "mp4v", ".mov": "mp4v", ".avi": "MJPG", ".mkv": "mp4v"}


class VideoSink:
    """Write the feedback display to a video file (opened at the first frame, at its size).

    Parameters
    ----------
    path : path
        Output file; the codec follows the suffix (``.mp4``/``.mov``/``.mkv``: MPEG-4, ``.avi``: MJPEG).
    fps : float
        Frame rate written into the file, frames per second.
    view : ComposedView
    """

    def __init__(self, path: str | Path, fps: float, view: ComposedView) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in _FOURCC:
            raise UserError(f"--save-video {self.path}: use one of {', '.join(sorted(_FOURCC))}")
        if not self.path.parent.is_dir():
            raise UserError(f"--save-video {self.path}: folder {self.path.parent} does not exist")
        if not (np.isfinite(fps) and fps > 0):
            raise UserError(f"--save-video needs a positive frame rate, got {fps}")
        self.fps = float(fps)
        self.view = view
        self.frames = 0
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None

    def handle(self, frame_bgr: ImageU8 | None, result: FrameResult) -> None:
        image = self.view.get(frame_bgr, result)
        size = (image.shape[1], image.shape[0])
        if self._writer is None:
            fourcc = cv2.VideoWriter.fourcc(*_FOURCC[self.path.suffix.lower()])
            writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, size)
            if not writer.isOpened():
                raise UserError(f"cannot write video {self.path}: OpenCV has no encoder for it")
            self._writer, self._size = writer, size
        elif size != self._size:
            image = np.asarray(cv2.resize(image, self._size), dtype=np.uint8)
        self._writer.write(image)
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None


class SinkGroup:
    """All outputs of a run: hands each frame to every sink, closes them all at the end.

    Parameters
    ----------
    sinks : sequence of OutputSink
    view : ComposedView, optional
        The shared display cache (kept for inspection: ``group.view.renders``).
    """

    def __init__(self, sinks: Iterable[OutputSink] = (), view: ComposedView | None = None) -> None:
        self.sinks: list[OutputSink] = list(sinks)
        self.view = view
        self._closed = False

    def __len__(self) -> int:
        return len(self.sinks)

    @property
    def wants_stop(self) -> bool:
        """True once any sink asks the run to end (a window's ``q`` or Esc)."""
        return any(bool(getattr(s, "wants_stop", False)) for s in self.sinks)

    def take_search_request(self) -> bool:
        """True if any sink has asked, since the last call, for the arm to be searched for
        afresh (a window's ``r``, the browser page's button); every sink's request is taken
        (and cleared) by its ``take_search()``."""
        takes = [getattr(s, "take_search", None) for s in self.sinks]
        asked = [bool(take()) for take in takes if callable(take)]  # every one, to clear them all
        return any(asked)

    def handle(self, frame_bgr: ImageU8 | None, result: FrameResult) -> None:
        for sink in self.sinks:
            sink.handle(frame_bgr, result)

    def close(self) -> None:
        """Close every sink even if one fails; the first failure is raised afterwards."""
        if self._closed:
            return
        self._closed = True
        first: BaseException | None = None
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as exc:  # keep closing the others (files must be flushed)
                first = first or exc
        if first is not None:
            raise first

    def __enter__(self) -> SinkGroup:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def sinks_of(group: SinkGroup, kind: type) -> Sequence[OutputSink]:
    """The sinks of ``group`` that are instances of ``kind``."""
    return [s for s in group.sinks if isinstance(s, kind)]
