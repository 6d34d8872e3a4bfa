"""Command-line options for live outputs, shared by the commands that track.

``add_live_arguments(parser)`` adds ``--show``, ``--save-video``, ``--serve``, ``--stream`` and
``--osc``; ``build_sinks(args, camera, arm)`` turns the parsed options into a :class:`SinkGroup`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from armtrack.errors import UserError
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.live.outputs import OutputSink, SinkGroup, VideoSink, WindowSink
from armtrack.live.stream import OscSink, UdpJsonSink
from armtrack.viz.display import ComposedView

LOOPBACK = "127.0.0.1"
DEFAULT_SERVE_PORT = 8000
DEFAULT_VIDEO_FPS = 30.0


def parse_host_port(
    text: str, *, option: str, default_host: str = LOOPBACK, need_port: bool = True
) -> tuple[str, int]:
    """Parse ``[HOST:]PORT`` (IPv6 hosts in brackets: ``[::1]:9000``).

    Raises
    ------
    UserError
        With the option name and the expected form.
    """
    form = f"{option} expects [HOST:]PORT (e.g. 127.0.0.1:9000 or 9000), got {text!r}"
    raw = text.strip()
    host = default_host
    port_text = raw
    if raw.startswith("["):
        end = raw.find("]")
        if end < 0 or not raw[end + 1 :].startswith(":"):
            raise UserError(form)
        host, port_text = raw[1:end], raw[end + 2 :]
    elif ":" in raw:
        host, port_text = raw.rsplit(":", 1)
        if ":" in host:
            raise UserError(f"{option}: write an IPv6 host in brackets, e.g. [::1]:9000, got {text!r}")
        host = host or default_host
    if not port_text.isdigit():
        raise UserError(form)
    port = int(port_text)
    low = 1 if need_port else 0
    if not low <= port <= 65535:
        raise UserError(f"{option}: port must be {low}..65535, got {port}")
    if not host:
        raise UserError(form)
    return host, port


def parse_udp_url(text: str, *, option: str = "--stream") -> tuple[str, int]:
    """Parse ``udp://HOST:PORT`` (the scheme may be left out; HOST defaults to 127.0.0.1)."""
    raw = text.strip()
    if "://" in raw:
        scheme, rest = raw.split("://", 1)
        if scheme.lower() != "udp":
            raise UserError(f"{option} supports udp://HOST:PORT only, got {text!r}")
        raw = rest.rstrip("/")
    return parse_host_port(raw, option=option)


def add_live_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the live-output options to ``parser`` (a group titled "live output")."""
    group = parser.add_argument_group("live output")
    group.add_argument(
        "--show",
        action="store_true",
        help="show the feedback display in a window (needs a GUI build of OpenCV); q or Esc stops",
    )
    group.add_argument(
        "--save-video",
        metavar="FILE",
        type=Path,
        default=None,
        help="write the feedback display to a video (.mp4, .avi, .mov, .mkv) at the source's frame rate",
    )
    group.add_argument(
        "--serve",
        metavar="[HOST:]PORT",
        default=None,
        help=f"serve a live page at http://HOST:PORT/ (HOST defaults to {LOOPBACK}, this machine only; "
        f"e.g. {DEFAULT_SERVE_PORT})",
    )
    group.add_argument(
        "--stream",
        metavar="udp://HOST:PORT",
        default=None,
        help=f"send one JSON line per frame over UDP (HOST defaults to {LOOPBACK}); metres, radians, seconds",
    )
    group.add_argument(
        "--osc",
        metavar="HOST:PORT",
        default=None,
        help=f"send OSC messages /armtrack/... per frame over UDP (HOST defaults to {LOOPBACK}); "
        "metres, radians",
    )
    group.add_argument(
        "--osc-bundle",
        action="store_true",
        help="with --osc: send each frame's messages as one OSC bundle",
    )


def build_sinks(
    args: argparse.Namespace, camera: Camera, arm: ArmShape, *, fps: float | None = None
) -> SinkGroup:
    """The outputs asked for by ``args`` (from :func:`add_live_arguments`).

    Parameters
    ----------
    args : argparse.Namespace
    camera : Camera
        The tracking camera (projects the joints onto the image; its fps is the video's default).
    arm : ArmShape
    fps : float, optional
        Frame rate for ``--save-video``, frames per second (default: the camera's, else 30).

    Raises
    ------
    UserError
        For a malformed address, a port in use, a headless OpenCV with ``--show``, an
        unwritable video path. Sinks opened before the failure are closed.
    """
    # Parse every address before opening anything, so a typo costs nothing.
    serve = (
        None if args.serve is None else parse_host_port(str(args.serve), option="--serve", need_port=False)
    )
    stream = None if args.stream is None else parse_udp_url(str(args.stream))
    osc = None if args.osc is None else parse_host_port(str(args.osc), option="--osc")
    if osc is None and getattr(args, "osc_bundle", False):
        raise UserError("--osc-bundle shapes what --osc sends: give --osc HOST:PORT as well")
    view = ComposedView(camera, arm)
    sinks: list[OutputSink] = []
    try:
        if args.show:
            sinks.append(WindowSink(view))
        if args.save_video is not None:
            rate = fps or camera.fps or DEFAULT_VIDEO_FPS
            sinks.append(VideoSink(args.save_video, rate, view))
        if serve is not None:
            from armtrack.viz.server import BrowserSink  # the HTTP server only when asked for

            browser = BrowserSink(view, serve[0], serve[1])
            print(f"armtrack: live page at {browser.url}", file=sys.stderr, flush=True)
            sinks.append(browser)
        if stream is not None:
            sinks.append(UdpJsonSink(*stream))
        if osc is not None:
            sinks.append(OscSink(*osc, bundle=bool(getattr(args, "osc_bundle", False))))
    except BaseException:
        SinkGroup(sinks).close()
        raise
    return SinkGroup(sinks, view)
