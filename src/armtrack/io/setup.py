"""The setup file (TOML) of ../shared/FORMATS.md: camera, arm shape and start pose.

Every bad value raises :class:`~armtrack.errors.SetupError` with one line that names the
file, the section and key, what was expected and what was found.
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from armtrack.errors import SetupError, SetupWarning
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera, check_rotation, world2cam_from_look_at
from armtrack.geometry.setup import Setup, StartPose

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class _Section:
    """Typed reads from one TOML table, with errors that say where."""

    def __init__(self, path: Path | str, name: str, table: Mapping[str, Any]):
        self.path = path
        self.name = name
        self.table = table

    def fail(self, key: str, expected: str, got: Any, *, found: str | None = None) -> SetupError:
        """The error for ``key``; ``found`` (already worded) replaces the repr of ``got``."""
        if found is None:
            found = repr(got) if not isinstance(got, str) or len(got) < 60 else repr(got[:57] + "...")
        # one line whatever the value holds (a multi-line string, a long nested list)
        found = " ".join(found.split())
        if len(found) > 120:
            found = found[:117] + "..."
        return SetupError(f"{self.path}: [{self.name}] {key} must be {expected}, got {found}")

    def has(self, key: str) -> bool:
        return key in self.table

    def _get(self, key: str, default: Any, expected: str) -> Any:
        if key in self.table:
            return self.table[key]
        if default is _REQUIRED:
            raise SetupError(f"{self.path}: [{self.name}] {key} is missing (expected {expected})")
        return default

    def number(self, key: str, default: Any = None, *, positive: bool = False) -> float:
        value = self._get(
            key, _REQUIRED if default is None else default, "a positive number" if positive else "a number"
        )
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, "a number", value)
        if positive and value <= 0:
            raise self.fail(key, "positive", value)
        return float(value)

    def integer(self, key: str, default: Any = None, *, minimum: int | None = None) -> int:
        value = self._get(key, _REQUIRED if default is None else default, "a whole number")
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, "a whole number", value)
        if minimum is not None and value < minimum:
            raise self.fail(key, f"at least {minimum}", value)
        return int(value)

    def string(self, key: str, default: Any = None, *, choices: tuple[str, ...] = ()) -> str:
        value = self._get(key, _REQUIRED if default is None else default, "a string")
        if not isinstance(value, str):
            raise self.fail(key, "a string", value)
        if choices and value not in choices:
            raise self.fail(key, " or ".join(f'"{c}"' for c in choices), value)
        return value

    def vector(
        self, key: str, sizes: tuple[int, ...], default: Any = None, *, positive: bool = False
    ) -> tuple[float, ...]:
        what = " or ".join(str(s) for s in sizes)
        value = self._get(key, _REQUIRED if default is None else default, f"a list of {what} numbers")
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise self.fail(key, f"a list of {what} numbers", value)
        if len(value) not in sizes:
            raise self.fail(key, f"a list of {what} numbers", value, found=f"{len(value)} values")
        if not all(math.isfinite(v) for v in value):
            raise self.fail(key, "finite numbers", value)
        if positive and any(v <= 0 for v in value):
            raise self.fail(key, "positive numbers", value)
        return tuple(float(v) for v in value)

    def matrix3(self, key: str) -> np.ndarray:
        value = self._get(key, _REQUIRED, "a 3x3 list of numbers")
        ok = (
            isinstance(value, list)
            and len(value) == 3
            and all(isinstance(row, list) and len(row) == 3 for row in value)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for row in value for v in row)
        )
        if not ok:
            raise self.fail(key, "a 3x3 list of numbers", value)
        return np.array(value, dtype=float)


_REQUIRED = object()


def _table(path: Path | str, data: Mapping[str, Any], name: str, *, required: bool) -> _Section | None:
    if name not in data:
        if required:
            raise SetupError(f"{path}: section [{name}] is missing")
        return None
    table = data[name]
    if not isinstance(table, dict):
        raise SetupError(f"{path}: [{name}] must be a table, got {table!r}")
    return _Section(path, name, table)


def _read_intrinsics_yaml(path: Path, sec: _Section) -> dict[str, Any]:
    """Intrinsics from an OpenCV FileStorage file as ``calibrateCamera`` tools write it."""
    import cv2

    if not path.is_file():
        raise SetupError(f"{sec.path}: [camera] intrinsics names {path}, which does not exist")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise SetupError(f"{path}: not an OpenCV FileStorage file ({exc.msg.strip()})") from None
    try:
        if not fs.isOpened():
            raise SetupError(f"{path}: not an OpenCV FileStorage file")
        k = fs.getNode("camera_matrix").mat()
        d = fs.getNode("distortion_coefficients").mat()
        w = fs.getNode("image_width")
        h = fs.getNode("image_height")
        if k is None or k.shape != (3, 3):
            raise SetupError(
                f"{path}: camera_matrix must be a 3x3 matrix, got {None if k is None else k.shape}"
            )
        out: dict[str, Any] = {
            "fx": float(k[0, 0]),
            "fy": float(k[1, 1]),
            "cx": float(k[0, 2]),
            "cy": float(k[1, 2]),
        }
        if d is not None:
            dist = [float(v) for v in d.ravel()]
            # calibrateCamera may write 12 or 14 coefficients (thin prism, tilt); zeros beyond
            # the eighth are the model armtrack has, anything else is not
            while len(dist) > 8 and dist[-1] == 0.0:
                dist.pop()
            if len(dist) not in (4, 5, 8):
                raise SetupError(
                    f"{path}: distortion_coefficients must be 4, 5 or 8 values (or zeros after the "
                    f"eighth), got {d.size} values"
                )
            out["distortion"] = dist
        if not w.empty():
            out["width"] = int(w.real())
        if not h.empty():
            out["height"] = int(h.real())
        return out
    finally:
        fs.release()


def _camera(path: Path | str, sec: _Section) -> Camera:
    table = dict(sec.table)
    if sec.has("intrinsics"):
        name = sec.string("intrinsics")
        base = Path(path).parent if isinstance(path, Path) else Path(".")
        from_yaml = _read_intrinsics_yaml(base / name, sec)
        for key, value in from_yaml.items():
            table.setdefault(key, value)
    sec = _Section(path, sec.name, table)
    width = sec.integer("width", minimum=1)
    height = sec.integer("height", minimum=1)
    fx = sec.number("fx", positive=True)
    fy = sec.number("fy", positive=True)
    cx = sec.number("cx")
    cy = sec.number("cy")
    dist = sec.vector("distortion", (4, 5, 8), default=[0.0, 0.0, 0.0, 0.0, 0.0])
    position = np.array(sec.vector("position", (3,)))
    if sec.has("rotation"):
        if sec.has("look_at"):
            raise SetupError(
                f"{path}: [camera] look_at must be absent when rotation is given (give one, not both), "
                "got both"
            )
        rot = sec.matrix3("rotation")
        why = check_rotation(rot)
        if why is not None:
            raise SetupError(f"{path}: [camera] rotation must be {why}")
        # Files give rotations to a few decimals (0.866 for cos 30 deg); the camera inverts
        # world2cam by transposing, so use the nearest exact rotation (polar decomposition).
        u, _, vt = np.linalg.svd(rot)
        rot = u @ vt
    elif sec.has("look_at"):
        target = np.array(sec.vector("look_at", (3,)))
        up = np.array(sec.vector("up", (3,), default=[0.0, 0.0, 1.0]))
        try:
            rot = world2cam_from_look_at(position, target, up)
        except ValueError as exc:
            raise SetupError(f"{path}: [camera] look_at/up: {exc}") from None
    else:
        raise SetupError(f"{path}: [camera] rotation (or look_at) is missing")
    fps = sec.number("fps", positive=True) if sec.has("fps") else None
    return Camera(width, height, fx, fy, cx, cy, np.array(dist), rot, position, fps)


def _arm(sec: _Section) -> ArmShape:
    return ArmShape(
        side=sec.string("side", default="right", choices=("right", "left")),
        shoulder=sec.vector("shoulder", (3,), default=[0.0, 0.0, 0.0]),  # type: ignore[arg-type]
        upper_arm_length=sec.number("upper_arm_length", positive=True),
        forearm_length=sec.number("forearm_length", positive=True),
        hand_length=sec.number("hand_length", positive=True),
        upper_arm_diameter=sec.vector("upper_arm_diameter", (2,), positive=True),  # type: ignore[arg-type]
        forearm_diameter=sec.vector("forearm_diameter", (2,), positive=True),  # type: ignore[arg-type]
    )


def _start(sec: _Section) -> StartPose:
    frame = sec.integer("frame", minimum=0)
    elbow = sec.vector("elbow", (3,)) if sec.has("elbow") else None
    hand = sec.vector("hand", (3,)) if sec.has("hand") else None
    if (elbow is None) != (hand is None):
        given, missing = ("elbow", "hand") if hand is None else ("hand", "elbow")
        raise SetupError(
            f"{sec.path}: [start] {missing} is missing (expected both elbow and hand, or neither; "
            f"got only {given})"
        )
    return StartPose(frame, elbow, hand)  # type: ignore[arg-type]


#: The keys each table of a setup file may hold (FORMATS.md, and ``look_at``, ``up`` and
#: ``intrinsics`` of this project's own setups).
KNOWN_KEYS = {
    "camera": {
        *("width", "height", "fx", "fy", "cx", "cy", "distortion", "position", "rotation", "fps"),
        *("look_at", "up", "intrinsics"),
    },
    "arm": {
        *("side", "shoulder", "upper_arm_length", "forearm_length", "hand_length"),
        *("upper_arm_diameter", "forearm_diameter"),
    },
    "start": {"frame", "elbow", "hand"},
}


def unknown_entries(data: Mapping[str, Any], path: Path | str = "<setup>") -> list[str]:
    """Lines naming each table and key of ``data`` that a setup does not read (a misspelt
    ``[strat]`` would silently leave the tracker to search for the arm), with the nearest known
    name where one is near."""
    import difflib

    out = []
    for name, value in data.items():
        if name not in KNOWN_KEYS:
            if not isinstance(value, Mapping):
                out.append(
                    f"{path}: unknown key {name} outside any table is ignored "
                    "(keys go under [camera], [arm] or [start])"
                )
            else:
                near = difflib.get_close_matches(name, list(KNOWN_KEYS), n=1)
                hint = f" (did you mean [{near[0]}]?)" if near else ""
                out.append(f"{path}: unknown table [{name}] is ignored{hint}")
            continue
        if not isinstance(value, Mapping):
            continue  # _table reports it
        for key in value:
            if key not in KNOWN_KEYS[name]:
                near = difflib.get_close_matches(key, sorted(KNOWN_KEYS[name]), n=1)
                hint = f" (did you mean {near[0]}?)" if near else ""
                out.append(f"{path}: unknown key [{name}] {key} is ignored{hint}")
    return out


def setup_from_dict(data: Mapping[str, Any], path: Path | str = "<setup>") -> Setup:
    """Build a :class:`Setup` from parsed TOML, validating every value; each table or key it
    does not read is a :class:`SetupWarning` (a file of other tools may carry more)."""
    for line in unknown_entries(data, path):
        warnings.warn(line, SetupWarning, stacklevel=2)
    cam_sec = _table(path, data, "camera", required=True)
    arm_sec = _table(path, data, "arm", required=True)
    start_sec = _table(path, data, "start", required=False)
    assert cam_sec is not None and arm_sec is not None  # required=True guarantees it
    camera = _camera(path, cam_sec)
    arm = _arm(arm_sec)
    start = _start(start_sec) if start_sec is not None else None
    if start is not None and start.elbow is not None and start.hand is not None:
        elbow = np.array(start.elbow)
        if np.linalg.norm(elbow - arm.shoulder_world) < 0.02:
            raise SetupError(
                f"{path}: [start] elbow must lie away from [arm] shoulder, got {list(start.elbow)}"
            )
        if np.linalg.norm(np.array(start.hand) - elbow) < 0.02:
            raise SetupError(
                f"{path}: [start] hand must lie away from [start] elbow (2 cm or more), "
                f"got {list(start.hand)}"
            )
    return Setup(camera, arm, start, Path(path) if isinstance(path, Path) else None)


def load_setup(path: str | Path) -> Setup:
    """Read and validate a setup file."""
    path = Path(path)
    if not path.is_file():
        raise SetupError(f"{path}: setup file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SetupError(f"{path}: not valid TOML ({' '.join(str(exc).split())})") from None
    return setup_from_dict(data, path)


def setup_to_dict(setup: Setup) -> dict[str, Any]:
    """The setup as TOML-ready data, in the layout of FORMATS.md."""
    cam = setup.camera
    dist = [float(v) for v in cam.distortion]
    if not any(dist[5:]):
        dist = dist[:5]
    camera: dict[str, Any] = {
        "width": cam.width,
        "height": cam.height,
        "fx": float(cam.fx),
        "fy": float(cam.fy),
        "cx": float(cam.cx),
        "cy": float(cam.cy),
        "distortion": dist,
        "position": [float(v) for v in cam.position],
        "rotation": [[float(v) for v in row] for row in cam.world2cam],
    }
    if cam.fps is not None:
        camera["fps"] = float(cam.fps)
    arm = setup.arm
    out: dict[str, Any] = {
        "camera": camera,
        "arm": {
            "side": arm.side,
            "shoulder": [float(v) for v in arm.shoulder],
            "upper_arm_length": arm.upper_arm_length,
            "forearm_length": arm.forearm_length,
            "hand_length": arm.hand_length,
            "upper_arm_diameter": [float(v) for v in arm.upper_arm_diameter],
            "forearm_diameter": [float(v) for v in arm.forearm_diameter],
        },
    }
    if setup.start is not None:
        start: dict[str, Any] = {"frame": setup.start.frame}
        if setup.start.elbow is not None and setup.start.hand is not None:
            start["elbow"] = [float(v) for v in setup.start.elbow]
            start["hand"] = [float(v) for v in setup.start.hand]
        out["start"] = start
    return out


def save_setup(setup: Setup, path: str | Path) -> None:
    """Write ``setup`` as a TOML setup file."""
    import tomli_w

    Path(path).write_text(tomli_w.dumps(setup_to_dict(setup)), encoding="utf-8")


def paper_camera(
    *,
    distance_m: float = 1.3,
    tilt_deg: float = 30.0,
    hfov_deg: float = 65.0,
    width: int = 640,
    height: int = 480,
    distortion: tuple[float, ...] = (-0.12, 0.03, 0.0, 0.0, 0.0),
    azimuth_deg: float = 0.0,
    target_world: tuple[float, float, float] = (0.0, 0.0, 0.0),
    fps: float | None = 30.0,
) -> Camera:
    """The camera of the paper's Fig. 6: ``distance_m`` from the shoulder, looking down ``tilt_deg``.

    ``azimuth_deg`` swings the camera about the vertical through the target (0 = in front, on +x).
    """
    tilt = math.radians(tilt_deg)
    az = math.radians(azimuth_deg)
    target = np.asarray(target_world, dtype=float)
    horizontal = np.array([math.cos(az), math.sin(az), 0.0])
    position = target + distance_m * (math.cos(tilt) * horizontal + np.array([0.0, 0.0, math.sin(tilt)]))
    rot = world2cam_from_look_at(position, target)
    fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return Camera(
        width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0, np.array(distortion), rot, position, fps
    )
