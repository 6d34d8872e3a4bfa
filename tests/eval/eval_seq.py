"""A small synthetic sequence with marks, and a track writer, for the evaluation tests."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armtrack.geometry.arm import ArmShape
from armtrack.io.setup import Setup, StartPose, paper_camera, save_setup
from armtrack.io.track_csv import TrackWriter, read_table, write_truth
from armtrack.tracking.result import FrameResult

FPS = 30.0
START = 10
ROUNDS = 4
MOVE = 15  # frames moving between marks
HOLD = 30  # frames held at a mark
MARKS_WORLD = np.array([[0.45, -0.15, -0.30], [0.40, -0.35, -0.10], [0.50, 0.00, -0.20], [0.35, -0.20, 0.05]])


@dataclass
class Seq:
    dir: Path
    setup: Setup
    frame: np.ndarray  # (N,) all frames of the source
    time_s: np.ndarray  # (N,)
    elbow: np.ndarray  # (N, 3) as written to truth.csv (read back)
    wrist: np.ndarray
    hand: np.ndarray
    mark: np.ndarray  # (N,)
    round_of: np.ndarray  # (N,) round index of each frame (-1 before the start)

    def write_track(
        self,
        path: Path,
        hand: np.ndarray,
        *,
        elbow: np.ndarray | None = None,
        status: list[str] | None = None,
        first: int = START,
        hand_std: np.ndarray | None = None,
    ) -> Path:
        """A track CSV from ``first`` on; NaN rows are written as empty values; ``hand_std``
        (N, 3) fills the hand tip's standard deviations."""
        elbow = self.elbow if elbow is None else elbow
        with path.open("w", newline="", encoding="utf-8") as fh:
            writer = TrackWriter(fh)
            for i in range(first, len(self.frame)):
                known = bool(np.all(np.isfinite(hand[i])))
                writer.write(
                    FrameResult(
                        frame=int(self.frame[i]),
                        time_s=float(self.time_s[i]),
                        status="tracking" if status is None else status[i],
                        elbow_world=elbow[i] if known else None,
                        wrist_world=self.wrist[i] if known else None,
                        hand_world=hand[i] if known else None,
                        hand_std_world=hand_std[i] if known and hand_std is not None else None,
                    )
                )
        return path


def _trajectory() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    hands = [np.repeat(MARKS_WORLD[:1], START, axis=0)]
    marks = [np.full(START, -1)]
    rounds = [np.full(START, -1)]
    previous = MARKS_WORLD[0]
    for r in range(ROUNDS):
        for k in range(len(MARKS_WORLD)):
            s = np.linspace(0.0, 1.0, MOVE, endpoint=False)[:, None]
            hands.append(previous + s * (MARKS_WORLD[k] - previous))
            hands.append(np.repeat(MARKS_WORLD[k : k + 1], HOLD, axis=0))
            marks += [np.full(MOVE, -1), np.full(HOLD, k)]
            rounds += [np.full(MOVE + HOLD, r)]
            previous = MARKS_WORLD[k]
    return np.concatenate(hands), np.concatenate(marks), np.concatenate(rounds)


def make_seq(tmp_path: Path) -> Seq:
    shape = ArmShape()
    setup = Setup(paper_camera(fps=FPS), shape, StartPose(START))
    hand, mark, round_of = _trajectory()
    n = len(hand)
    elbow = np.tile([0.05, -0.15, -0.28], (n, 1)) + 0.1 * (hand - MARKS_WORLD[0])
    wrist = elbow + (hand - elbow) * shape.forearm_length / shape.hand_reach
    frame = np.arange(n)
    time_s = frame / FPS
    d = tmp_path / "seq"
    d.mkdir()
    save_setup(setup, d / "setup.toml")
    write_truth(
        d / "truth.csv",
        [(int(f), float(f / FPS), elbow[f], wrist[f], hand[f], int(mark[f])) for f in frame],
    )
    table = read_table(d / "truth.csv")
    elbow, wrist, hand = table.joint("elbow"), table.joint("wrist"), table.joint("hand")
    return Seq(d, setup, frame, time_s, elbow, wrist, hand, mark, round_of)
