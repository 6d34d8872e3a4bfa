"""Track and truth CSV files (../shared/FORMATS.md)."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.tracking.result import FrameResult

JOINT_COLUMNS = tuple(f"{j}_{a}" for j in ("elbow", "wrist", "hand") for a in "xyz")
TRACK_COLUMNS = ("frame", "time_s", "status", *JOINT_COLUMNS)
TRUTH_COLUMNS = ("frame", "time_s", *JOINT_COLUMNS)
#: Columns the tracker adds after the fixed ones.
EXTRA_COLUMNS = (
    "upper_azimuth",
    "upper_elevation",
    "fore_azimuth",
    "fore_elevation",
    "elbow_flexion",
    "vel_upper_a",
    "vel_upper_b",
    "vel_fore_a",
    "vel_fore_b",
    "hand_std_x",
    "hand_std_y",
    "hand_std_z",
    "nis",
    "frame_ms",
)


def _fmt(value: float | None, digits: int = 6) -> str:
    if value is None or not math.isfinite(value):
        return ""
    return f"{value:.{digits}f}"


class TrackWriter:
    """Writes a track CSV row by row, flushing each so nothing is lost if the run ends."""

    def __init__(self, stream: IO[str]):
        self._stream = stream
        self._writer = csv.writer(stream, lineterminator="\n")
        self._writer.writerow(TRACK_COLUMNS + EXTRA_COLUMNS)

    def write(self, result: FrameResult) -> None:
        def vals(v: NDArray[np.float64] | None, n: int) -> list[str]:
            return [""] * n if v is None else [_fmt(float(x)) for x in v]

        row = [str(result.frame), _fmt(result.time_s), result.status]
        row += vals(result.elbow_world, 3) + vals(result.wrist_world, 3) + vals(result.hand_world, 3)
        row += vals(result.angles, 5) + vals(result.velocities, 4) + vals(result.hand_std_world, 3)
        row += [_fmt(result.nis, 4), _fmt(sum(result.stage_ms.values()) if result.stage_ms else None, 3)]
        self._writer.writerow(row)
        self._stream.flush()


@dataclass(frozen=True, eq=False)
class Table:
    """A CSV read into columns: numeric columns as float arrays (NaN where empty)."""

    columns: dict[str, NDArray[np.float64]]
    text: dict[str, list[str]]
    path: Path

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def joint(self, name: str) -> NDArray[np.float64]:
        """(N, 3) positions of ``elbow``, ``wrist`` or ``hand``."""
        return np.stack([self.columns[f"{name}_{a}"] for a in "xyz"], axis=1)

    def has(self, name: str) -> bool:
        return name in self.columns or name in self.text


def read_table(path: str | Path, *, required: Sequence[str] = ("frame", *JOINT_COLUMNS)) -> Table:
    """Read a track or truth CSV.

    Raises
    ------
    UserError
        If the file is missing or lacks a required column.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: file not found")
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise UserError(f"{path}: empty file, expected a header row") from None
        rows = list(reader)
    missing = [c for c in required if c not in header]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)}")
    numeric: dict[str, NDArray[np.float64]] = {}
    text: dict[str, list[str]] = {}
    for k, name in enumerate(header):
        raw = [row[k] if k < len(row) else "" for row in rows]
        if name == "status":
            text[name] = raw
            continue
        try:
            numeric[name] = np.array([float(v) if v.strip() else np.nan for v in raw], dtype=float)
        except ValueError:
            text[name] = raw
    return Table(numeric, text, path)


def write_truth(
    path: str | Path,
    frames: Iterable[
        tuple[int, float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int | None]
    ],
) -> None:
    """Write a truth CSV from (frame, time_s, elbow, wrist, hand, mark) tuples (mark may be None)."""
    rows = list(frames)
    with_mark = any(r[5] is not None for r in rows)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(TRUTH_COLUMNS + (("mark",) if with_mark else ()))
        for frame, t, elbow, wrist, hand, mark in rows:
            row = [str(frame), _fmt(t)] + [_fmt(float(v)) for v in (*elbow, *wrist, *hand)]
            if with_mark:
                row.append(str(-1 if mark is None else mark))
            w.writerow(row)
