"""The feedback display: the paper's SGI view, drawn offscreen with OpenCV.

Layout (pixels; ``P`` = ``DisplayStyle.panel_height``)::

    +--------------------------------+------------------------+
    | camera image (scaled to P),    | 3D perspective view    |
    | predicted outline, measurement | of the arm             |
    | points, projected joints       +------------------------+
    |                                | X/Y/Z scale bars       |
    +--------------------------------+------------------------+
    | status badge, reason                  fps, frame, time  |
    +----------------------------------------------------------+

:func:`compose` returns one BGR image; :func:`layout_for` gives the rectangles, so that tests
and other code can find each part.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.tracking.result import FrameResult
from armtrack.viz.view3d import AXIS_BGR, STD_BGR, ViewPoint, draw_view3d, view_camera

FloatArray = NDArray[np.float64]
ImageU8 = NDArray[np.uint8]
Rect = tuple[int, int, int, int]  # x, y, width, height in pixels

# Colours, BGR.
OUTLINE_BGR = (255, 255, 0)  # cyan
SAMPLE_BGR = (255, 0, 255)  # magenta
ELBOW_BGR = (235, 235, 235)
WRIST_BGR = (0, 140, 255)
HAND_MARK_BGR = (0, 215, 255)
STATUS_BGR = {"tracking": (0, 190, 0), "lost": (0, 0, 220), "init": (0, 220, 255)}
UNKNOWN_STATUS_BGR = (160, 160, 160)
PANEL_BGR = (40, 40, 40)
TEXT_BGR = (230, 230, 230)
BAR_TRACK_BGR = (80, 80, 80)

_SHIFT = 4
_JOINT_MARKS = (("elbow", ELBOW_BGR, 6), ("wrist", WRIST_BGR, 5), ("hand", HAND_MARK_BGR, 7))
_ONE = 1 << _SHIFT
_FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class DisplayStyle:
    """Sizes of the composed view.

    Attributes
    ----------
    panel_height : int
        Height of the camera image and the 3D view, pixels (the camera image is scaled to it).
    view_width : int
        Width of the 3D view and the bars, pixels.
    bars_height : int
        Height of the scale-bar block, pixels.
    status_height : int
        Height of the status strip, pixels.
    bar_range_m : float
        The bars span ``-bar_range_m .. +bar_range_m`` of hand tip minus shoulder, metres.
    sample_radius_px : int
        Radius of a drawn measurement point, pixels.
    viewpoint : ViewPoint
        Where the virtual camera of the 3D view stands.
    """

    panel_height: int = 480
    view_width: int = 560
    bars_height: int = 120
    status_height: int = 36
    bar_range_m: float = 0.8
    sample_radius_px: int = 2
    viewpoint: ViewPoint = ViewPoint()


@dataclass(frozen=True)
class Layout:
    """Where each part of the composed view lies; rectangles are ``(x, y, width, height)``."""

    width: int
    height: int
    scale: float  # camera image pixels to display pixels
    camera_rect: Rect
    view_rect: Rect
    bars_rect: Rect
    bar_rects: tuple[Rect, Rect, Rect]  # the X, Y, Z bar tracks
    status_rect: Rect
    badge_rect: Rect


def layout_for(frame_height: int, frame_width: int, style: DisplayStyle | None = None) -> Layout:
    """The layout for a camera image of ``frame_height`` x ``frame_width`` pixels."""
    st = style or DisplayStyle()
    scale = st.panel_height / float(frame_height)
    cam_w = int(round(frame_width * scale))
    width = cam_w + st.view_width
    height = st.panel_height + st.status_height
    view_h = st.panel_height - st.bars_height
    bars_rect = (cam_w, view_h, st.view_width, st.bars_height)
    title_h = 18
    row_h = (st.bars_height - title_h) // 3
    bar_x = cam_w + 34
    bar_w = st.view_width - 34 - 120
    bar_rects = tuple((bar_x, view_h + title_h + k * row_h + row_h // 2 - 7, bar_w, 14) for k in range(3))
    status_rect = (0, st.panel_height, width, st.status_height)
    badge_rect = (6, st.panel_height + 5, 116, st.status_height - 10)
    return Layout(
        width=width,
        height=height,
        scale=scale,
        camera_rect=(0, 0, cam_w, st.panel_height),
        view_rect=(cam_w, 0, st.view_width, view_h),
        bars_rect=bars_rect,
        bar_rects=bar_rects,  # type: ignore[arg-type]
        status_rect=status_rect,
        badge_rect=badge_rect,
    )


def scale_uv(uv_px: FloatArray, scale: float) -> FloatArray:
    """Camera-image pixels to display pixels (pixel centres kept consistent, as ``Camera.scaled``)."""
    result: FloatArray = (np.asarray(uv_px, dtype=float) + 0.5) * scale - 0.5
    return result


def _fixed(uv_px: FloatArray) -> NDArray[np.int32]:
    return np.round(np.asarray(uv_px) * _ONE).astype(np.int32)


def _paint_points(image: ImageU8, uv_px: FloatArray, radius: int, colour: tuple[int, int, int]) -> None:
    """Paint filled discs at (M, 2) pixel points, all at once (no per-point loop)."""
    pts = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return
    offs = np.arange(-radius, radius + 1)
    dx, dy = np.meshgrid(offs, offs)
    disc = dx * dx + dy * dy <= radius * radius + radius  # a round stencil
    dx, dy = dx[disc], dy[disc]
    cols = np.round(pts[:, 0])[:, None].astype(np.int64) + dx[None, :]
    rows = np.round(pts[:, 1])[:, None].astype(np.int64) + dy[None, :]
    inside = (cols >= 0) & (cols < image.shape[1]) & (rows >= 0) & (rows < image.shape[0])
    image[rows[inside], cols[inside]] = colour


def _draw_camera_panel(
    panel: ImageU8, result: FrameResult, camera: Camera, arm: ArmShape, scale: float, style: DisplayStyle
) -> None:
    polys = [np.asarray(p, dtype=float).reshape(-1, 2) for p in result.outline_uv_px]
    polys = [p[np.all(np.isfinite(p), axis=1)] for p in polys]
    polys = [_fixed(scale_uv(p, scale)) for p in polys if len(p) >= 2]
    if polys:
        cv2.polylines(panel, polys, False, OUTLINE_BGR, 2, cv2.LINE_AA, _SHIFT)
    if len(result.samples_uv_px):
        _paint_points(panel, scale_uv(result.samples_uv_px, scale), style.sample_radius_px, SAMPLE_BGR)
    joints = [result.elbow_world, result.wrist_world, result.hand_world]
    known = [j is not None for j in joints]
    if not any(known):
        return
    pts_world = np.stack([np.asarray(j, dtype=float) for j in joints if j is not None])
    pts_world = np.concatenate([arm.shoulder_world[None], pts_world])
    uv, _ = camera.project(pts_world)
    uv = scale_uv(uv, scale)
    marks = [("shoulder", ELBOW_BGR, 4)] + [m for m, k in zip(_JOINT_MARKS, known, strict=True) if k]
    if np.all(np.isfinite(uv[[0, -1]])) and result.elbow_world is not None:
        skeleton = uv[np.all(np.isfinite(uv), axis=1)]
        cv2.polylines(panel, [_fixed(skeleton)], False, (200, 200, 200), 1, cv2.LINE_AA, _SHIFT)
    for (_, colour, radius), p in zip(marks, uv, strict=True):  # at most four joints
        if np.all(np.isfinite(p)):
            centre = tuple(_fixed(p))
            cv2.circle(panel, centre, radius * _ONE, colour, -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(panel, centre, (radius + 1) * _ONE, (0, 0, 0), 1, cv2.LINE_AA, _SHIFT)


def _draw_bars(
    image: ImageU8, layout: Layout, result: FrameResult, arm: ArmShape, style: DisplayStyle
) -> None:
    x0, y0, w0, h0 = layout.bars_rect
    image[y0 : y0 + h0, x0 : x0 + w0] = PANEL_BGR
    rel = (
        None if result.hand_world is None else np.asarray(result.hand_world, dtype=float) - arm.shoulder_world
    )
    std = result.hand_std_world
    for k, (bx, by, bw, bh) in enumerate(layout.bar_rects):  # three axes
        cv2.putText(image, "XYZ"[k], (x0 + 10, by + bh - 1), _FONT, 0.55, TEXT_BGR, 1, cv2.LINE_AA)
        image[by : by + bh, bx : bx + bw] = BAR_TRACK_BGR
        centre = bx + bw // 2
        text = "   --"
        if rel is not None and np.isfinite(rel[k]):
            frac = float(np.clip(rel[k] / style.bar_range_m, -1.0, 1.0))
            end = int(round(centre + frac * (bw / 2.0)))
            lo, hi = min(centre, end), max(centre, end)
            image[by : by + bh, lo : hi + 1] = AXIS_BGR[k]
            text = f"{rel[k]:+.3f} m"
            if std is not None and np.isfinite(std[k]):
                # 2 reported standard deviations either side of the bar's end, just below it
                half = 2.0 * float(std[k]) / style.bar_range_m * (bw / 2.0)
                left, right = (int(round(np.clip(end + sign * half, bx, bx + bw - 1))) for sign in (-1, 1))
                y = by + bh + 3
                image[y, left : right + 1] = STD_BGR
                image[y - 2 : y + 3, left] = STD_BGR
                image[y - 2 : y + 3, right] = STD_BGR
        image[by - 3 : by + bh + 3, centre : centre + 1] = TEXT_BGR
        cv2.putText(image, text, (bx + bw + 10, by + bh - 1), _FONT, 0.5, TEXT_BGR, 1, cv2.LINE_AA)
    cv2.putText(
        image,
        f"hand - shoulder, +/-{style.bar_range_m:g} m",
        (x0 + 10, y0 + 14),
        _FONT,
        0.4,
        (170, 170, 170),
        1,
        cv2.LINE_AA,
    )


def _draw_status(image: ImageU8, layout: Layout, result: FrameResult, fps: float | None) -> None:
    x0, y0, w0, h0 = layout.status_rect
    image[y0 : y0 + h0, x0 : x0 + w0] = PANEL_BGR
    bx, by, bw, bh = layout.badge_rect
    colour = STATUS_BGR.get(result.status, UNKNOWN_STATUS_BGR)
    image[by : by + bh, bx : bx + bw] = colour
    cv2.putText(image, result.status.upper(), (bx + 8, by + bh - 8), _FONT, 0.6, (0, 0, 0), 2, cv2.LINE_AA)
    right = f"{fps:5.1f} fps" if fps is not None and np.isfinite(fps) else "  -- fps"
    right += f"   frame {result.frame}   t {result.time_s:7.2f} s"
    (tw, _), _ = cv2.getTextSize(right, _FONT, 0.55, 1)
    reason_room = max(w0 - tw - bw - 40, 0)
    reason = result.reason
    max_chars = reason_room // 9
    if len(reason) > max_chars:
        reason = reason[: max(max_chars - 3, 0)] + "..."
    cv2.putText(image, reason, (bx + bw + 12, by + bh - 8), _FONT, 0.5, TEXT_BGR, 1, cv2.LINE_AA)
    cv2.putText(image, right, (w0 - tw - 10, by + bh - 8), _FONT, 0.55, TEXT_BGR, 1, cv2.LINE_AA)


def compose(
    frame_bgr: ImageU8 | None,
    result: FrameResult,
    camera: Camera,
    arm: ArmShape,
    *,
    fps: float | None = None,
    style: DisplayStyle | None = None,
) -> ImageU8:
    """Draw the feedback display for one frame.

    Parameters
    ----------
    frame_bgr : (H, W, 3) or (H, W) uint8 array, or None
        The camera image (None: a blank image of the camera's size).
    result : FrameResult
        The tracker's output for the frame; None positions (init, lost) are drawn as unknown.
    camera : Camera
        The calibrated camera, to project the joints onto the image.
    arm : ArmShape
        The arm's shape (shoulder position, segment diameters).
    fps : float, optional
        Processing rate to show, frames per second.
    style : DisplayStyle, optional

    Returns
    -------
    (H', W', 3) uint8 array
        The BGR view; its size is that of :func:`layout_for`.
    """
    st = style or DisplayStyle()
    if frame_bgr is None:
        frame_bgr = np.zeros((camera.height, camera.width, 3), np.uint8)
    frame = np.asarray(frame_bgr)
    if frame.ndim == 2:
        frame = np.asarray(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    if frame.dtype != np.uint8:
        raise ValueError(f"frame_bgr must be uint8, got {frame.dtype}")
    lay = layout_for(frame.shape[0], frame.shape[1], st)
    out = np.empty((lay.height, lay.width, 3), np.uint8)
    cx, cy, cw, ch = lay.camera_rect
    panel = out[cy : cy + ch, cx : cx + cw]
    if (cw, ch) == (frame.shape[1], frame.shape[0]):
        panel[:] = frame
    else:
        interp = cv2.INTER_AREA if lay.scale < 1.0 else cv2.INTER_LINEAR
        panel[:] = cv2.resize(frame, (cw, ch), interpolation=interp)
    # The tracker's pixels refer to the camera's image size; a differently sized frame is scaled.
    overlay_scale = lay.scale * frame.shape[1] / float(camera.width)
    _draw_camera_panel(panel, result, camera, arm, overlay_scale, st)
    vx, vy, vw, vh = lay.view_rect
    view_img = np.ascontiguousarray(out[vy : vy + vh, vx : vx + vw])
    draw_view3d(view_img, view_camera(arm, vw, vh, st.viewpoint), arm, result, camera)
    out[vy : vy + vh, vx : vx + vw] = view_img
    _draw_bars(out, lay, result, arm, st)
    _draw_status(out, lay, result, fps)
    cv2.line(out, (cx + cw, 0), (cx + cw, ch), (90, 90, 90), 1)
    return out


class ComposedView:
    """The feedback display of the latest frame, drawn at most once per frame.

    Parameters
    ----------
    camera : Camera
    arm : ArmShape
    style : DisplayStyle, optional
    rate_window : int
        The frame rate shown is averaged over this many most recent frames.

    Notes
    -----
    The cache is keyed by the identity of the (frame, result) pair, which the cache itself keeps
    alive, so a new pair can never be mistaken for the cached one.
    """

    def __init__(
        self, camera: Camera, arm: ArmShape, *, style: DisplayStyle | None = None, rate_window: int = 30
    ) -> None:
        self.camera = camera
        self.arm = arm
        self.style = style or DisplayStyle()
        self.fps: float | None = None
        self.renders = 0
        self._key: tuple[object, object] | None = None
        self._view: ImageU8 | None = None
        self._times: deque[float] = deque(maxlen=max(int(rate_window), 2))

    def get(self, frame_bgr: ImageU8 | None, result: FrameResult) -> ImageU8:
        """The composed view of this frame (drawn on the first call for it)."""
        if (
            self._key is not None
            and self._key[0] is frame_bgr
            and self._key[1] is result
            and self._view is not None
        ):
            return self._view
        now = time.monotonic()
        self._times.append(now)
        span = self._times[-1] - self._times[0]
        if len(self._times) >= 2 and span > 0:
            # Frames over time across a window: no warm-up bias, unlike an average of 1/dt.
            self.fps = (len(self._times) - 1) / span
        self._view = compose(frame_bgr, result, self.camera, self.arm, fps=self.fps, style=self.style)
        self._key = (frame_bgr, result)
        self.renders += 1
        return self._view
