"""Synthetic sequences with ground truth: the options, the lazy sequence and the folder writer.

A sequence is ``background_frames`` of the empty room, then the person holding the start
pose for ``hold_s``, then ``seconds`` of motion. Truth has a row for every frame; before the
motion it holds the start pose, which is always the motion's pose at t = 0 (the setup's
``[start]`` pose too). Times in the options (``cut_at``, ``leave_at``) are seconds after the
motion starts, like ``seconds``. ``bvh_fps`` overrides a BVH file's frame rate (Hz).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.io.setup import Setup, StartPose, paper_camera, save_setup
from armtrack.io.track_csv import write_truth
from armtrack.synth.bvh import BvhClip, load_bvh
from armtrack.synth.motion import (
    ArmStates,
    CutMotion,
    LeaveMotion,
    Motion,
    calibration_motion,
    idle_arm_motion,
    joints_from_states,
    mocap_motion,
    out_of_view_pose,
    random_pose,
    reach_duration_s,
    reach_motion,
    repeat_motion,
    wave_motion,
)
from armtrack.synth.render import ArmPose3d, OtherArm3d, Renderer, RenderOptions
from armtrack.synth.scene import OTHER_ARM_LENGTHS, drawn_look, other_shoulder

FloatArray = NDArray[np.float64]

MOTIONS = ("reach", "repeat", "wave", "mocap", "calibrate")
OTHER_ARM = ("still", "moving")
SLEEVES = ("short", "long")


@dataclass(frozen=True)
class SynthOptions:
    """Everything that defines a synthetic sequence (times in seconds, angles in degrees)."""

    motion: str = "reach"
    seconds: float = 10.0
    speed: float = 1.0
    seed: int = 0
    fps: float = 30.0
    width: int = 640
    height: int = 480
    bvh: str | Path | None = None
    bvh_fps: float | None = None
    start_time: float = 0.0
    shadows: bool = True
    noise: float = 2.0
    flicker: float = 0.01
    #: Auto exposure and auto white balance reacting to the person: once the empty scene's frames
    #: are over, the frames' gain rises over a second by up to this share (0.2: 20 % brighter),
    #: and red's gain rises and blue's falls by up to this share (a warmer white balance), then
    #: both sway slowly (:meth:`Sequence.camera_gains`).
    exposure_drift: float = 0.0
    white_balance_drift: float = 0.0
    motion_blur: int = 0
    jpeg_quality: int | None = None
    background_frames: int = 40
    hold_s: float = 1.0
    cut_at: float | None = None
    leave_at: float | None = None
    camera_distance: float = 1.3
    camera_tilt_deg: float = 30.0
    hfov_deg: float = 65.0
    camera_azimuth_deg: float = 0.0
    side: str = "right"
    wrist_bend_deg: float = 12.0
    exposure: float = 0.5
    #: ``still``: the other arm hangs at the side; ``moving``: it moves (a mocap clip's own other
    #: arm; for the other motions a slow sway and bend at the elbow).
    other_arm: str = "still"
    #: ``short``: bare forearms; ``long``: sleeves to the wrists, of the shirt's colour.
    sleeves: str = "short"
    #: The scene's colours and light: 0, the default scene (every figure's); N > 0, the
    #: person's, the walls' and the light drawn from N (``synth.scene.drawn_look``), as
    #: another renderer or a real room might have them; -1, drawn from ``seed + 1``.
    look: int = 0
    arm: ArmShape | None = None

    def validate(self) -> None:
        """Raise UserError with one line for the first bad value."""
        if self.motion not in MOTIONS:
            raise UserError(f"synth: motion must be one of {', '.join(MOTIONS)}, got {self.motion!r}")
        if self.motion == "mocap" and self.bvh is None:
            raise UserError("synth: motion 'mocap' needs a BVH file (--bvh FILE)")
        # (the option as the user names it, its value, whether it is good, what it must be)
        checks = [
            ("--seconds", self.seconds, self.seconds > 0, "positive"),
            ("--speed", self.speed, self.speed > 0, "positive"),
            ("--fps", self.fps, self.fps > 0, "positive"),
            ("--width", self.width, self.width >= 16, "at least 16"),
            ("--height", self.height, self.height >= 16, "at least 16"),
            ("--noise", self.noise, self.noise >= 0, "0 or more"),
            ("--flicker", self.flicker, 0 <= self.flicker < 0.5, "from 0 to below 0.5"),
            ("--exposure-drift", self.exposure_drift, -0.5 < self.exposure_drift < 1, "above -0.5, below 1"),
            (
                "--white-balance-drift",
                self.white_balance_drift,
                -0.5 < self.white_balance_drift < 0.5,
                "above -0.5, below 0.5",
            ),
            ("--motion-blur", self.motion_blur, self.motion_blur >= 0, "0 or more"),
            ("--background-frames", self.background_frames, self.background_frames >= 0, "0 or more"),
            ("--hold", self.hold_s, self.hold_s >= 0, "0 or more"),
            ("--camera-distance", self.camera_distance, self.camera_distance > 0.3, "more than 0.3 (m)"),
            ("--hfov", self.hfov_deg, 10 < self.hfov_deg < 150, "between 10 and 150 (degrees)"),
            ("--wrist-bend", self.wrist_bend_deg, 0 <= self.wrist_bend_deg <= 60, "from 0 to 60 (degrees)"),
            ("exposure", self.exposure, 0 < self.exposure <= 1, "above 0 and at most 1"),  # API only: no flag
            ("--look", self.look, self.look >= -1, "-1 (a drawn look) or more"),
        ]
        for name, value, ok, allowed in checks:
            if not ok:
                raise UserError(f"synth: {name} must be {allowed}, got {value}")
        if self.bvh_fps is not None and not (math.isfinite(self.bvh_fps) and self.bvh_fps > 0):
            raise UserError(f"synth: bvh_fps out of range, got {self.bvh_fps}")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise UserError(f"synth: --jpeg must be from 1 to 100, got {self.jpeg_quality}")
        if self.other_arm not in OTHER_ARM:
            raise UserError(f"synth: other_arm must be one of {', '.join(OTHER_ARM)}, got {self.other_arm!r}")
        if self.sleeves not in SLEEVES:
            raise UserError(f"synth: sleeves must be one of {', '.join(SLEEVES)}, got {self.sleeves!r}")
        if self.side not in ("right", "left"):
            raise UserError(f"synth: side must be 'right' or 'left', got {self.side!r}")
        for name, at in (("cut_at", self.cut_at), ("leave_at", self.leave_at)):
            if at is not None and not 0 < at < self.seconds:
                raise UserError(
                    f"synth: {name} must be within the motion (0, {self.seconds}) s after the hold, got {at}"
                )


@dataclass(frozen=True, eq=False)
class Truth:
    """Ground truth per frame: (N,) frame, time_s, mark; (N, 3) elbow, wrist, hand (world, metres)."""

    frame: NDArray[np.int64]
    time_s: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    hand: FloatArray
    mark: NDArray[np.int64]
    hand_dir: FloatArray = field(repr=False)

    def __len__(self) -> int:
        return len(self.frame)


def build_motion(opts: SynthOptions, shape: ArmShape, camera: Camera, clip: BvhClip | None) -> Motion:
    """The motion of ``opts`` with its events, seeded by ``opts.seed``; a mocap motion plays
    ``clip``, the one ``opts.bvh`` names (:func:`load_clip`)."""
    rng = np.random.default_rng([opts.seed, 1])
    bend = math.radians(opts.wrist_bend_deg)
    motion: Motion
    if opts.motion == "reach":
        motion = reach_motion(shape, camera, rng, seconds=opts.seconds, speed=opts.speed, max_bend_rad=bend)
    elif opts.motion == "repeat":
        motion = repeat_motion(shape, rng, seconds=opts.seconds, speed=opts.speed)
    elif opts.motion == "calibrate":
        motion = calibration_motion(shape, rng, speed=opts.speed)
    elif opts.motion == "wave":
        motion = wave_motion(shape, speed=opts.speed, max_bend_rad=bend, rng=rng)
    else:
        assert clip is not None, "a mocap motion needs its clip"
        motion = mocap_motion(clip, shape, speed=opts.speed, start_time_s=opts.start_time, max_bend_rad=bend)
    ev_rng = np.random.default_rng([opts.seed, 2])
    if opts.cut_at is not None:
        here = joints_from_states(shape, motion.states(np.array([opts.cut_at]))).hand[0]
        pose = random_pose(shape, camera, ev_rng, away_from=here, max_bend_rad=bend)
        back = reach_duration_s(0.4) / opts.speed
        motion = CutMotion(motion, pose, opts.cut_at, back)
    if opts.leave_at is not None:
        pose = out_of_view_pose(shape, camera)
        move = reach_duration_s(0.5) / opts.speed
        motion = LeaveMotion(motion, pose, opts.leave_at, move, away_s=1.0)
    return motion


def load_clip(opts: SynthOptions) -> BvhClip | None:
    """The BVH clip of a mocap motion (None for the other motions), read once for both arms."""
    if opts.motion != "mocap":
        return None
    assert opts.bvh is not None
    return load_bvh(opts.bvh, fps=opts.bvh_fps)


def build_other_motion(opts: SynthOptions, shape: ArmShape, clip: BvhClip | None) -> Motion | None:
    """The other arm's motion where it moves (None: it hangs still), seeded by ``opts.seed``; a
    mocap motion plays the other arm of ``clip`` (:func:`load_clip`)."""
    if opts.other_arm == "still":
        return None
    if opts.motion == "mocap":
        assert clip is not None, "a mocap motion needs its clip"
        other = ArmShape(side="left" if shape.side == "right" else "right")
        bend = math.radians(opts.wrist_bend_deg)
        return mocap_motion(clip, other, speed=opts.speed, start_time_s=opts.start_time, max_bend_rad=bend)
    return idle_arm_motion(shape.side_sign, speed=opts.speed, rng=np.random.default_rng([opts.seed, 4]))


class Sequence:
    """A synthetic sequence: setup and truth at once, frames rendered lazily and deterministically."""

    def __init__(self, opts: SynthOptions):
        opts.validate()
        self.opts = opts
        shape = opts.arm if opts.arm is not None else ArmShape(side=opts.side)
        camera = paper_camera(
            distance_m=opts.camera_distance,
            tilt_deg=opts.camera_tilt_deg,
            hfov_deg=opts.hfov_deg,
            width=opts.width,
            height=opts.height,
            azimuth_deg=opts.camera_azimuth_deg,
            target_world=tuple(float(v) for v in shape.shoulder_world),  # type: ignore[arg-type]
            fps=opts.fps,
        )
        clip = load_clip(opts)
        self.motion = build_motion(opts, shape, camera, clip)
        self.other_motion = build_other_motion(opts, shape, clip)
        self.n_background = opts.background_frames
        self.n_hold = int(round(opts.hold_s * opts.fps))
        self.n_motion = int(round(opts.seconds * opts.fps))
        self.motion_start_frame = self.n_background + self.n_hold
        n = self.motion_start_frame + self.n_motion
        frames = np.arange(n, dtype=np.int64)
        states = self._states(self._motion_time(frames.astype(float)))
        joints = joints_from_states(shape, states)
        mark = np.where(frames >= self.motion_start_frame, states.mark, -1).astype(np.int64)
        self.truth = Truth(
            frames, frames / opts.fps, joints.elbow, joints.wrist, joints.hand, mark, states.hand_dir
        )
        k = self.n_background
        start = StartPose(
            frame=k,
            elbow=tuple(float(v) for v in joints.elbow[k if k < n else 0]),  # type: ignore[arg-type]
            hand=tuple(float(v) for v in joints.hand[k if k < n else 0]),  # type: ignore[arg-type]
        )
        self.setup = Setup(camera, shape, start)
        self._renderer: Renderer | None = None

    def __len__(self) -> int:
        return len(self.truth)

    def _motion_time(self, frame: FloatArray) -> FloatArray:
        out: FloatArray = (frame - self.motion_start_frame) / self.opts.fps
        return out

    def _states(self, t_motion: FloatArray) -> ArmStates:
        # the held start pose is the motion's own pose at t = 0, so the handover cannot jump
        states = self.motion.states(np.maximum(t_motion, 0.0))
        mark = np.where(t_motion < 0, -1, states.mark).astype(np.int64)
        return ArmStates(states.upper_dir, states.fore_dir, states.hand_dir, mark)

    @property
    def renderer(self) -> Renderer:
        if self._renderer is None:
            o = self.opts
            options = RenderOptions(
                shadows=o.shadows, noise=o.noise, flicker=o.flicker, jpeg_quality=o.jpeg_quality
            )
            self._renderer = Renderer(
                self.setup.camera,
                self.setup.arm,
                options,
                other_arm_moves=self.other_motion is not None,
                long_sleeves=o.sleeves == "long",
                look=drawn_look(o.seed + 1 if o.look == -1 else o.look),
            )
        return self._renderer

    def poses(self, i: int) -> list[ArmPose3d] | None:
        """The arm poses averaged into frame ``i`` (one without motion blur); None for an empty frame."""
        if i < self.n_background:
            return None
        n_sub = max(int(self.opts.motion_blur), 1)
        if n_sub == 1:
            offsets = np.zeros(1)
        else:
            offsets = ((np.arange(n_sub) + 0.5) / n_sub - 0.5) * self.opts.exposure
        t = self._motion_time(i + offsets)
        states = self._states(t)
        joints = joints_from_states(self.setup.arm, states)
        others: list[OtherArm3d | None] = [None] * len(t)
        if self.other_motion is not None:
            o = self.other_motion.states(np.maximum(t, 0.0))
            lu, lf = OTHER_ARM_LENGTHS
            elbow = other_shoulder(self.setup.arm)[None, :] + lu * o.upper_dir
            wrist = elbow + lf * o.fore_dir
            others = [OtherArm3d(elbow[k], wrist[k], o.hand_dir[k]) for k in range(len(t))]
        return [
            ArmPose3d(joints.elbow[k], joints.wrist[k], states.hand_dir[k], others[k]) for k in range(len(t))
        ]

    def render(self, i: int) -> NDArray[np.uint8]:
        """Frame ``i`` as (H, W, 3) uint8 BGR; the same seed and index always give the same pixels."""
        if not 0 <= i < len(self):
            raise IndexError(f"frame {i} outside 0..{len(self) - 1}")
        rng = np.random.default_rng([self.opts.seed, 3, i])
        renderer = self.renderer
        return renderer.finish(renderer.radiance(self.poses(i)), rng, self.camera_gains(i))

    def camera_gains(self, i: int) -> tuple[float, float, float] | None:
        """The camera's gains of B, G, R at frame ``i`` from ``exposure_drift`` and
        ``white_balance_drift`` (None without them): 1 over the empty scene's frames; from the
        first frame with the person, each drift eased in over a second, then swaying between 70
        and 100 % of its amount (periods of 6 and 9 s)."""
        o = self.opts
        if o.exposure_drift == 0 and o.white_balance_drift == 0:
            return None
        t = max(i - self.n_background, 0) / o.fps
        ease = 0.5 * (1.0 - math.cos(math.pi * min(t, 1.0)))
        exposure = 1.0 + o.exposure_drift * ease * (0.85 + 0.15 * math.sin(2 * math.pi * t / 6.0))
        warm = o.white_balance_drift * ease * (0.85 + 0.15 * math.sin(2 * math.pi * t / 9.0 + 1.0))
        return exposure * (1.0 - warm), exposure, exposure * (1.0 + warm)

    def frames(self) -> Iterator[NDArray[np.uint8]]:
        for i in range(len(self)):
            yield self.render(i)


def make_sequence(opts: SynthOptions) -> Sequence:
    """Build a sequence (setup and truth; rendering happens on demand)."""
    return Sequence(opts)


#: The sequence a rendering worker process renders from (``rendered_in_parallel``).
_worker_sequence: Sequence | None = None


def _start_worker(opts: SynthOptions) -> None:
    global _worker_sequence
    cv2.setNumThreads(1)  # one process per core already, as in eval.sweep's workers
    _worker_sequence = Sequence(opts)


def _render_in_worker(i: int) -> NDArray[np.uint8]:
    assert _worker_sequence is not None, "started by _start_worker"
    return _worker_sequence.render(i)


def rendered_in_parallel(seq: Sequence, workers: int, *, ahead: int = 32) -> Iterator[NDArray[np.uint8]]:
    """The frames of ``seq``, in order, rendered by ``workers`` processes, each from a sequence of
    the same options (each frame's pixels depend on them and its index alone, so they are those of
    :meth:`Sequence.render`),
    at most ``ahead`` frames ahead of the consumer, so that memory stays bounded while it is busy
    (the tracker compiling its kernels on a first run). Spawned, not forked: the caller may hold
    threads (OpenCV's, numba's)."""
    from collections import deque
    from concurrent.futures import Future, ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(
        max_workers=max(int(workers), 1),
        mp_context=get_context("spawn"),
        initializer=_start_worker,
        initargs=(seq.opts,),
    ) as pool:
        pending: deque[Future[NDArray[np.uint8]]] = deque()
        for i in range(len(seq)):
            pending.append(pool.submit(_render_in_worker, i))
            if len(pending) >= ahead:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def write_sequence(
    seq: Sequence, out_dir: str | Path, *, video: bool = True, frames: bool = True, progress: bool = True
) -> Path:
    """Write the FORMATS.md folder: ``video.mp4``, ``frames/NNNNNN.png``, ``setup.toml``, ``truth.csv``.

    An earlier sequence in the folder is replaced whole: its frames and its video go first, even
    those this one does not write (``video`` or ``frames`` False), so that none of them is read
    with this sequence's truth. Other files are left alone.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"synth: {out} is a file, not a folder to write the sequence into")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"synth: cannot make the folder {out}: {exc.strerror}") from None
    frames_dir = out / "frames"
    stale = sorted(frames_dir.glob("[0-9]" * 6 + ".png")) if frames_dir.is_dir() else []
    for path in [*stale, out / "video.mp4"]:
        path.unlink(missing_ok=True)
    if frames_dir.is_dir() and not any(frames_dir.iterdir()):
        frames_dir.rmdir()  # an empty frames/ would be read before the video (``sequence_media``)
    save_setup(seq.setup, out / "setup.toml")
    tr = seq.truth
    write_truth(
        out / "truth.csv",
        (
            (
                int(tr.frame[i]),
                float(tr.time_s[i]),
                tr.elbow[i],
                tr.wrist[i],
                tr.hand[i],
                int(tr.mark[i]) if seq.opts.motion == "repeat" else None,
            )
            for i in range(len(tr))
        ),
    )
    cam = seq.setup.camera
    writer = None
    if video:
        fourcc = cv2.VideoWriter.fourcc(*"mp4v")
        writer = cv2.VideoWriter(str(out / "video.mp4"), fourcc, float(seq.opts.fps), (cam.width, cam.height))
        if not writer.isOpened():
            raise UserError(f"{out / 'video.mp4'}: OpenCV cannot write MP4 (mp4v) video here")
    if frames:
        (out / "frames").mkdir(exist_ok=True)
    indices: Iterator[int] | range = range(len(seq))
    if progress:
        from tqdm import tqdm

        indices = iter(tqdm(range(len(seq)), desc="synth", unit="frame"))
    try:
        for i in indices:
            img = seq.render(i)
            if writer is not None:
                writer.write(img)
            if frames:
                cv2.imwrite(str(out / "frames" / f"{i:06d}.png"), img)
    finally:
        if writer is not None:
            writer.release()
    return out
