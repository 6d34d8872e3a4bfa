"""UDP JSON lines and OSC, received by a listener on loopback."""

from __future__ import annotations

import dataclasses
import json
import socket
from collections.abc import Iterator

import numpy as np
import pytest
from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_message import OscMessage

from armtrack.errors import UserError
from armtrack.live.stream import OscSink, UdpJsonSink, json_line, osc_messages
from armtrack.tracking.result import FrameResult


@pytest.fixture
def listener() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    yield sock
    sock.close()


def _drain(sock: socket.socket, n: int) -> list[bytes]:
    return [sock.recv(65536) for _ in range(n)]


def test_udp_json_line_matches_result(listener: socket.socket, tracking_result: FrameResult) -> None:
    sink = UdpJsonSink("127.0.0.1", listener.getsockname()[1])
    sink.handle(None, tracking_result)
    sink.close()
    (data,) = _drain(listener, 1)
    assert data.endswith(b"\n") and data.count(b"\n") == 1
    msg = json.loads(data)
    assert msg["type"] == "armtrack.frame"
    assert (msg["frame"], msg["time_s"], msg["status"], msg["reason"]) == (7, 0.2333, "tracking", "")
    np.testing.assert_array_equal(msg["hand"], tracking_result.hand_world)
    np.testing.assert_array_equal(msg["elbow"], tracking_result.elbow_world)
    np.testing.assert_array_equal(msg["wrist"], tracking_result.wrist_world)
    assert msg["angles"] == [0.1, -1.2, 0.05, 0.25, 1.3]
    assert msg["velocities"] == [0.01, -0.02, 0.3, 0.4]
    assert msg["hand_std"] == [0.01, 0.015, 0.012]
    assert msg["nis"] == 1.1
    assert sink.sent == 1 and sink.errors == 0


def test_udp_json_unknowns_are_null(
    listener: socket.socket, lost_result: FrameResult, tracking_result: FrameResult
) -> None:
    sink = UdpJsonSink("127.0.0.1", listener.getsockname()[1])
    sink.handle(None, lost_result)
    nan_std = dataclasses.replace(tracking_result, hand_std_world=np.array([0.01, np.nan, np.inf]))
    sink.handle(None, nan_std)
    sink.close()
    lost, partial = (json.loads(d) for d in _drain(listener, 2))
    assert lost["status"] == "lost" and lost["reason"] == "outline left the foreground"
    assert [lost[k] for k in ("hand", "elbow", "wrist", "angles", "velocities", "hand_std", "nis")] == [
        None
    ] * 7
    assert partial["hand_std"] == [0.01, None, None]
    assert b"NaN" not in json_line(nan_std) and b"Infinity" not in json_line(nan_std)


def test_udp_without_receiver_does_not_fail(tracking_result: FrameResult) -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens on this port now
    sink = UdpJsonSink("127.0.0.1", port)
    for _ in range(3):
        sink.handle(None, tracking_result)
    sink.close()
    assert sink.sent + sink.errors == 3


def _decode(packets: list[bytes]) -> list[tuple[str, list[object]]]:
    out = []
    for p in packets:
        if OscBundle.dgram_is_bundle(p):
            for content in OscBundle(p):
                out.append((content.address, list(content.params)))
        else:
            m = OscMessage(p)
            out.append((m.address, list(m.params)))
    return out


def _check_tracking_messages(msgs: list[tuple[str, list[object]]], res: FrameResult) -> None:
    assert [a for a, _ in msgs] == [
        "/armtrack/frame",
        "/armtrack/status",
        "/armtrack/hand",
        "/armtrack/elbow",
        "/armtrack/wrist",
        "/armtrack/angles",
        "/armtrack/velocities",
        "/armtrack/hand_std",
    ]
    values = dict(msgs)
    assert values["/armtrack/frame"][0] == 7
    assert values["/armtrack/frame"][1] == pytest.approx(0.2333, rel=1e-6)  # float32
    assert values["/armtrack/status"] == ["tracking", ""]
    np.testing.assert_allclose(values["/armtrack/hand"], res.hand_world, rtol=1e-6)
    np.testing.assert_allclose(values["/armtrack/elbow"], res.elbow_world, rtol=1e-6)
    np.testing.assert_allclose(values["/armtrack/wrist"], res.wrist_world, rtol=1e-6)
    np.testing.assert_allclose(values["/armtrack/angles"], res.angles, rtol=1e-6)
    np.testing.assert_allclose(values["/armtrack/velocities"], res.velocities, rtol=1e-6)
    np.testing.assert_allclose(values["/armtrack/hand_std"], res.hand_std_world, rtol=1e-6)


def test_osc_messages_received(listener: socket.socket, tracking_result: FrameResult) -> None:
    sink = OscSink("127.0.0.1", listener.getsockname()[1])
    sink.handle(None, tracking_result)
    sink.close()
    packets = _drain(listener, 8)
    assert not any(OscBundle.dgram_is_bundle(p) for p in packets)
    _check_tracking_messages(_decode(packets), tracking_result)
    assert sink.sent == 8


def test_osc_bundle_received(listener: socket.socket, tracking_result: FrameResult) -> None:
    sink = OscSink("127.0.0.1", listener.getsockname()[1], bundle=True)
    sink.handle(None, tracking_result)
    sink.close()
    (packet,) = _drain(listener, 1)
    assert OscBundle.dgram_is_bundle(packet)
    _check_tracking_messages(_decode([packet]), tracking_result)


def test_osc_lost_sends_only_frame_and_status(listener: socket.socket, lost_result: FrameResult) -> None:
    assert osc_messages(lost_result) == [
        ("/armtrack/frame", [8, 0.2667]),
        ("/armtrack/status", ["lost", "outline left the foreground"]),
    ]
    sink = OscSink("127.0.0.1", listener.getsockname()[1])
    sink.handle(None, lost_result)
    sink.close()
    msgs = _decode(_drain(listener, 2))
    assert msgs[1] == ("/armtrack/status", ["lost", "outline left the foreground"])
    listener.settimeout(0.2)
    with pytest.raises(TimeoutError):
        listener.recv(65536)


def test_bad_addresses() -> None:
    with pytest.raises(UserError, match="port must be 1..65535, got 0"):
        UdpJsonSink("127.0.0.1", 0)
    with pytest.raises(UserError, match="cannot resolve host 'no.such.host.invalid'"):
        OscSink("no.such.host.invalid", 9000)
