"""The live page: routes fetched with urllib, and the page rendered by headless Chromium."""

from __future__ import annotations

import dataclasses
import http.client
import json
import os
import shutil
import signal
import socket
import subprocess
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np
import pytest

from armtrack.errors import UserError
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.tracking.result import FrameResult
from armtrack.viz.display import STATUS_BGR, ComposedView, layout_for
from armtrack.viz.server import BrowserSink
from armtrack.viz.view3d import ARM_BGR

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_MISSING = (
    f"{CHROMIUM} is missing: the browser test needs Debian's chromium (apt-get install -y chromium)"
)


@pytest.fixture
def sink(camera: Camera, arm: ArmShape) -> Iterator[BrowserSink]:
    s = BrowserSink(ComposedView(camera, arm), port=0)
    yield s
    s.close()


def _frame() -> np.ndarray:
    return np.full((480, 640, 3), 90, np.uint8)


def _get(url: str) -> tuple[int, str, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status, r.headers["Content-Type"], r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.headers["Content-Type"], e.read()


def _read_part(stream: BinaryIO) -> bytes:
    """One JPEG part of a multipart/x-mixed-replace stream."""
    line = stream.readline()
    while line in (b"\r\n", b"\n"):
        line = stream.readline()
    assert line.strip() == b"--frame"
    headers = {}
    while (line := stream.readline().strip()) != b"":
        key, value = line.decode().split(":", 1)
        headers[key.strip().lower()] = value.strip()
    assert headers["content-type"] == "image/jpeg"
    return stream.read(int(headers["content-length"]))


def test_routes_before_and_after_a_frame(sink: BrowserSink, tracking_result: FrameResult) -> None:
    base = sink.url
    assert base == f"http://127.0.0.1:{sink.port}/" and sink.port > 0
    assert _get(base + "state.json")[2] == b'{"type": "armtrack.waiting"}'
    assert _get(base + "frame.jpg")[0] == 503
    assert _get(base + "nothing")[0] == 404
    status, ctype, page = _get(base)
    assert (status, ctype) == (200, "text/html; charset=utf-8")
    assert b"/stream.mjpg" in page and b"/events" in page and b"/state.json" in page

    sink.handle(_frame(), tracking_result)
    status, ctype, body = _get(base + "state.json")
    state = json.loads(body)
    assert (status, ctype) == (200, "application/json")
    assert state["type"] == "armtrack.frame" and state["frame"] == 12 and state["status"] == "tracking"
    np.testing.assert_array_equal(state["hand"], tracking_result.hand_world)
    assert "fps" in state
    status, ctype, jpeg = _get(base + "frame.jpg")
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    lay = layout_for(480, 640)
    assert (status, ctype) == (200, "image/jpeg")
    assert image.shape == (lay.height, lay.width, 3)


def test_mjpeg_stream_sends_each_new_frame(sink: BrowserSink, tracking_result: FrameResult) -> None:
    sink.handle(_frame(), tracking_result)
    lay = layout_for(480, 640)
    bx, by, bw, bh = lay.badge_rect
    with urllib.request.urlopen(sink.url + "stream.mjpg", timeout=5) as r:
        assert r.headers["Content-Type"] == "multipart/x-mixed-replace; boundary=frame"
        first = cv2.imdecode(np.frombuffer(_read_part(r), np.uint8), cv2.IMREAD_COLOR)
        assert first.shape == (lay.height, lay.width, 3)
        assert np.abs(first[by + 2, bx + bw - 4].astype(int) - STATUS_BGR["tracking"]).max() < 25
        lost = dataclasses.replace(tracking_result, frame=13, status="lost", reason="occluded")
        sink.handle(_frame(), lost)
        second = cv2.imdecode(np.frombuffer(_read_part(r), np.uint8), cv2.IMREAD_COLOR)
        assert np.abs(second[by + 2, bx + bw - 4].astype(int) - STATUS_BGR["lost"]).max() < 25


def test_events_stream_state(sink: BrowserSink, tracking_result: FrameResult) -> None:
    sink.handle(_frame(), tracking_result)
    with urllib.request.urlopen(sink.url + "events", timeout=5) as r:
        assert r.headers["Content-Type"] == "text/event-stream"
        line = r.readline()
        assert line.startswith(b"data: ")
        assert json.loads(line[6:])["frame"] == 12
        assert r.readline() == b"\n"
        sink.handle(_frame(), dataclasses.replace(tracking_result, frame=14))
        assert json.loads(r.readline()[6:])["frame"] == 14


def test_close_stops_server_with_a_client_attached(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    s = BrowserSink(ComposedView(camera, arm), port=0)
    s.handle(_frame(), tracking_result)
    r = urllib.request.urlopen(s.url + "stream.mjpg", timeout=5)
    _read_part(r)
    t0 = time.monotonic()
    s.close()
    assert time.monotonic() - t0 < 2.0
    assert not s._thread.is_alive()
    r.close()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", s.port), timeout=1).close()


def test_search_button_posts_a_request(sink: BrowserSink) -> None:
    page = _get(sink.url)[2]
    assert b'id="search"' in page and b'"/search"' in page and b"POST" in page
    host = f"127.0.0.1:{sink.port}"
    conn = http.client.HTTPConnection("127.0.0.1", sink.port, timeout=5)
    try:
        conn.request("GET", "/search")
        r = conn.getresponse()
        r.read()
        assert r.status == 405 and r.getheader("Allow") == "POST"  # a GET asks nothing
        assert not sink.take_search()
        # another site's page may not drive the tracker
        conn.request("POST", "/search", body=b"", headers={"Origin": "http://evil.example"})
        r = conn.getresponse()
        r.read()
        assert r.status == 403 and not sink.take_search()
        # the page's own request, with a body, and the same connection stays usable after it
        conn.request("POST", "/search", body=b"x" * 1000, headers={"Origin": f"http://{host}"})
        r = conn.getresponse()
        r.read()
        assert r.status == 204
        conn.request("GET", "/state.json")
        r = conn.getresponse()
        assert r.status == 200 and json.loads(r.read())["type"] == "armtrack.waiting"
    finally:
        conn.close()
    assert sink.take_search()  # taken once, then cleared
    assert not sink.take_search()
    bad = http.client.HTTPConnection("127.0.0.1", sink.port, timeout=5)
    try:
        bad.putrequest("POST", "/search")
        bad.putheader("Content-Length", "abc")
        bad.endheaders()
        r = bad.getresponse()
        assert r.status == 400
    finally:
        bad.close()
    assert not sink.take_search()


def test_port_in_use_is_a_user_error(camera: Camera, arm: ArmShape) -> None:
    blocker = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    blocker.bind(("127.0.0.1", 0))
    blocker.listen()
    try:
        port = blocker.getsockname()[1]
        with pytest.raises(UserError, match=rf"^cannot serve on 127.0.0.1:{port}: .*in use"):
            BrowserSink(ComposedView(camera, arm), port=port)
    finally:
        blocker.close()


def test_page_in_headless_chromium_shows_the_arm(
    sink: BrowserSink, tracking_result: FrameResult, tmp_path: Path
) -> None:
    if not (os.path.exists(CHROMIUM) and shutil.which(CHROMIUM)):
        pytest.fail(CHROMIUM_MISSING)
    sink.handle(_frame(), tracking_result)
    shot = tmp_path / "page.png"
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--screenshot={shot}",
        "--window-size=1280,720",
        sink.url,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the browser and its helpers, all ours
        proc.communicate()
        pytest.fail("chromium did not finish the screenshot within 60 s")
    assert shot.exists(), f"chromium wrote no screenshot (exit {proc.returncode}): {err.decode()[-500:]}"
    page = cv2.imread(str(shot), cv2.IMREAD_COLOR)
    assert page.shape == (720, 1280, 3)
    # The composed view is shown at its natural size; the 3D arm lies in its right half.
    arm_mask = np.all(np.abs(page.astype(int) - ARM_BGR) <= 40, axis=-1)
    rows, cols = np.nonzero(arm_mask)
    assert len(rows) > 800, f"only {len(rows)} arm-coloured pixels in the screenshot"
    lay = layout_for(480, 640)
    vx, vy, vw, vh = lay.view_rect
    assert np.median(cols) > vx  # the 3D view is right of the camera image
    assert np.median(rows) < vy + vh + 60  # above the scale bars, allowing for the page header
    green = np.all(np.abs(page.astype(int) - STATUS_BGR["tracking"]) <= 40, axis=-1)
    assert green.sum() > 1000  # the status badge in the view and the page's own status
