"""A live page on localhost: the feedback display as MJPEG and the numbers as JSON.

Routes (HTTP, standard library server in a daemon thread):

==================  =====================================================================
``/``               the page (``viz/static/index.html``)
``/stream.mjpg``    the composed view as MJPEG (``multipart/x-mixed-replace``), one part per frame
``/frame.jpg``      the latest composed view as one JPEG (503 before the first frame)
``/state.json``     the latest frame's state: the UDP JSON object plus ``"fps"``
``/events``         the same objects as server-sent events, one per frame
``POST /search``    drop the estimate and search the next frame for the arm (the page's
                    button; 204; a GET gives 405, a request from another site's page 403)
==================  =====================================================================

Bound to 127.0.0.1 unless told otherwise: the page shows the camera image.
"""

from __future__ import annotations

import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.live.stream import JSON_TYPE, frame_json
from armtrack.tracking.result import FrameResult
from armtrack.viz.display import ComposedView

ImageU8 = NDArray[np.uint8]

#: Streaming handlers re-check for shutdown this often, seconds.
_POLL_S = 0.25
#: Server-sent-event keep-alive comment period, seconds.
_KEEPALIVE_S = 10.0
#: The longest request body read (and ignored); a longer one closes the connection.
_MAX_BODY = 1 << 16


def page_html() -> bytes:
    """The live page, from the package data."""
    return resources.files("armtrack.viz").joinpath("static/index.html").read_bytes()


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 - the base's name
        pass  # the tracker's console is for the tracker

    def _send(self, status: int, ctype: str, body: bytes, *, allow: str | None = None) -> None:
        self.send_response(status)
        if allow is not None:
            self.send_header("Allow", allow)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        sink = self.server.sink
        path = self.path.split("?", 1)[0]
        try:
            if path in ("/", "/index.html"):
                self._send(HTTPStatus.OK, "text/html; charset=utf-8", page_html())
            elif path == "/state.json":
                self._send(HTTPStatus.OK, "application/json", json.dumps(sink.state()).encode())
            elif path == "/frame.jpg":
                seq, jpeg = sink.jpeg()
                if jpeg is None:
                    self._send(HTTPStatus.SERVICE_UNAVAILABLE, "text/plain", b"no frame yet\n")
                else:
                    self._send(HTTPStatus.OK, "image/jpeg", jpeg)
            elif path == "/stream.mjpg":
                self._stream_mjpeg(sink)
            elif path == "/events":
                self._stream_events(sink)
            elif path == "/search":
                self._send(HTTPStatus.METHOD_NOT_ALLOWED, "text/plain", b"POST to /search\n", allow="POST")
            else:
                self._send(HTTPStatus.NOT_FOUND, "text/plain", b"not found\n")
        except (BrokenPipeError, ConnectionResetError):
            pass  # the browser went away

    def do_POST(self) -> None:  # noqa: N802 - http.server's name
        path = self.path.split("?", 1)[0]
        try:
            try:
                length = int(self.headers.get("Content-Length") or 0)
            except ValueError:
                length = -1
            if length < 0 or length > _MAX_BODY or "Transfer-Encoding" in self.headers:
                # a body we do not read would be taken for the next request: close after answering
                self.close_connection = True
            elif length:
                self.rfile.read(length)  # read and ignored, so that the connection stays usable
            origin = self.headers.get("Origin")
            if length < 0:
                self._send(HTTPStatus.BAD_REQUEST, "text/plain", b"bad Content-Length\n")
            elif origin is not None and origin.split("://", 1)[-1] != self.headers.get("Host"):
                # another site's page in the user's browser may not drive the tracker
                self._send(HTTPStatus.FORBIDDEN, "text/plain", b"cross-origin request\n")
            elif path == "/search":
                self.server.sink.ask_search()
                self.send_response(HTTPStatus.NO_CONTENT)
                self.send_header("Content-Length", "0")
                self.end_headers()
            else:
                self._send(HTTPStatus.NOT_FOUND, "text/plain", b"not found\n")
        except (BrokenPipeError, ConnectionResetError):
            pass

    def _stream_mjpeg(self, sink: BrowserSink) -> None:
        self.close_connection = True
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")
        self.end_headers()
        last = -1
        while True:
            seq = sink.wait_newer(last, _POLL_S)
            if seq is None:
                return
            if seq == last:
                continue
            seq, jpeg = sink.jpeg()
            if jpeg is None:
                continue
            last = seq
            head = f"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n".encode()
            self.wfile.write(head + jpeg + b"\r\n")
            self.wfile.flush()

    def _stream_events(self, sink: BrowserSink) -> None:
        self.close_connection = True
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")
        self.end_headers()
        last = -1
        idle = 0.0
        while True:
            seq = sink.wait_newer(last, _POLL_S)
            if seq is None:
                return
            if seq == last:
                idle += _POLL_S
                if idle >= _KEEPALIVE_S:
                    self.wfile.write(b": keep-alive\n\n")
                    self.wfile.flush()
                    idle = 0.0
                continue
            idle = 0.0
            last = seq
            self.wfile.write(b"data: " + json.dumps(sink.state()).encode() + b"\n\n")
            self.wfile.flush()


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address: tuple[str, int], sink: BrowserSink) -> None:
        self.sink = sink
        super().__init__(address, _Handler)


