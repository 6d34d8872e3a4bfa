"""A small BVH (Biovision hierarchy) reader with forward kinematics.

Only what the synthetic world needs: the joint tree, the per-frame channels and the world
positions of every joint, vectorised over frames. Units and axes are the file's own
(CMU files are in inches-ish units with Y up); callers build a body frame from the joints.
Two faults of real files are handled here: a bind pose (T-pose) some conversions prepend as
frame 0 (:func:`bind_pose_frames`), and a header ``Frame Time`` known to be wrong
(:data:`FRAME_TIME_FIXES`, or ``load_bvh(..., fps=...)``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError

FloatArray = NDArray[np.float64]

_AXES = {"X": 0, "Y": 1, "Z": 2}

#: Clips whose header ``Frame Time`` is known to be wrong: (CMU trial, frame count, header frame
#: time) -> true frame time, s. The CMU database has trials captured at 60 Hz that BVH conversions
#: label 120 Hz. 141_16 (wave hello, 299 frames) is one: at its 120 Hz header the wrist flaps
#: +-48 deg at 4.8 Hz, the arm rises from the side to overhead in 0.2 s and the hips sway at
#: 0.8 m/s; at 60 Hz that is a 2.4 Hz wave, a 0.4 s raise and 0.4 m/s (the repository it comes
#: from doubles its frames to splice it into a 120 Hz walk).
FRAME_TIME_FIXES: dict[tuple[str, int, float], float] = {("141_16", 299, 1.0 / 120.0): 1.0 / 60.0}

#: A leading frame whose joints jump faster than this (body sizes per second, relative to the
#: root) is a bind pose (T-pose) prepended by a conversion, not motion.
BIND_JUMP_SIZES_PER_S = 20.0


@dataclass(frozen=True, eq=False)
class BvhClip:
    """A parsed BVH file.

    Parameters
    ----------
    names : tuple of str
        Joint names in file order (End Sites are named ``<parent>_End``).
    parents : (J,) int array
        Index of each joint's parent, -1 for the root.
    offsets : (J, 3) array
        Offset of each joint from its parent, file units.
    channels : tuple of tuple of str
        Channel names of each joint (e.g. ``("Zrotation", "Yrotation", "Xrotation")``).
    motion : (F, C) array
        Channel values per frame (degrees for rotations, file units for positions).
    frame_time_s : float
        Seconds between frames.
    path : Path or None
    """

    names: tuple[str, ...]
    parents: NDArray[np.int64]
    offsets: FloatArray
    channels: tuple[tuple[str, ...], ...]
    motion: FloatArray
    frame_time_s: float
    path: Path | None = None

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def duration_s(self) -> float:
        return self.n_frames * self.frame_time_s

    def index(self, name: str) -> int:
        """Index of joint ``name``; raises UserError naming the file if it is absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise UserError(f"{self.path or '<bvh>'}: joint {name!r} not found") from None

    def has(self, name: str) -> bool:
        return name in self.names

    def frames_from(self, first: int) -> BvhClip:
        """The clip without its first ``first`` frames."""
        return replace(self, motion=self.motion[first:])

    def with_frame_time(self, frame_time_s: float) -> BvhClip:
        """The same frames played at ``frame_time_s`` seconds per frame."""
        return replace(self, frame_time_s=float(frame_time_s))


def cmu_trial(path: Path | None) -> str | None:
    """The CMU trial id (``"141_16"``) in a file name like ``cmu_141_16_wave_hello.bvh``, or None."""
    if path is None:
        return None
    m = re.search(r"(?<![0-9])([0-9]{1,3})_([0-9]{2})(?![0-9])", path.stem)
    return None if m is None else f"{int(m.group(1)):02d}_{m.group(2)}"


