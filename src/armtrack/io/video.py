"""Frame sources: a video file, a folder of numbered images, or (through armtrack.live) a camera.

A source yields :class:`Frame` objects in order, each with its index in the source and its time in
seconds since the source's first frame.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from armtrack.errors import UserError
from armtrack.tracking.run import Frame

# FFmpeg logs its own complaint about an unreadable file ("moov atom not found") on the
# terminal before our one-line message; OpenCV reads this when its FFmpeg backend starts. A
# value the user set is kept.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def sequence_media(path: Path) -> Path:
    """The frames of a sequence folder as FORMATS.md lays it out: ``frames/`` (lossless) if
    present, else ``video.mp4``; any other path is returned as it is."""
    if path.is_dir():
        if (path / "frames").is_dir():
            return path / "frames"
        if (path / "video.mp4").is_file():
            return path / "video.mp4"
    return path


class FileSource:
    """Frames of a video file or an image folder.

    Parameters
    ----------
    path : str or Path
        A video file OpenCV can read, or a folder of images (sorted by name), or a sequence
        folder holding ``video.mp4`` or ``frames/``.
    fps : float or None
        Frame rate for timestamps where the source has none (image folders) or to override it.
    """

    def __init__(self, path: str | Path, *, fps: float | None = None):
        path = Path(path)
        if not path.exists():
            raise UserError(f"{path}: no such file or folder")
        path = sequence_media(path)
        self.path = path
        self._images: list[Path] | None = None
        self._capture: cv2.VideoCapture | None = None
        if path.is_dir():
            images = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not images:
                raise UserError(f"{path}: folder holds no images ({', '.join(IMAGE_SUFFIXES)})")
            self._images = images
            self.fps = fps or 30.0
            self.frame_count = len(images)
            first = cv2.imread(str(images[0]), cv2.IMREAD_COLOR)
            if first is None:
                raise UserError(f"{images[0]}: cannot read image")
            self.height, self.width = first.shape[:2]
        else:
            cap = cv2.VideoCapture(str(path))
            if not cap.isOpened():
                raise UserError(f"{path}: cannot open video (is it a video file OpenCV can read?)")
            self._capture = cap
            native = cap.get(cv2.CAP_PROP_FPS)
            self.fps = fps or (native if native and native > 0 else 30.0)
            self.frame_count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            self.width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
            self.height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))

    def __iter__(self) -> Iterator[Frame]:
        if self._images is not None:
            for k, p in enumerate(self._images):
                img = cv2.imread(str(p), cv2.IMREAD_COLOR)
                if img is None:
                    raise UserError(f"{p}: cannot read image")
                yield Frame(k, k / self.fps, np.asarray(img, dtype=np.uint8))
            return
        assert self._capture is not None
        k = 0
        while True:
            ok, img = self._capture.read()
            if not ok or img is None:
                break
            yield Frame(k, k / self.fps, np.asarray(img, dtype=np.uint8))
            k += 1

    def close(self) -> None:
        if self._capture is not None:
            self._capture.release()

    def __enter__(self) -> FileSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
