"""The camera's pose from measured distances and angles, asked for in a short text dialogue.

Measurements are relative to the shoulder (the world origin, FORMATS.md): the horizontal
distance along x (the direction the person faces, toward the camera), the height above
the shoulder (z), and the sideways offset (y, positive to the person's left). The camera
either looks straight at the shoulder, or has a measured downward tilt (degrees below the
horizon) and pan (degrees, counter-clockwise seen from above; 0 = looking along -x, straight
back toward the person; positive turns it toward the person's right, -y). The image is
taken to be level (no roll).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.errors import UserError
from armtrack.geometry.camera import world2cam_from_look_at

FloatArray = NDArray[np.float64]

#: Words accepted for "point the camera at the shoulder" where a tilt is asked.
LOOK_AT_WORDS = ("look", "shoulder", "l", "at")

#: Largest downward tilt (degrees); at 90 the horizon, hence the pan, is undefined.
MAX_TILT_DEG = 85.0


@dataclass(frozen=True)
class GuidedAnswers:
    """Measured camera placement (see the module docstring for the axes).

    ``tilt_deg`` None means the camera points at the shoulder (``pan_deg`` unused).
    """

    distance_m: float
    height_m: float
    sideways_m: float = 0.0
    tilt_deg: float | None = None
    pan_deg: float = 0.0

    @property
    def position_world(self) -> FloatArray:
        """(3,) camera centre relative to the shoulder, metres."""
        return np.array([self.distance_m, self.sideways_m, self.height_m])


#: The camera nearer the shoulder than this cannot see the arm (it would sit inside its reach).
MIN_DISTANCE_M = 0.2


def pose_from_answers(
    answers: GuidedAnswers, *, shoulder_world: ArrayLike = (0.0, 0.0, 0.0)
) -> tuple[FloatArray, FloatArray]:
    """World-to-camera rotation and camera position from measured placement.

    Returns
    -------
    world2cam : (3, 3) array
    position : (3,) array
        World frame, metres.

    Raises
    ------
    UserError
        If the camera would sit within ``MIN_DISTANCE_M`` of the shoulder or look straight up or
        down.
    """
    shoulder = np.asarray(shoulder_world, dtype=float)
    position = shoulder + answers.position_world
    away = float(np.linalg.norm(position - shoulder))
    if away < MIN_DISTANCE_M:
        raise UserError(
            f"the camera would be {100 * away:.0f} cm from the shoulder: it must be at least "
            f"{100 * MIN_DISTANCE_M:.0f} cm away to see the arm (were the distances given in metres?)"
        )
    if answers.tilt_deg is None:
        offset = shoulder - position
        if np.linalg.norm(offset[:2]) < 1e-6:
            raise UserError(
                "a camera straight above or below the shoulder cannot point at it level; give the tilt"
            )
        return world2cam_from_look_at(position, shoulder), position
    if abs(answers.tilt_deg) > MAX_TILT_DEG:
        raise UserError(f"the tilt must be within +-{MAX_TILT_DEG:g} deg of level, got {answers.tilt_deg:g}")
    tilt = math.radians(answers.tilt_deg)
    pan = math.radians(answers.pan_deg)
    forward = np.array([-math.cos(tilt) * math.cos(pan), -math.cos(tilt) * math.sin(pan), -math.sin(tilt)])
    return world2cam_from_look_at(position, position + forward), position


@dataclass(frozen=True)
class _Question:
    key: str
    prompt: str
    unit: str


_QUESTIONS = (
    _Question(
        "distance_m", "Horizontal distance from the shoulder to the camera, the way the person faces", "m"
    ),
    _Question("height_m", "Height of the camera above the shoulder (negative if below)", "m"),
    _Question("sideways_m", "Sideways offset of the camera (+ to the person's left, - to the right)", "m"),
    _Question(
        "tilt_deg", "Downward tilt of the camera below level, or 'look' to aim it at the shoulder", "deg"
    ),
    _Question("pan_deg", "Pan of the camera (+ turned toward the person's right: CCW from above)", "deg"),
)


def _check_number(key: str, text: str) -> str:
    """Why ``text`` is no answer to question ``key``, or "" if it is one."""
    try:
        number = float(text)
    except ValueError:
        return f"not a number: {text!r}"
    if not math.isfinite(number):
        return f"not a finite number: {text!r}"
    if key == "distance_m" and number < 0:
        return f"the distance is measured toward the camera and must not be negative, got {number:g}"
    return ""


def _fmt(value: float | None) -> str:
    return "look" if value is None else f"{value:g}"


def ask_guided(
    defaults: GuidedAnswers,
    *,
    read: Callable[[], str | None],
    out: TextIO,
    echo: bool = False,
    attempts: int = 3,
) -> GuidedAnswers:
    """Ask for the camera's placement, one question a line; Enter keeps the default shown.

    Parameters
    ----------
    defaults : GuidedAnswers
        Shown in brackets and taken for empty answers.
    read : callable
        Returns the next answer line, or None at the end of the input (the remaining
        questions then take their defaults).
    out : text stream
        Where the questions are written.
    echo : bool
        Write each answer after its question (for answers that do not come from a terminal).
    attempts : int
        Tries per question before giving up (1 for answers given in advance).

    Raises
    ------
    UserError
        After ``attempts`` unusable answers to one question.
    """
    values: dict[str, float | None] = {
        "distance_m": defaults.distance_m,
        "height_m": defaults.height_m,
        "sideways_m": defaults.sideways_m,
        "tilt_deg": defaults.tilt_deg,
        "pan_deg": defaults.pan_deg,
    }
    ended = False
    for q in _QUESTIONS:
        if q.key == "pan_deg" and values["tilt_deg"] is None:
            continue  # looking at the shoulder fixes the pan
        why = ""
        for _attempt in range(attempts):
            out.write(f"{q.prompt} ({q.unit}) [{_fmt(values[q.key])}]: ")
            out.flush()
            line = None if ended else read()
            if line is None:
                ended = True
            if echo or line is None:
                out.write(f"{(line or '').strip()}\n")
            text = (line or "").strip()
            if not text:
                break
            if q.key == "tilt_deg" and text.lower() in LOOK_AT_WORDS:
                values[q.key] = None
                break
            why = _check_number(q.key, text)
            if not why:
                values[q.key] = float(text)
                break
            out.write(f"  {why}\n")
        else:
            raise UserError(f"{q.prompt.split(',')[0].lower()}: {why}")
    tilt = values["tilt_deg"]
    return GuidedAnswers(
        distance_m=float(values["distance_m"] or 0.0),
        height_m=float(values["height_m"] or 0.0),
        sideways_m=float(values["sideways_m"] or 0.0),
        tilt_deg=None if tilt is None else float(tilt),
        pan_deg=float(values["pan_deg"] or 0.0),
    )


class answers_reader:  # noqa: N801 (a reader, called as the functions beside it are)
    """A ``read`` for :func:`ask_guided` giving comma-separated answers in turn (then None);
    ``left`` holds those not asked for (a pan after a tilt that looks at the shoulder).

    Raises
    ------
    UserError
        For more answers than there are questions.
    """

    def __init__(self, text: str) -> None:
        self._parts = text.split(",") if text.strip() else []
        if len(self._parts) > len(_QUESTIONS):
            raise UserError(
                f"--answers: at most {len(_QUESTIONS)} answers (D,H,S,TILT,PAN), got {len(self._parts)}"
            )
        self._next = 0

    def __call__(self) -> str | None:
        if self._next >= len(self._parts):
            return None
        self._next += 1
        return self._parts[self._next - 1]

    @property
    def left(self) -> list[str]:
        """The answers not read, blank ones left out."""
        return [p for p in self._parts[self._next :] if p.strip()]


def stream_reader(stream: TextIO) -> Callable[[], str | None]:
    """A ``read`` for :func:`ask_guided` taking lines from ``stream`` (None at its end)."""

    def read() -> str | None:
        line = stream.readline()
        return None if line == "" else line.rstrip("\n")

    return read


def defaults_from_position(
    position: ArrayLike, *, shoulder_world: ArrayLike = (0.0, 0.0, 0.0)
) -> GuidedAnswers:
    """Defaults for :func:`ask_guided` from a camera position (looking at the shoulder)."""
    rel = np.asarray(position, dtype=float) - np.asarray(shoulder_world, dtype=float)
    return GuidedAnswers(
        distance_m=round(float(rel[0]), 3),
        height_m=round(float(rel[2]), 3),
        sideways_m=round(float(rel[1]), 3),
        tilt_deg=None,
        pan_deg=0.0,
    )
