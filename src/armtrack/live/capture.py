"""Frame capture in a background thread that always hands out the newest frame.

A webcam delivers frames at its own pace; a tracker that falls behind must not fall further
and further behind. :class:`LatestFrameCapture` reads in a thread and keeps only the newest
frame: frames the consumer did not take in time are dropped (and counted), so the lag stays
below one frame period plus the consumer's own time.

A video file or a folder of images can stand in for a camera. With ``realtime=True`` the
file is paced at its own frame rate, so a slow consumer sees drops exactly as with a camera;
with ``realtime=False`` every frame is handed out in order (the producer waits).
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.io.video import IMAGE_SUFFIXES

#: Frame rate assumed for a folder of images, frames per second.
DEFAULT_FOLDER_FPS = 30.0

#: Frames buffered ahead when every frame is handed out (``realtime=False``).
_PREFETCH = 4

#: Consecutive failed reads after which a camera is taken as gone.
_CAMERA_RETRIES = 10


@dataclass(frozen=True, eq=False)
class CapturedFrame:
    """One frame as handed to the consumer.

    Attributes
    ----------
    image : (H, W, 3) uint8 array
        BGR image.
    index : int
        Capture counter from 0; frames dropped in between are skipped, so indices can jump.
    time_s : float
        Capture time, seconds since the first frame (``time.monotonic`` at grab for cameras,
        the file's own timestamps for files).
    dropped : int
        Frames dropped so far because the consumer had not taken them.
    """

    image: NDArray[np.uint8]
    index: int
    time_s: float
    dropped: int


class _Reader:
    """Uniform frame source: ``read() -> (image or None, timestamp_s or None)``."""

    fps: float | None = None

    def read(self) -> tuple[NDArray[np.uint8] | None, float | None]:
        raise NotImplementedError

    def release(self) -> None:
        pass


def _open_video_capture(source: int | str) -> cv2.VideoCapture:
    """cv2.VideoCapture factory (a seam for tests that stand in a failing camera).

    OpenCV's own warnings while it opens (a camera index that is not there prints two) are held
    back: the caller says in one line what failed."""
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        return cv2.VideoCapture(source)
    finally:
        cv2.utils.logging.setLogLevel(level)


class _CvReader(_Reader):
    def __init__(self, cap: cv2.VideoCapture, *, is_file: bool) -> None:
        self.cap = cap
        self.is_file = is_file
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if np.isfinite(fps) and fps > 0 else None
        self._count = 0
        self._last_msec = -1.0

    def read(self) -> tuple[NDArray[np.uint8] | None, float | None]:
        ok, image = self.cap.read()
        if not ok or image is None:
            return None, None
        stamp: float | None = None
        if self.is_file:
            msec = float(self.cap.get(cv2.CAP_PROP_POS_MSEC))
            # Some containers report no timestamps (0 throughout): fall back to index / fps.
            if np.isfinite(msec) and msec > self._last_msec and (msec > 0 or self._count == 0):
                stamp = msec / 1000.0
                self._last_msec = msec
            else:
                stamp = self._count / (self.fps or DEFAULT_FOLDER_FPS)
        self._count += 1
        return np.asarray(image, dtype=np.uint8), stamp

    def release(self) -> None:
        self.cap.release()


class _FolderReader(_Reader):
    def __init__(self, paths: list[Path], fps: float) -> None:
        self.paths = paths
        self.fps = fps
        self.rate = fps
        self._next = 0

    def read(self) -> tuple[NDArray[np.uint8] | None, float | None]:
        if self._next >= len(self.paths):
            return None, None
        path = self.paths[self._next]
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise UserError(f"cannot read image {path}")
        stamp = self._next / self.rate
        self._next += 1
        return np.asarray(image, dtype=np.uint8), stamp


def _camera_index(source: int | str | os.PathLike[str]) -> int | None:
    if isinstance(source, bool):
        raise UserError(f"capture source must be a camera index, device or file, got {source!r}")
    if isinstance(source, int):
        return source
    text = str(source)
    return int(text) if text.isdigit() else None


class LatestFrameCapture:
    """Read a camera (or a file standing in for one) in a thread; hand out the newest frame.

    Parameters
    ----------
    source : int, str or path
        Webcam index (``0`` or ``"0"``), device path (``/dev/video0``), video file or folder
        of images (sorted by name).
    realtime : bool, optional
        Files only: pace reads at the file's frame rate and drop frames the consumer misses
        (True), or hand out every frame (False, the default for files). Cameras are always
        real time.
    width, height : int, optional
        Requested capture size in pixels (cameras: asked of the driver; files: frames are
        resized to it).
    fps : float, optional
        Frame rate of an image folder (default 30) or to override a file's, frames per second.
    stall_s : float
        A camera that delivers no frame for this long is taken as gone, seconds.

    Raises
    ------
    UserError
        If the source cannot be opened or yields no first frame.

    Notes
    -----
    :meth:`read` returns None at the end of the source or when the camera goes away; then
    :attr:`error` says why (None at a normal end of file).
    """

    def __init__(
        self,
        source: int | str | os.PathLike[str],
        *,
        realtime: bool | None = None,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        stall_s: float = 5.0,
    ) -> None:
        if (width is None) != (height is None):
            raise UserError("capture size needs both width and height")
        if width is not None and height is not None and (width <= 0 or height <= 0):
            raise UserError(f"capture size must be positive, got {width}x{height}")
        if fps is not None and not fps > 0:
            raise UserError(f"capture fps must be positive, got {fps}")
        self.error: str | None = None
        self._stall_s = float(stall_s)
        self._size = None if width is None or height is None else (int(width), int(height))
        index = _camera_index(source)
        self.is_camera = index is not None or str(source).startswith("/dev/")
        self.description = f"camera {index}" if index is not None else str(source)
        self._reader = self._open(source, index, fps)
        if fps is not None:
            self._reader.fps = float(fps)
        self.realtime = True if self.is_camera else bool(realtime)
        if self.realtime and not self.is_camera and not self._reader.fps:
            raise UserError(f"{self.description}: the file gives no frame rate; pass fps for realtime pacing")

        first, stamp = self._reader.read()
        if first is None:
            self._reader.release()
            raise UserError(f"cannot read a first frame from {self.description}")
        first = self._resize(first)
        self.height, self.width = int(first.shape[0]), int(first.shape[1])
        self._t0 = time.monotonic()
        self._file_t0 = stamp if stamp is not None else 0.0

        self._cond = threading.Condition()
        self._buffer: deque[CapturedFrame] = deque()
        self._dropped = 0
        self._ended = False
        self._closing = False
        self._last_frame_monotonic = self._t0
        self._buffer.append(CapturedFrame(first, 0, 0.0, 0))
        self._thread = threading.Thread(target=self._run, name="armtrack-capture", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ opening
    def _open(self, source: int | str | os.PathLike[str], index: int | None, fps: float | None) -> _Reader:
        if index is not None:
            cap = _open_video_capture(index)
            if not cap.isOpened():
                raise UserError(f"cannot open camera {index}: no such camera, or it is in use")
            self._configure_camera(cap)
            return _CvReader(cap, is_file=False)
        text = str(source)
        path = Path(text)
        if text.startswith("/dev/"):
            if not path.exists():
                raise UserError(f"cannot open camera {text}: no such device")
            cap = _open_video_capture(text)
            if not cap.isOpened():
                raise UserError(f"cannot open camera {text}: not a capture device, or it is in use")
            self._configure_camera(cap)
            return _CvReader(cap, is_file=False)
        if path.is_dir():
            images = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not images:
                raise UserError(
                    f"cannot open {path}: the folder holds no images ({', '.join(IMAGE_SUFFIXES)})"
                )
            return _FolderReader(images, float(fps or DEFAULT_FOLDER_FPS))
        if not path.exists():
            raise UserError(f"cannot open {path}: no such file, camera index or device")
        cap = _open_video_capture(text)
        if not cap.isOpened():
            raise UserError(f"cannot open {path}: OpenCV cannot read it as a video")
        return _CvReader(cap, is_file=True)

    def _configure_camera(self, cap: cv2.VideoCapture) -> None:
        # A one-frame driver buffer keeps the driver itself from adding lag.
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        if self._size is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self._size[0])
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self._size[1])

    def _resize(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        if image.ndim == 2:
            image = np.asarray(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
        if self._size is not None and not self.is_camera and (image.shape[1], image.shape[0]) != self._size:
            image = np.asarray(cv2.resize(image, self._size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
        return image

    # ------------------------------------------------------------------ properties
    @property
    def fps(self) -> float | None:
        """The source's frame rate if it gives one, frames per second."""
        return self._reader.fps

    @property
    def dropped(self) -> int:
        """Frames dropped so far."""
        with self._cond:
            return self._dropped

    # ------------------------------------------------------------------ producer
    def _run(self) -> None:
        index = 0
        try:
            while True:
                with self._cond:
                    if not self.realtime:
                        while len(self._buffer) >= _PREFETCH and not self._closing:
                            self._cond.wait(0.2)
                    if self._closing:
                        return
                image, stamp = self._reader.read()
                failures = 0
                while image is None and self.is_camera and failures < _CAMERA_RETRIES and not self._closing:
                    # A camera may miss a frame now and then; only a run of misses means it is gone.
                    failures += 1
                    time.sleep(0.02)
                    image, stamp = self._reader.read()
                if image is None:
                    with self._cond:
                        if self.is_camera and not self._closing:
                            self.error = f"{self.description} stopped delivering frames"
                        self._ended = True
                        self._cond.notify_all()
                    return
                image = self._resize(image)
                index += 1
                now = time.monotonic()
                if self.is_camera or stamp is None:
                    time_s = now - self._t0
                else:
                    time_s = stamp - self._file_t0
                    if self.realtime:
                        # Pace the file at its own rate, as a camera would deliver it.
                        delay = self._t0 + time_s - now
                        if delay > 0:
                            with self._cond:
                                if self._cond.wait_for(lambda: self._closing, timeout=delay):
                                    return
                with self._cond:
                    if self.realtime and self._buffer:
                        self._dropped += len(self._buffer)
                        self._buffer.clear()
                    self._buffer.append(CapturedFrame(image, index, float(time_s), self._dropped))
                    self._last_frame_monotonic = time.monotonic()
                    self._cond.notify_all()
        except Exception as exc:  # a decoder failure must end read(), not hang it
            with self._cond:
                self.error = f"{self.description}: capture failed: {exc}"
                self._ended = True
                self._cond.notify_all()

    # ------------------------------------------------------------------ consumer
    def read(self, timeout: float | None = None) -> CapturedFrame | None:
        """The newest frame not yet handed out, waiting for one if needed.

        Parameters
        ----------
        timeout : float, optional
            Longest wait, seconds (None: until a frame comes, the source ends or a camera
            stalls for ``stall_s``).

        Returns
        -------
        CapturedFrame or None
            None at the end of the source or when the camera went away (see :attr:`error`).

        Raises
        ------
        TimeoutError
            If ``timeout`` passed with no frame while the source is still live.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while True:
                if self._buffer:
                    frame = self._buffer.popleft()
                    self._cond.notify_all()
                    # The frame carries the drop count as of its hand-out.
                    return CapturedFrame(frame.image, frame.index, frame.time_s, self._dropped)
                if self._ended or self._closing:
                    return None
                now = time.monotonic()
                if self.is_camera and now - self._last_frame_monotonic > self._stall_s:
                    self.error = (
                        f"{self.description} stopped delivering frames "
                        f"(none for {now - self._last_frame_monotonic:.1f} s)"
                    )
                    self._ended = True
                    return None
                if deadline is not None and now >= deadline:
                    raise TimeoutError(f"no frame from {self.description} within {timeout} s")
                # Short waits keep Ctrl-C and the stall check responsive.
                wait = 0.1 if deadline is None else min(0.1, max(deadline - now, 0.0))
                self._cond.wait(wait)

    def __iter__(self) -> LatestFrameCapture:
        return self

    def __next__(self) -> CapturedFrame:
        frame = self.read()
        if frame is None:
            raise StopIteration
        return frame

    # ------------------------------------------------------------------ closing
    def close(self) -> None:
        """Stop the thread, wait for it and release the device."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout=max(self._stall_s, 2.0))
        if not self._thread.is_alive():
            # Releasing while the thread is inside a blocking read would be unsafe.
            self._reader.release()

    def __enter__(self) -> LatestFrameCapture:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
