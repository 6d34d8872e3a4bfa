"""The per-frame arm state for other programs: JSON lines over UDP, and OSC.

Both go to the loopback interface (127.0.0.1) unless another host is given. Units: metres,
radians, rad/s, seconds; world frame as in FORMATS.md (origin at the shoulder, x toward the
camera, y to the person's left, z up).

UDP JSON (``--stream udp://HOST:PORT``): one datagram per frame holding one JSON object and a
newline. Unknown values are ``null`` (never NaN)::

    {"type": "armtrack.frame", "frame": 120, "time_s": 4.0, "status": "tracking", "reason": "",
     "elbow": [x, y, z], "wrist": [x, y, z], "hand": [x, y, z],
     "angles": [upper_az, upper_el, fore_az, fore_el, elbow_flex],
     "velocities": [v1, v2, v3, v4], "hand_std": [sx, sy, sz], "nis": 1.1}

OSC (``--osc HOST:PORT``): per frame, these messages in this order (each separately, or all in
one bundle with ``bundle=True``); ``f`` = float32, ``i`` = int32, ``s`` = string:

| address                | arguments   | meaning                                                   |
|------------------------|-------------|-----------------------------------------------------------|
| `/armtrack/frame`      | `i f`       | frame index, seconds since the first frame                |
| `/armtrack/status`     | `s s`       | `init`, `tracking` or `lost`; the reason (`""` if none)   |
| `/armtrack/hand`       | `f f f`     | hand tip x y z (m)                                        |
| `/armtrack/elbow`      | `f f f`     | elbow centre x y z (m)                                    |
| `/armtrack/wrist`      | `f f f`     | wrist centre x y z (m)                                    |
| `/armtrack/angles`     | `f f f f f` | upper-arm az., el.; forearm az., el.; elbow flexion (rad) |
| `/armtrack/velocities` | `f f f f`   | angular velocities of the two segment directions (rad/s)  |
| `/armtrack/hand_std`   | `f f f`     | reported standard deviation of the hand tip, x y z (m)    |

`/armtrack/frame` and `/armtrack/status` come every frame; the others only when the value
is known (not during ``init`` or while ``lost``), so a receiver keeps the last known position.
"""

from __future__ import annotations

import json
import math
import socket

import numpy as np
from numpy.typing import NDArray
from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message import OscMessage
from pythonosc.osc_message_builder import OscMessageBuilder
from pythonosc.udp_client import UDPClient

from armtrack.errors import UserError
from armtrack.tracking.result import FrameResult

ImageU8 = NDArray[np.uint8]

#: Marks the JSON objects sent over UDP.
JSON_TYPE = "armtrack.frame"

OscArg = int | float | str


def _clean(value: object) -> object:
    """NaN and infinities to None, recursively, so the JSON is strict."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list):
        return [_clean(v) for v in value]
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    return value


def frame_json(result: FrameResult) -> dict[str, object]:
    """The JSON object sent for ``result`` (``to_json_dict`` plus ``"type"``, NaN as None)."""
    data: dict[str, object] = {"type": JSON_TYPE}
    data.update(result.to_json_dict())
    cleaned = _clean(data)
    assert isinstance(cleaned, dict)  # _clean keeps the container type
    return cleaned


def json_line(result: FrameResult) -> bytes:
    """One UTF-8 JSON line (with the trailing newline) for ``result``."""
    return (json.dumps(frame_json(result), allow_nan=False, separators=(",", ":")) + "\n").encode()


def osc_messages(result: FrameResult) -> list[tuple[str, list[OscArg]]]:
    """The OSC messages for ``result`` as ``(address, arguments)``, in sending order."""
    messages: list[tuple[str, list[OscArg]]] = [
        ("/armtrack/frame", [int(result.frame), float(result.time_s)]),
        ("/armtrack/status", [str(result.status), str(result.reason)]),
    ]
    fields = (
        ("/armtrack/hand", result.hand_world),
        ("/armtrack/elbow", result.elbow_world),
        ("/armtrack/wrist", result.wrist_world),
        ("/armtrack/angles", result.angles),
        ("/armtrack/velocities", result.velocities),
        ("/armtrack/hand_std", result.hand_std_world),
    )
    for address, value in fields:
        if value is None:
            continue
        vals = np.asarray(value, dtype=float).ravel()
        if np.all(np.isfinite(vals)):
            messages.append((address, [float(v) for v in vals]))
    return messages


def _udp_target(host: str, port: int) -> tuple[int, tuple[object, ...]]:
    if not 0 < port < 65536:
        raise UserError(f"UDP port must be 1..65535, got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise UserError(f"cannot resolve host {host!r}: {exc.strerror}") from exc
    family, _, _, _, address = infos[0]
    return family, address


class UdpJsonSink:
    """Send one JSON line per frame in a UDP datagram (see the module docstring).

    A missing receiver is not an error: datagrams are sent unconnected and simply lost;
    send failures are counted in :attr:`errors` rather than ending the run.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 9000) -> None:
        family, self.address = _udp_target(host, port)
        self.host, self.port = host, port
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sent = 0
        self.errors = 0
        self.last_error: str | None = None

    def handle(self, frame_bgr: ImageU8 | None, result: FrameResult) -> None:
        try:
            self._sock.sendto(json_line(result), self.address)
            self.sent += 1
        except OSError as exc:
            self.errors += 1
            self.last_error = str(exc)

    def close(self) -> None:
        self._sock.close()


class OscSink:
    """Send the frame's state as OSC messages over UDP (layout in the module docstring).

    Parameters
    ----------
    host, port : str, int
        Receiver address (loopback by default).
    bundle : bool
        Send all messages of a frame in one OSC bundle (timetag "immediately") instead of
        separately; Max's ``udpreceive`` and TouchDesigner unpack bundles, Pure Data's
        ``oscparse`` wants separate messages.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 9001, *, bundle: bool = False) -> None:
        _udp_target(host, port)
        self.host, self.port = host, port
        self.bundle = bundle
        self._client = UDPClient(host, port)
        self.sent = 0
        self.errors = 0
        self.last_error: str | None = None

    def _packets(self, result: FrameResult) -> list[OscMessage | OscBundle]:
        built = []
        for address, args in osc_messages(result):
            builder = OscMessageBuilder(address=address)
            for arg in args:
                builder.add_arg(arg)
            built.append(builder.build())
        if not self.bundle:
            return list(built)
        bundle = OscBundleBuilder(IMMEDIATELY)
        for m in built:
            bundle.add_content(m)  # type: ignore[arg-type]
        return [bundle.build()]

    def handle(self, frame_bgr: ImageU8 | None, result: FrameResult) -> None:
        for packet in self._packets(result):
            try:
                self._client.send(packet)
                self.sent += 1
            except OSError as exc:
                self.errors += 1
                self.last_error = str(exc)

    def close(self) -> None:
        close = getattr(self._client, "close", None)  # python-osc < 1.9 has no close()
        if close is not None:
            close()
