"""The feedback display, drawn offscreen and checked pixel by pixel."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.tracking.result import FrameResult
from armtrack.viz import display as display_mod
from armtrack.viz.display import (
    HAND_MARK_BGR,
    OUTLINE_BGR,
    SAMPLE_BGR,
    STATUS_BGR,
    ComposedView,
    DisplayStyle,
    compose,
    layout_for,
)
from armtrack.viz.view3d import ARM_BGR, AXIS_BGR, HAND_BGR, STD_BGR, view_camera


def _close(pixels: np.ndarray, colour: tuple[int, int, int], tol: int = 30) -> np.ndarray:
    """Boolean mask of pixels within ``tol`` of ``colour`` in every channel."""
    return np.all(np.abs(pixels.astype(int) - np.array(colour)) <= tol, axis=-1)


def _black() -> np.ndarray:
    return np.zeros((480, 640, 3), np.uint8)


def test_layout_size_matches_composed_view(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    out = compose(_black(), tracking_result, camera, arm, fps=30.0)
    lay = layout_for(480, 640)
    assert out.shape == (lay.height, lay.width, 3) == (516, 1200, 3)
    assert out.dtype == np.uint8


def test_outline_drawn_along_polyline(camera: Camera, arm: ArmShape, tracking_result: FrameResult) -> None:
    out = compose(_black(), tracking_result, camera, arm)
    on_line = out[100, 60:590]
    assert _close(on_line, OUTLINE_BGR, tol=10).mean() == 1.0
    # two pixel thick line: nothing cyan 4 rows away
    assert not _close(out[104, 60:590], OUTLINE_BGR, tol=60).any()
    assert not _close(out[96, 60:590], OUTLINE_BGR, tol=60).any()


def test_samples_and_hand_marker_at_their_pixels(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    out = compose(_black(), tracking_result, camera, arm)
    for u, v in tracking_result.samples_uv_px:
        assert tuple(out[int(v), int(u)]) == SAMPLE_BGR
    assert tuple(out[60, 200]) == (0, 0, 0)  # between samples
    uv, _ = camera.project(tracking_result.hand_world[None])
    col, row = np.round(uv[0]).astype(int)
    assert (col, row) == (300, 446)
    patch = out[row - 2 : row + 3, col - 2 : col + 3]
    assert _close(patch, HAND_MARK_BGR, tol=5).all()


def test_scaled_frame_keeps_overlay_registered(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    big_camera = camera.scaled(2.0)
    big = dataclasses.replace(
        tracking_result,
        outline_uv_px=[],
        samples_uv_px=tracking_result.samples_uv_px * 2 + 0.5,
    )
    out = compose(np.zeros((960, 1280, 3), np.uint8), big, big_camera, arm)
    assert out.shape == (516, 1200, 3)  # the camera image is scaled to the 480-pixel panel
    uv, _ = big_camera.project(tracking_result.hand_world[None])
    col, row = np.round((uv[0] + 0.5) * 0.5 - 0.5).astype(int)
    assert (col, row) == (300, 446)
    assert _close(out[row, col], HAND_MARK_BGR, tol=5)
    for u, v in tracking_result.samples_uv_px:
        assert tuple(out[int(round(v)), int(round(u))]) == SAMPLE_BGR


def _fill(out: np.ndarray, rect: tuple[int, int, int, int], colour: tuple[int, int, int]) -> tuple[int, int]:
    """Left and right end of the fill in the middle row of a bar."""
    x, y, w, h = rect
    row = out[y + h // 2, x : x + w]
    cols = np.flatnonzero(_close(row, colour, tol=2))
    return (int(cols.min()), int(cols.max())) if len(cols) else (-1, -1)


@pytest.mark.parametrize("hand_x", [0.4, -0.2, 0.8, 1.5])
def test_x_bar_fill_follows_hand_x(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult, hand_x: float
) -> None:
    hand = np.array([hand_x, -0.3, 0.1])
    res = dataclasses.replace(tracking_result, hand_world=hand)
    out = compose(_black(), res, camera, arm)
    lay = layout_for(480, 640)
    bx, _, bw, _ = lay.bar_rects[0]
    centre = bw // 2
    lo, hi = _fill(out, lay.bar_rects[0], AXIS_BGR[0])
    expected = np.clip(hand_x / 0.8, -1, 1) * bw / 2
    if hand_x > 0:
        assert lo == centre + 1  # the centre tick is drawn over the fill's first column
        assert hi == pytest.approx(centre + expected, abs=1.0)
    else:
        assert hi == centre - 1
        assert lo == pytest.approx(centre + expected, abs=1.0)
    # The Y bar fills to the left (hand y = -0.3 m), 0.3 / 0.8 of a half bar.
    lo_y, hi_y = _fill(out, lay.bar_rects[1], AXIS_BGR[1])
    assert (hi_y, lo_y) == (centre - 1, pytest.approx(centre - 0.375 * bw / 2, abs=1.0))


@pytest.mark.parametrize("status", ["tracking", "lost", "init"])
def test_status_badge_colour(camera: Camera, arm: ArmShape, status: str) -> None:
    res = FrameResult(frame=3, time_s=0.1, status=status, reason="learning background")
    out = compose(_black(), res, camera, arm, fps=12.5)
    bx, by, bw, bh = layout_for(480, 640).badge_rect
    corner = out[by + 1 : by + 4, bx + bw - 6 : bx + bw - 1]
    assert (corner == STATUS_BGR[status]).all()
    others = [c for s, c in STATUS_BGR.items() if s != status]
    badge = out[by : by + bh, bx : bx + bw]
    assert not any(_close(badge, c, tol=10).any() for c in others)


def test_unknown_positions_draw_no_arm(camera: Camera, arm: ArmShape) -> None:
    res = FrameResult(frame=0, time_s=0.0, status="init", reason="learning the background")
    out = compose(None, res, camera, arm)
    lay = layout_for(480, 640)
    vx, vy, vw, vh = lay.view_rect
    view = out[vy : vy + vh, vx : vx + vw]
    assert not _close(view, ARM_BGR, tol=20).any()
    assert not _close(view, HAND_BGR, tol=20).any()
    for k, rect in enumerate(lay.bar_rects):
        assert _fill(out, rect, AXIS_BGR[k]) == (-1, -1)
    cx, cy, cw, ch = lay.camera_rect
    assert not _close(out[cy : cy + ch, cx : cx + cw], HAND_MARK_BGR, tol=20).any()


def test_view3d_draws_arm_and_hand_where_projected(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    out = compose(_black(), tracking_result, camera, arm)
    lay = layout_for(480, 640)
    vx, vy, vw, vh = lay.view_rect
    view = out[vy : vy + vh, vx : vx + vw]
    vcam = view_camera(arm, vw, vh)
    # The forearm's middle, well inside the thick line
    mid = 0.5 * (tracking_result.elbow_world + tracking_result.wrist_world)
    u, v = vcam.project(mid[None])[0][0]
    assert _close(view[int(round(v)), int(round(u))], ARM_BGR, tol=10)
    # The hand segment's middle
    hmid = 0.5 * (tracking_result.wrist_world + tracking_result.hand_world)
    hu, hv = vcam.project(hmid[None])[0][0]
    assert _close(view[int(round(hv)), int(round(hu))], HAND_BGR, tol=10)
    n_arm = int(_close(view, ARM_BGR, tol=10).sum())
    assert 800 < n_arm < 20000


def test_left_arm_view_is_mirrored(camera: Camera, tracking_result: FrameResult) -> None:
    right = view_camera(ArmShape(side="right"), 560, 360)
    left = view_camera(ArmShape(side="left"), 560, 360)
    assert right.position[1] < 0 < left.position[1]
    assert right.position[1] == pytest.approx(-left.position[1])


def test_composed_view_draws_once_per_frame(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    view = ComposedView(camera, arm, style=DisplayStyle())
    frame = _black()
    first = view.get(frame, tracking_result)
    assert view.get(frame, tracking_result) is first
    assert view.renders == 1
    other = dataclasses.replace(tracking_result, frame=13)
    second = view.get(frame, other)
    assert second is not first and view.renders == 2
    assert view.fps is not None and view.fps > 0


def test_composed_view_frame_rate(
    monkeypatch: pytest.MonkeyPatch, camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    clock = iter(np.arange(100) * 0.05)  # a frame every 50 ms
    monkeypatch.setattr(display_mod.time, "monotonic", lambda: float(next(clock)))
    view = ComposedView(camera, arm, rate_window=10)
    frame = _black()
    for i in range(15):
        view.get(frame, dataclasses.replace(tracking_result, frame=i))
    assert view.fps == pytest.approx(20.0)


def test_bars_show_two_reported_standard_deviations_about_the_hand(
    camera: Camera, arm: ArmShape, tracking_result: FrameResult
) -> None:
    hand = arm.shoulder_world + np.array([0.4, -0.3, 0.1])
    res = dataclasses.replace(tracking_result, hand_world=hand, hand_std_world=np.array([0.05, 0.01, 2.0]))
    out = compose(_black(), res, camera, arm)
    lay = layout_for(480, 640)
    for k, (half_m, rel) in enumerate(((0.1, 0.4), (0.02, -0.3), (4.0, 0.1))):
        bx, by, bw, bh = lay.bar_rects[k]
        row = out[by + bh + 3, bx : bx + bw]
        cols = np.flatnonzero(_close(row, STD_BGR, tol=2))
        end = bw / 2 + rel / 0.8 * bw / 2
        lo, hi = (np.clip(end + s * half_m / 0.8 * bw / 2, 0, bw - 1) for s in (-1, 1))
        assert cols.min() == pytest.approx(lo, abs=1.0) and cols.max() == pytest.approx(hi, abs=1.0)
        assert len(cols) == cols.max() - cols.min() + 1  # one unbroken line
    # no reported std, no whisker
    out = compose(_black(), dataclasses.replace(res, hand_std_world=None), camera, arm)
    bx, by, bw, bh = lay.bar_rects[0]
    assert not _close(out[by + bh + 3, bx : bx + bw], STD_BGR, tol=2).any()
