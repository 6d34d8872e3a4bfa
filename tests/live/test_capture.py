"""Capture with a video file (and fakes) standing in for a webcam."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from armtrack.errors import UserError
from armtrack.live import capture as capture_mod
from armtrack.live.capture import LatestFrameCapture

FPS = 30.0
N_FRAMES = 45
N_BITS = 6  # frame i shows i in binary as six black or white columns, robust to compression


def _frame_image(i: int) -> np.ndarray:
    image = np.zeros((48, 64, 3), np.uint8)
    for bit in range(N_BITS):
        if i >> bit & 1:
            image[:, bit * 10 + 2 : bit * 10 + 10] = 255
    return image


def _grey_index(image: np.ndarray) -> int:
    bits = [image[8:40, bit * 10 + 3 : bit * 10 + 9].mean() > 128 for bit in range(N_BITS)]
    return sum(1 << k for k, b in enumerate(bits) if b)


@pytest.fixture(scope="module")
def video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("capture") / "grey.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), FPS, (64, 48))
    assert writer.isOpened()
    for i in range(N_FRAMES):
        writer.write(_frame_image(i))
    writer.release()
    return path


def test_every_frame_in_order_without_realtime(video: Path) -> None:
    with LatestFrameCapture(video, realtime=False) as cap:
        assert (cap.width, cap.height, cap.fps) == (64, 48, FPS)
        frames = []
        while (f := cap.read(timeout=5.0)) is not None:
            frames.append(f)
        assert cap.read(timeout=1.0) is None  # still None, no exception
        assert cap.error is None
    assert [f.index for f in frames] == list(range(N_FRAMES))
    assert [_grey_index(f.image) for f in frames] == list(range(N_FRAMES))
    np.testing.assert_allclose([f.time_s for f in frames], np.arange(N_FRAMES) / FPS, atol=1e-3)
    assert frames[-1].dropped == 0
    assert frames[0].image.shape == (48, 64, 3) and frames[0].image.dtype == np.uint8


def test_slow_consumer_gets_newest_frames_with_bounded_lag(video: Path) -> None:
    got = []
    with LatestFrameCapture(video, realtime=True) as cap:
        start = time.monotonic()
        while (f := cap.read(timeout=5.0)) is not None:
            behind = (time.monotonic() - start) * FPS - f.index  # frames between this one and "now"
            got.append((f, behind))
            time.sleep(0.1)  # a consumer three frame periods slow
        dropped = cap.dropped
    frames = [f for f, _ in got]
    indices = [f.index for f in frames]
    assert len(frames) + dropped == N_FRAMES  # every frame was handed out or counted as dropped
    assert 10 <= len(frames) <= 22  # 1.5 s of video at about 0.1 s per read
    assert dropped >= 20
    assert np.all(np.diff(indices) >= 1) and max(np.diff(indices)) >= 2  # indices jump over drops
    assert max(behind for _, behind in got) < 3.0  # the handed frame is never more than ~a read old
    assert [_grey_index(f.image) for f in frames] == indices  # index and image belong together
    times = np.array([f.time_s for f in frames])
    assert np.all(np.diff(times) > 0)
    np.testing.assert_allclose(times, np.array(indices) / FPS, atol=1e-3)
    assert frames[-1].dropped == dropped


def test_folder_of_images_with_resize(tmp_path: Path) -> None:
    for i in range(5):
        cv2.imwrite(str(tmp_path / f"f{i:03d}.png"), np.full((20, 30), 40 * i, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    with LatestFrameCapture(tmp_path, fps=10.0, width=60, height=40) as cap:
        frames = list(cap)
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert [f.time_s for f in frames] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert frames[3].image.shape == (40, 60, 3)
    assert int(frames[3].image.mean()) == 120


def test_sources_that_cannot_be_opened(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    level = cv2.utils.logging.getLogLevel()
    with pytest.raises(UserError, match=r"^cannot open camera 97: no such camera"):
        LatestFrameCapture(97)
    # OpenCV's own warnings about the missing camera are held back, its log level restored
    assert "WARN" not in capfd.readouterr().err
    assert cv2.utils.logging.getLogLevel() == level
    with pytest.raises(UserError, match=r"cannot open camera 97"):
        LatestFrameCapture("97")
    with pytest.raises(UserError, match=r"^cannot open camera /dev/video97: no such device$"):
        LatestFrameCapture("/dev/video97")
    with pytest.raises(UserError, match=r"no such file, camera index or device"):
        LatestFrameCapture(tmp_path / "missing.mp4")
    with pytest.raises(UserError, match=r"the folder holds no images"):
        LatestFrameCapture(tmp_path)
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"this is no video")
    with pytest.raises(UserError, match=r"junk.mp4"):
        LatestFrameCapture(junk)
    with pytest.raises(UserError, match="both width and height"):
        LatestFrameCapture(97, width=640)


class _FakeCamera:
    """A cv2.VideoCapture stand-in: ``n_good`` frames 10 ms apart, then failures or a hang."""

    def __init__(self, n_good: int, *, hang: threading.Event | None = None) -> None:
        self.n_good = n_good
        self.hang = hang
        self.reads = 0
        self.released = False

    def isOpened(self) -> bool:  # noqa: N802 - cv2's name
        return True

    def set(self, prop: int, value: float) -> bool:
        return True

    def get(self, prop: int) -> float:
        return 0.0

    def read(self) -> tuple[bool, np.ndarray | None]:
        self.reads += 1
        if self.reads <= self.n_good:
            time.sleep(0.01)
            return True, np.full((8, 8, 3), self.reads, np.uint8)
        if self.hang is not None:
            self.hang.wait(5.0)
        return False, None

    def release(self) -> None:
        self.released = True


def test_camera_that_goes_away_ends_with_a_message(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = _FakeCamera(6)
    monkeypatch.setattr(capture_mod, "_open_video_capture", lambda source: fake)
    t0 = time.monotonic()
    with LatestFrameCapture(0) as cap:
        frames = []
        while (f := cap.read(timeout=3.0)) is not None:
            frames.append(f)
        assert cap.error == "camera 0 stopped delivering frames"
        assert len(frames) + cap.dropped == 6
    assert time.monotonic() - t0 < 2.0
    assert fake.released
    assert frames[0].index == 0 and np.all(np.diff([f.index for f in frames]) >= 1)
    assert all(np.diff([f.time_s for f in frames]) > 0)


def test_camera_that_hangs_is_taken_as_gone(monkeypatch: pytest.MonkeyPatch) -> None:
    release = threading.Event()
    fake = _FakeCamera(2, hang=release)
    monkeypatch.setattr(capture_mod, "_open_video_capture", lambda source: fake)
    cap = LatestFrameCapture(0, stall_s=0.3)
    try:
        assert cap.read(timeout=2.0) is not None
        assert cap.read(timeout=2.0) is not None
        t0 = time.monotonic()
        assert cap.read() is None
        waited = time.monotonic() - t0
        assert cap.error is not None and cap.error.startswith(
            "camera 0 stopped delivering frames (none for 0."
        )
        assert 0.2 < waited < 1.0
    finally:
        release.set()
        cap.close()


def test_read_timeout_while_live(monkeypatch: pytest.MonkeyPatch) -> None:
    release = threading.Event()
    fake = _FakeCamera(1, hang=release)
    monkeypatch.setattr(capture_mod, "_open_video_capture", lambda source: fake)
    cap = LatestFrameCapture(0, stall_s=5.0)
    try:
        assert cap.read(timeout=1.0) is not None
        with pytest.raises(TimeoutError, match="no frame from camera 0 within 0.2 s"):
            cap.read(timeout=0.2)
    finally:
        release.set()
        cap.close()
