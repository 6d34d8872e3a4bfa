"""What the tracker hands out for each frame: to the CSV writer, the display and the streams."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

STATUSES = ("init", "tracking", "lost")


@dataclass(frozen=True, eq=False)
class FrameResult:
    """The tracker's output for one frame.

    Attributes
    ----------
    frame : int
        Frame index in the source (the source's first frame is 0).
    time_s : float
        Seconds since the source's first frame.
    status : str
        ``init`` (learning the background or acquiring), ``tracking`` or ``lost``.
    reason : str
        Why the status is what it is, for people ("" when tracking normally).
    elbow_world, wrist_world, hand_world : (3,) arrays or None
        Joint centres in the world frame, metres; None where unknown.
    angles : (5,) array or None
        Upper-arm azimuth, elevation, forearm azimuth, elevation, elbow flexion (radians),
        see :class:`armtrack.geometry.arm.JointAngles`.
    velocities : (4,) array or None
        Angular velocities of the two segment directions in their tangent charts, rad/s.
    hand_std_world : (3,) array or None
        Reported standard deviation of the hand tip along world x, y, z, metres: the root mean
        square error about ``hand_world`` that :mod:`armtrack.tracking.uncertainty` expects,
        mirror images in depth included.
    nis : float
        Normalised innovation squared per measurement (about 1 when the model explains the image).
    outline_uv_px : list of (K, 2) arrays
        Predicted outline polylines in pixels, for drawing.
    samples_uv_px : (M, 2) array
        Measurement sample points in pixels, for drawing.
    stage_ms : dict
        Milliseconds spent per stage on this frame.
    """

    frame: int
    time_s: float
    status: str
    reason: str = ""
    elbow_world: FloatArray | None = None
    wrist_world: FloatArray | None = None
    hand_world: FloatArray | None = None
    angles: FloatArray | None = None
    velocities: FloatArray | None = None
    hand_std_world: FloatArray | None = None
    nis: float = float("nan")
    outline_uv_px: list[FloatArray] = field(default_factory=list)
    samples_uv_px: FloatArray = field(default_factory=lambda: np.empty((0, 2)))
    stage_ms: dict[str, float] = field(default_factory=dict)

    def to_json_dict(self) -> dict[str, object]:
        """A JSON-ready dict (lists, floats, None) of the per-frame state."""

        def vec(v: FloatArray | None) -> list[float | None] | None:
            # JSON has no NaN: an unknown value is null
            return None if v is None else [float(x) if np.isfinite(x) else None for x in v]

        return {
            "frame": self.frame,
            "time_s": self.time_s,
            "status": self.status,
            "reason": self.reason,
            "elbow": vec(self.elbow_world),
            "wrist": vec(self.wrist_world),
            "hand": vec(self.hand_world),
            "angles": vec(self.angles),
            "velocities": vec(self.velocities),
            "hand_std": vec(self.hand_std_world),
            "nis": None if not np.isfinite(self.nis) else float(self.nis),
        }
