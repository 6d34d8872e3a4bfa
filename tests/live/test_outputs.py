"""Sinks, the sink group and the command-line options that build them."""

from __future__ import annotations

import argparse
import json
import socket
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pytest
from pythonosc.osc_message import OscMessage

from armtrack.errors import UserError
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.live import outputs
from armtrack.live.cli_options import add_live_arguments, build_sinks, parse_host_port, parse_udp_url
from armtrack.live.outputs import GUI_MISSING, ComposedView, OutputSink, SinkGroup, VideoSink, WindowSink
from armtrack.live.stream import OscSink, UdpJsonSink
from armtrack.tracking.result import FrameResult
from armtrack.viz.display import layout_for
from armtrack.viz.server import BrowserSink


def _frame(level: int = 90) -> np.ndarray:
    return np.full((480, 640, 3), level, np.uint8)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_live_arguments(p)
    return p


class _Recorder:
    def __init__(self, view: ComposedView) -> None:
        self.view = view
        self.images: list[np.ndarray] = []

    def handle(self, frame_bgr: np.ndarray | None, result: FrameResult) -> None:
        self.images.append(self.view.get(frame_bgr, result))

    def close(self) -> None:
        pass


def test_video_sink_writes_composed_frames(
    tmp_path: Path, camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    view = ComposedView(camera, arm)
    path = tmp_path / "view.mp4"
    rec = _Recorder(view)
    video = VideoSink(path, 25.0, view)
    assert isinstance(video, OutputSink)
    with SinkGroup([video, rec], view) as group:
        for i in range(6):
            group.handle(_frame(40 * i), tracking_result.__class__(frame=i, time_s=i / 25, status="init"))
    assert view.renders == 6  # drawn once per frame, shared by both sinks
    assert video.frames == 6
    cap = cv2.VideoCapture(str(path))
    lay = layout_for(480, 640)
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (lay.width, lay.height)
    assert cap.get(cv2.CAP_PROP_FPS) == 25.0
    frames = []
    while (got := cap.read())[0]:
        frames.append(got[1])
    assert len(frames) == 6
    # the camera panel's grey level follows the input frames
    levels = [float(f[200:300, 100:200].mean()) for f in frames]
    np.testing.assert_allclose(levels, [40 * i for i in range(6)], atol=4)


def test_video_sink_bad_paths(tmp_path: Path, camera: Camera, arm: ArmShape) -> None:
    view = ComposedView(camera, arm)
    with pytest.raises(UserError, match=r"--save-video .*view.xyz: use one of \.avi, \.m4v"):
        VideoSink(tmp_path / "view.xyz", 30.0, view)
    with pytest.raises(UserError, match=r"folder .*nowhere does not exist"):
        VideoSink(tmp_path / "nowhere" / "view.mp4", 30.0, view)
    with pytest.raises(UserError, match="positive frame rate, got 0.0"):
        VideoSink(tmp_path / "view.mp4", 0.0, view)


def test_window_sink_without_gui(monkeypatch: pytest.MonkeyPatch, camera: Camera, arm: ArmShape) -> None:
    def no_gui(*args: object) -> None:
        raise cv2.error("The function is not implemented")

    monkeypatch.setattr(outputs.cv2, "namedWindow", no_gui)
    with pytest.raises(UserError) as info:
        WindowSink(ComposedView(camera, arm))
    assert str(info.value) == "--show needs a GUI build of OpenCV (pip install opencv-python)" == GUI_MISSING


def _fake_window(monkeypatch: pytest.MonkeyPatch, keys: list[int], shown: list[np.ndarray]) -> None:
    """OpenCV's window calls replaced: the frames shown are kept, the keys pressed are ``keys``."""
    pressed = iter(keys)
    monkeypatch.setattr(outputs.cv2, "namedWindow", lambda *a: None)
    monkeypatch.setattr(outputs.cv2, "imshow", lambda title, img: shown.append(img))
    monkeypatch.setattr(outputs.cv2, "waitKey", lambda delay: next(pressed, -1))
    monkeypatch.setattr(outputs.cv2, "getWindowProperty", lambda *a: 1.0)
    monkeypatch.setattr(outputs.cv2, "destroyWindow", lambda *a: None)


def test_window_sink_q_stops(
    monkeypatch: pytest.MonkeyPatch, camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    shown: list[np.ndarray] = []
    _fake_window(monkeypatch, [-1, -1, ord("q")], shown)
    view = ComposedView(camera, arm)
    group = SinkGroup([WindowSink(view)], view)
    stops = []
    for _ in range(3):
        group.handle(_frame(), tracking_result)
        stops.append(group.wants_stop)
    group.close()
    assert stops == [False, False, True]
    assert shown[0].shape == (516, 1200, 3)


def test_window_sink_r_asks_for_a_search(
    monkeypatch: pytest.MonkeyPatch, camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    shown: list[np.ndarray] = []
    _fake_window(monkeypatch, [-1, ord("r"), -1, ord("R")], shown)
    view = ComposedView(camera, arm)
    group = SinkGroup([WindowSink(view)], view)
    asked = []
    for _ in range(4):
        group.handle(_frame(), tracking_result)
        asked.append(group.take_search_request())
    group.close()
    # each key press is one request, taken once; the run goes on
    assert asked == [False, True, False, True]
    assert not group.wants_stop and len(shown) == 4


def test_parse_addresses() -> None:
    assert parse_host_port("8000", option="--serve") == ("127.0.0.1", 8000)
    assert parse_host_port(":8000", option="--serve") == ("127.0.0.1", 8000)
    assert parse_host_port("0.0.0.0:8080", option="--serve") == ("0.0.0.0", 8080)
    assert parse_host_port("[::1]:9000", option="--osc") == ("::1", 9000)
    assert parse_host_port("localhost:57120", option="--osc") == ("localhost", 57120)
    assert parse_udp_url("udp://127.0.0.1:9000") == ("127.0.0.1", 9000)
    assert parse_udp_url("udp://:9000/") == ("127.0.0.1", 9000)
    assert parse_udp_url("192.168.1.5:9000") == ("192.168.1.5", 9000)
    bad = {
        ("abc", "--serve"): r"^--serve expects \[HOST:\]PORT .*got 'abc'$",
        ("host:", "--osc"): r"^--osc expects \[HOST:\]PORT",
        ("70000", "--osc"): r"^--osc: port must be 1..65535, got 70000$",
        ("::1:9000", "--osc"): r"^--osc: write an IPv6 host in brackets",
        ("[::1]9000", "--osc"): r"^--osc expects",
    }
    for (text, option), pattern in bad.items():
        with pytest.raises(UserError, match=pattern):
            parse_host_port(text, option=option)
    with pytest.raises(UserError, match=r"^--stream supports udp://HOST:PORT only, got 'tcp://x:1'$"):
        parse_udp_url("tcp://x:1")
    with pytest.raises(UserError, match=r"^--stream expects"):
        parse_udp_url("udp://127.0.0.1")


def test_help_states_defaults() -> None:
    text = " ".join(_parser().format_help().split())
    for option in (
        "--show",
        "--save-video FILE",
        "--serve [HOST:]PORT",
        "--stream udp://HOST:PORT",
        "--osc HOST:PORT",
    ):
        assert option in text
    assert text.count("127.0.0.1") >= 3


def test_build_sinks_streams_to_loopback(
    tmp_path: Path, camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    osc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for s in (udp, osc):
        s.bind(("127.0.0.1", 0))
        s.settimeout(2.0)
    argv = [
        "--serve",
        "0",
        "--stream",
        f"udp://127.0.0.1:{udp.getsockname()[1]}",
        "--osc",
        f"127.0.0.1:{osc.getsockname()[1]}",
        "--osc-bundle",
        "--save-video",
        str(tmp_path / "v.avi"),
    ]
    group = build_sinks(_parser().parse_args(argv), camera, arm)
    try:
        kinds = [type(s) for s in group.sinks]
        assert kinds == [VideoSink, BrowserSink, UdpJsonSink, OscSink]
        frame = _frame()
        group.handle(frame, tracking_result)
        group.handle(frame, tracking_result)  # the same frame again: drawn once
        assert group.view is not None and group.view.renders == 1
        assert json.loads(udp.recv(65536))["frame"] == 7
        packet = osc.recv(65536)
        assert packet.startswith(b"#bundle")
        assert OscMessage(packet[packet.index(b"/armtrack") :]).address == "/armtrack/frame"
        browser = group.sinks[1]
        assert isinstance(browser, BrowserSink) and browser.host == "127.0.0.1"
        with urllib.request.urlopen(browser.url + "state.json", timeout=5) as r:
            assert json.loads(r.read())["frame"] == 7
        assert not group.wants_stop
    finally:
        group.close()
        udp.close()
        osc.close()
    assert (tmp_path / "v.avi").stat().st_size > 1000


def test_build_sinks_errors_leave_nothing_open(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, camera: Camera, arm: ArmShape
) -> None:
    with pytest.raises(UserError, match=r"^--stream expects"):
        build_sinks(_parser().parse_args(["--stream", "udp://nohost"]), camera, arm)

    def no_gui(*args: object) -> None:
        raise cv2.error("The function is not implemented")

    monkeypatch.setattr(outputs.cv2, "namedWindow", no_gui)
    closed: list[str] = []
    original_close = BrowserSink.close

    def spy_close(self: BrowserSink) -> None:
        closed.append("browser")
        original_close(self)

    monkeypatch.setattr(BrowserSink, "close", spy_close)
    with pytest.raises(UserError, match="GUI build"):
        build_sinks(_parser().parse_args(["--show", "--serve", "0"]), camera, arm)
    assert closed == []  # --show failed first: the server was never started
    empty = build_sinks(_parser().parse_args([]), camera, arm)
    assert len(empty) == 0 and not empty.wants_stop
    empty.close()
