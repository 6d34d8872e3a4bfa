"""Fixtures shared across the test folders: the paper's camera and the default arm."""

import pytest

from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.io.setup import paper_camera


@pytest.fixture
def camera() -> Camera:
    return paper_camera()


@pytest.fixture
def arm() -> ArmShape:
    return ArmShape()
