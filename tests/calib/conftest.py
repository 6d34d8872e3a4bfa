"""Checkerboard images rendered with known cameras, shared by the calibration tests (rendered once)."""

from __future__ import annotations

import pytest
from calib_scenes import PoseScene, RenderedView, render_intrinsic_views, render_pose_scenes


@pytest.fixture(scope="session")
def intrinsic_views() -> list[RenderedView]:
    return render_intrinsic_views()


@pytest.fixture(scope="session")
def pose_scenes() -> dict[str, PoseScene]:
    return render_pose_scenes()