def true_frame_time_s(clip: BvhClip) -> float:
    """The clip's frame time, corrected from :data:`FRAME_TIME_FIXES` where its header is known wrong."""
    trial = cmu_trial(clip.path)
    for (fix_trial, n_frames, header_s), true_s in FRAME_TIME_FIXES.items():
        if trial == fix_trial and clip.n_frames == n_frames and abs(clip.frame_time_s - header_s) < 1e-5:
            return true_s
    return clip.frame_time_s


def bind_pose_frames(clip: BvhClip, *, max_check: int = 3) -> int:
    """How many leading frames are a bind pose (e.g. the T-pose CMU conversions put in frame 0).

    A leading frame counts when some joint, relative to the root, jumps from it to the next
    frame faster than :data:`BIND_JUMP_SIZES_PER_S` body sizes per second and more than 5 times
    faster than any joint moves in the clip's next second: a real first frame never does.
    """
    n_check = min(clip.n_frames, max_check + 1 + int(round(1.0 / clip.frame_time_s)))
    if n_check < 3:
        return 0
    pts = forward_kinematics(clip, np.arange(n_check))
    rel = pts - pts[:, :1]
    size = float(np.mean(np.linalg.norm(rel[-1], axis=1))) + 1e-12
    step = np.linalg.norm(np.diff(rel, axis=0), axis=2).max(axis=1) / size / clip.frame_time_s  # (n-1,)
    first = 0
    while first < max_check and first + 2 < n_check:
        rest = float(step[first + 1 :].max())
        if step[first] > BIND_JUMP_SIZES_PER_S and step[first] > 5.0 * rest:
            first += 1
        else:
            break
    return first


def parse_bvh(text: str, path: Path | None = None) -> BvhClip:
    """Parse BVH text.

    Raises
    ------
    UserError
        If the text is not a BVH file this reader understands.
    """
    where = str(path) if path is not None else "<bvh>"
    tokens = text.split()
    pos = 0

    def fail(msg: str) -> UserError:
        return UserError(f"{where}: not a valid BVH file ({msg})")

    def take() -> str:
        nonlocal pos
        if pos >= len(tokens):
            raise fail("unexpected end of file")
        tok = tokens[pos]
        pos += 1
        return tok

    if not tokens or tokens[0].upper() != "HIERARCHY":
        raise fail("it does not start with HIERARCHY")
    pos = 1
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    stack: list[int] = []
    pending: int | None = None  # joint whose '{' we expect
    while True:
        tok = take()
        up = tok.upper()
        if up in ("ROOT", "JOINT"):
            name = take()
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append([0.0, 0.0, 0.0])
            channels.append(())
            pending = len(names) - 1
        elif up == "END":
            take()  # "Site"
            parent = stack[-1]
            names.append(f"{names[parent]}_End")
            parents.append(parent)
            offsets.append([0.0, 0.0, 0.0])
            channels.append(())
            pending = len(names) - 1
        elif tok == "{":
            if pending is None:
                raise fail("'{' without a joint")
            stack.append(pending)
            pending = None
        elif tok == "}":
            if not stack:
                raise fail("unbalanced '}'")
            stack.pop()
        elif up == "OFFSET":
            try:
                offsets[stack[-1]] = [float(take()) for _ in range(3)]
            except ValueError:
                raise fail("OFFSET needs three numbers") from None
        elif up == "CHANNELS":
            try:
                n = int(take())
            except ValueError:
                raise fail("CHANNELS needs a count") from None
            channels[stack[-1]] = tuple(take() for _ in range(n))
        elif up == "MOTION":
            break
        else:
            raise fail(f"unexpected token {tok!r}")
    if stack:
        raise fail("unbalanced braces in HIERARCHY")
    if take().rstrip(":").upper() != "FRAMES":
        raise fail("MOTION must be followed by 'Frames:'")
    try:
        n_frames = int(take())
        if take().upper() != "FRAME" or take().rstrip(":").upper() != "TIME":
            raise fail("expected 'Frame Time:'")
        frame_time = float(take())
        values = np.array(tokens[pos:], dtype=float)
    except ValueError:
        raise fail("bad number in MOTION") from None
    n_channels = sum(len(c) for c in channels)
    if n_frames < 1 or frame_time <= 0:
        raise fail(f"Frames must be >= 1 and Frame Time > 0, got {n_frames} and {frame_time}")
    if values.size < n_frames * n_channels:
        raise fail(f"expected {n_frames} frames of {n_channels} channels, got {values.size} values")
    motion = values[: n_frames * n_channels].reshape(n_frames, n_channels)
    return BvhClip(
        names=tuple(names),
        parents=np.array(parents, dtype=np.int64),
        offsets=np.array(offsets, dtype=float),
        channels=tuple(channels),
        motion=motion,
        frame_time_s=frame_time,
        path=path,
    )


