"""Frames painted with the model's own limb outlines, the simplest scenes of the tracker's tests."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from armtrack.estimation.measurements import limb_polygons
from armtrack.geometry.arm import ArmShape, JointPositions
from armtrack.geometry.camera import Camera


def painted_arm(
    camera: Camera,
    shape: ArmShape,
    joints: JointPositions,
    base: np.ndarray,
    colours: tuple[tuple[int, int, int], tuple[int, int, int]],
) -> np.ndarray:
    """A copy of ``base`` (H, W, 3) with the upper arm and the forearm at ``joints`` filled in
    their colours (BGR)."""
    person = base.copy()
    for poly, colour in zip(limb_polygons(camera, shape, joints), colours, strict=True):
        assert poly is not None
        cv2.fillPoly(person, [np.round(poly * 4).astype(np.int32)], colour, shift=2)
    return person


def noisy(frames: Sequence[np.ndarray], amplitude: int, seed: int = 0) -> list[np.ndarray]:
    """The frames with integer noise drawn uniformly from -amplitude to amplitude added."""
    rng = np.random.default_rng(seed)
    return [
        np.clip(f.astype(np.int16) + rng.integers(-amplitude, amplitude + 1, f.shape), 0, 255).astype(
            np.uint8
        )
        for f in frames
    ]