class BrowserSink:
    """Serve the feedback display and the state to a browser (see the module docstring).

    Parameters
    ----------
    view : ComposedView
        The shared display cache.
    host : str
        Interface to bind; 127.0.0.1 (this machine only) by default.
    port : int
        TCP port; 0 picks a free one (see :attr:`port`).
    jpeg_quality : int
        JPEG quality of the streamed view, 0..100.

    Raises
    ------
    UserError
        If the address cannot be bound (in use, no such interface).
    """

    def __init__(
        self, view: ComposedView, host: str = "127.0.0.1", port: int = 8000, *, jpeg_quality: int = 80
    ):
        if not 0 <= port < 65536:
            raise UserError(f"--serve port must be 0..65535, got {port}")
        self.view = view
        self.jpeg_quality = int(jpeg_quality)
        self._cond = threading.Condition()
        self._seq = 0
        self._image: ImageU8 | None = None
        self._jpeg: bytes | None = None
        self._jpeg_seq = -1
        self._state: dict[str, object] = {"type": "armtrack.waiting"}
        self._closing = False
        # the page's request to search, taken by the tracker loop (its own lock: the view's
        # lock is held while a frame is encoded)
        self._search_lock = threading.Lock()
        self._wants_search = False
        try:
            self._server = _Server((host, port), self)
        except OSError as exc:
            raise UserError(f"cannot serve on {host}:{port}: {exc.strerror or exc}") from exc
        self.host = host
        self.port = int(self._server.server_address[1])
        self._thread = threading.Thread(
            target=self._server.serve_forever,
            kwargs={"poll_interval": 0.2},
            name="armtrack-http",
            daemon=True,
        )
        self._thread.start()

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    # ------------------------------------------------------------------ tracker side
    def handle(self, frame_bgr: ImageU8 | None, result: FrameResult) -> None:
        image = self.view.get(frame_bgr, result)
        state = frame_json(result)
        state["fps"] = self.view.fps
        with self._cond:
            self._seq += 1
            self._image = image
            self._state = state
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=2.0)

    def take_search(self) -> bool:
        """True if the page has asked, since the last call, for the arm to be searched for afresh
        (``POST /search``); the request is cleared in the same step."""
        with self._search_lock:
            asked, self._wants_search = self._wants_search, False
            return asked

    # ------------------------------------------------------------------ server side
    def ask_search(self) -> None:
        """The page's button: ask the tracker loop to search for the arm afresh."""
        with self._search_lock:
            self._wants_search = True

    def state(self) -> dict[str, object]:
        with self._cond:
            return dict(self._state)

    def wait_newer(self, seq: int, timeout: float) -> int | None:
        """Wait up to ``timeout`` s for a frame newer than ``seq``; the current number, None when closing."""
        with self._cond:
            self._cond.wait_for(lambda: self._closing or self._seq > seq, timeout=timeout)
            return None if self._closing else self._seq

    def jpeg(self) -> tuple[int, bytes | None]:
        """The latest view as JPEG, encoded once per frame however many clients watch."""
        with self._cond:
            if self._image is None:
                return self._seq, None
            if self._jpeg_seq != self._seq:
                ok, buf = cv2.imencode(".jpg", self._image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
                if not ok:
                    return self._seq, None
                self._jpeg = buf.tobytes()
                self._jpeg_seq = self._seq
            return self._seq, self._jpeg


__all__ = ["BrowserSink", "JSON_TYPE", "page_html"]
