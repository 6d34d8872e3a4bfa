"""What a tracker is told of the scene: the camera, the arm's shape, and where the arm starts.

The setup file (``armtrack.io.setup``) is read into these; the core takes them from there.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera


@dataclass(frozen=True, eq=False)
class StartPose:
    """Where the tracker starts: the first frame with the person in view, and that pose."""

    frame: int
    elbow: tuple[float, float, float] | None = None
    hand: tuple[float, float, float] | None = None

    @property
    def has_pose(self) -> bool:
        return self.elbow is not None and self.hand is not None


@dataclass(frozen=True, eq=False)
class Setup:
    camera: Camera
    arm: ArmShape
    start: StartPose | None = None
    path: Path | None = None

    @property
    def background_frames(self) -> int:
        """Frames before the person appears (the paper's 40 where the setup does not say)."""
        return self.start.frame if self.start is not None else 40

    def with_start(self, start: StartPose | None) -> Setup:
        return replace(self, start=start)