def load_bvh(path: str | Path, *, fps: float | None = None) -> BvhClip:
    """Read and parse a BVH file (UserError if missing or malformed).

    Parameters
    ----------
    path : str or Path
    fps : float, optional
        The motion's true frame rate, Hz, overriding the file's ``Frame Time``. By default the
        header is used, corrected for the files listed in :data:`FRAME_TIME_FIXES`.
    """
    path = Path(path)
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise UserError(f"{path}: BVH frame rate must be positive, got {fps}")
    if not path.is_file():
        raise UserError(f"{path}: BVH file not found")
    clip = parse_bvh(path.read_text(encoding="utf-8", errors="replace"), path)
    return clip.with_frame_time(1.0 / fps if fps is not None else true_frame_time_s(clip))


def _axis_rotations(axis: int, angles_rad: FloatArray) -> FloatArray:
    """(F, 3, 3) rotations about a coordinate axis by (F,) angles."""
    c, s = np.cos(angles_rad), np.sin(angles_rad)
    rot = np.zeros((len(angles_rad), 3, 3))
    i, j = [k for k in range(3) if k != axis]
    rot[:, axis, axis] = 1.0
    rot[:, i, i] = c
    rot[:, j, j] = c
    # right-handed: about x (i=1,j=2), about y (i=0,j=2) gets the sign flipped, about z (i=0,j=1)
    sign = -1.0 if axis == 1 else 1.0
    rot[:, i, j] = -s * sign
    rot[:, j, i] = s * sign
    return rot


def forward_kinematics(clip: BvhClip, frames: NDArray[np.int64] | None = None) -> FloatArray:
    """World positions of all joints.

    Parameters
    ----------
    clip : BvhClip
    frames : (F,) int array, optional
        Frames to evaluate (all by default).

    Returns
    -------
    pts_file : (F, J, 3) array
        Joint positions in the file's axes and units. Each joint's rotation is the product of
        its channel rotations in the listed order (BVH convention), applied after its parent's.
    """
    motion = clip.motion if frames is None else clip.motion[np.asarray(frames)]
    n_frames = motion.shape[0]
    n_joints = len(clip.names)
    pts = np.zeros((n_frames, n_joints, 3))
    rots = np.zeros((n_frames, n_joints, 3, 3))
    col = 0
    for j in range(n_joints):
        local_rot = np.broadcast_to(np.eye(3), (n_frames, 3, 3)).copy()
        translation = np.broadcast_to(clip.offsets[j], (n_frames, 3)).copy()
        for name in clip.channels[j]:
            values = motion[:, col]
            col += 1
            axis = _AXES.get(name[0].upper())
            if axis is None:
                raise UserError(f"{clip.path or '<bvh>'}: unknown channel {name!r}")
            if name[1:].lower() == "position":
                translation[:, axis] += values
            else:
                local_rot = local_rot @ _axis_rotations(axis, np.radians(values))
        parent = int(clip.parents[j])
        if parent < 0:
            pts[:, j] = translation
            rots[:, j] = local_rot
        else:
            pts[:, j] = pts[:, parent] + np.einsum("fij,fj->fi", rots[:, parent], translation)
            rots[:, j] = rots[:, parent] @ local_rot
    return pts
