"""Arm motions for the synthetic world: reaches, the repeatability protocol, waving, mocap.

A motion gives the arm's state at any time ``t_s`` (seconds since the motion starts, after
the held start pose): the unit directions of the upper arm, the forearm and the hand in
the world frame (FORMATS.md: x toward the camera, y to the person's left, z up), and the
index of the marked place the hand is held at (-1 while moving). Positions follow from the
arm's lengths, so every motion keeps the setup's limb lengths exactly.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.synth.bvh import BvhClip, bind_pose_frames, forward_kinematics

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Largest elbow flexion a motion may reach (0 = straight arm), radians.
MAX_FLEXION_RAD = math.radians(150.0)
#: Reaches are planned with at most this flexion, leaving room for the swivel, radians.
PLAN_FLEXION_RAD = math.radians(135.0)


# ---------------------------------------------------------------------------- states
@dataclass(frozen=True, eq=False)
class ArmStates:
    """Arm states at M times; each direction is (M, 3) unit, world frame; ``mark`` (M,)."""

    upper_dir: FloatArray
    fore_dir: FloatArray
    hand_dir: FloatArray
    mark: IntArray

    def __len__(self) -> int:
        return len(self.upper_dir)

    def take(self, idx: NDArray[np.int64] | NDArray[np.bool_]) -> ArmStates:
        return ArmStates(self.upper_dir[idx], self.fore_dir[idx], self.hand_dir[idx], self.mark[idx])

    @staticmethod
    def repeat(single: ArmStates, m: int) -> ArmStates:
        return ArmStates(
            np.repeat(single.upper_dir[:1], m, axis=0),
            np.repeat(single.fore_dir[:1], m, axis=0),
            np.repeat(single.hand_dir[:1], m, axis=0),
            np.repeat(single.mark[:1], m),
        )


@dataclass(frozen=True, eq=False)
class Joints:
    """Joint centres in the world frame, metres: each (M, 3)."""

    elbow: FloatArray
    wrist: FloatArray
    hand: FloatArray


def joints_from_states(shape: ArmShape, states: ArmStates) -> Joints:
    """Elbow, wrist and hand-tip positions of ``states`` on the arm's lengths."""
    elbow = shape.shoulder_world + shape.upper_arm_length * states.upper_dir
    wrist = elbow + shape.forearm_length * states.fore_dir
    hand = wrist + shape.hand_length * states.hand_dir
    return Joints(elbow, wrist, hand)


def _unit(v: FloatArray) -> FloatArray:
    out: FloatArray = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    return out


def slerp(a: FloatArray, b: FloatArray, w: FloatArray) -> FloatArray:
    """Spherical interpolation of unit directions (M, 3) by weights (M,) in [0, 1]."""
    a = np.broadcast_to(a, np.broadcast_shapes(np.shape(a), np.shape(b)))
    b = np.broadcast_to(b, a.shape)
    w = np.asarray(w, dtype=float)[..., None]
    cos = np.clip(np.sum(a * b, axis=-1, keepdims=True), -1.0, 1.0)
    ang = np.arccos(cos)
    sin = np.sin(ang)
    small = sin < 1e-6
    safe = np.where(small, 1.0, sin)
    wa = np.where(small, 1.0 - w, np.sin((1.0 - w) * ang) / safe)
    wb = np.where(small, w, np.sin(w * ang) / safe)
    return _unit(wa * a + wb * b)


def blend_states(a: ArmStates, b: ArmStates, w: FloatArray, *, mark_threshold: float = 1e-9) -> ArmStates:
    """Per-sample slerp from ``a`` (w=0) to ``b`` (w=1); marks survive only where w is 0 or 1."""
    w = np.asarray(w, dtype=float)
    mark = np.where(w <= mark_threshold, a.mark, np.where(w >= 1.0 - mark_threshold, b.mark, -1))
    return ArmStates(
        slerp(a.upper_dir, b.upper_dir, w),
        slerp(a.fore_dir, b.fore_dir, w),
        slerp(a.hand_dir, b.hand_dir, w),
        mark.astype(np.int64),
    )


def minimum_jerk(s: FloatArray) -> FloatArray:
    """The minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 of normalised time s (clipped to [0, 1])."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    out: FloatArray = s**3 * (10.0 + s * (-15.0 + 6.0 * s))
    return out


def reach_duration_s(distance_m: float) -> float:
    """Natural duration of a point-to-point reach of the hand over ``distance_m`` (0.45 s + 0.5 s/m)."""
    return 0.45 + 0.5 * float(distance_m)


# ---------------------------------------------------------------------------- the arm's hand
def palm_normals(upper_dir: FloatArray, fore_dir: FloatArray, side_sign: float) -> FloatArray:
    """(M, 3) unit palm normals, perpendicular to the forearm.

    A relaxed forearm is half pronated: the palm faces the elbow's hinge axis, turned toward
    the body (medial, ``-side_sign`` along y) when the arm is straight and the hinge is undefined.
    """
    medial = np.array([0.0, -side_sign, 0.0])
    hinge = np.cross(upper_dir, fore_dir) * side_sign
    raw = hinge + 0.3 * medial
    raw = raw - np.sum(raw * fore_dir, axis=-1, keepdims=True) * fore_dir
    norm = np.linalg.norm(raw, axis=-1, keepdims=True)
    fallback = np.cross(fore_dir, np.array([0.0, 0.0, 1.0]))
    return _unit(np.where(norm > 1e-6, raw, fallback))


def bent_hand(
    upper_dir: FloatArray, fore_dir: FloatArray, bend_rad: FloatArray, side_sign: float
) -> FloatArray:
    """Hand directions for a wrist flexion of ``bend_rad`` (M,) toward the palm (0 = straight)."""
    palm = palm_normals(upper_dir, fore_dir, side_sign)
    b = np.asarray(bend_rad, dtype=float)[..., None]
    return _unit(np.cos(b) * fore_dir + np.sin(b) * palm)


def limit_flexion(
    upper_dir: FloatArray, fore_dir: FloatArray, max_rad: float = MAX_FLEXION_RAD
) -> FloatArray:
    """Forearm directions turned toward the upper arm where the elbow would flex beyond ``max_rad``."""
    cos = np.clip(np.sum(upper_dir * fore_dir, axis=-1), -1.0, 1.0)
    flex = np.arccos(cos)
    over = flex > max_rad
    if not np.any(over):
        return fore_dir
    # rotate in the plane of the two segments to exactly max_rad; a forearm folded right back onto
    # the upper arm has no such plane, so bend it forward/back (perpendicular to the body's left axis)
    perp = fore_dir - cos[:, None] * upper_dir
    fallback = np.cross(upper_dir, np.array([0.0, 1.0, 0.0]))
    fallback = np.where(
        np.linalg.norm(fallback, axis=1, keepdims=True) > 1e-6, fallback, np.array([1.0, 0.0, 0.0])
    )
    perp = _unit(np.where(np.linalg.norm(perp, axis=1, keepdims=True) > 1e-6, perp, fallback))
    fixed = math.cos(max_rad) * upper_dir + math.sin(max_rad) * perp
    return np.where(over[:, None], fixed, fore_dir)


def limit_bend(fore_dir: FloatArray, hand_dir: FloatArray, max_rad: float) -> FloatArray:
    """Hand directions limited to ``max_rad`` from the forearm (0 makes the hand straight)."""
    cos = np.clip(np.sum(fore_dir * hand_dir, axis=-1), -1.0, 1.0)
    ang = np.arccos(cos)
    w = np.where(ang > max_rad, max_rad / np.maximum(ang, 1e-12), 1.0)
    return slerp(fore_dir, hand_dir, w)


# ---------------------------------------------------------------------------- inverse kinematics
def elbow_reference(side_sign: float) -> FloatArray:
    """Where a relaxed elbow points: down, a little back and out to the side (unit, world)."""
    return _unit(np.array([-0.2, 0.5 * side_sign, -1.0]))


def solve_arm(
    shape: ArmShape, wrist_rel: FloatArray, swivel_rad: FloatArray, bend_rad: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Upper-arm, forearm and hand directions putting the wrist at ``wrist_rel``.

    Parameters
    ----------
    wrist_rel : (M, 3) array
        Wrist centre relative to the shoulder, metres (clamped to the reachable shell).
    swivel_rad : (M,) array
        Rotation of the elbow about the shoulder-wrist axis away from :func:`elbow_reference`.
    bend_rad : (M,) array
        Wrist flexion toward the palm.

    Returns
    -------
    upper_dir, fore_dir, hand_dir : (M, 3) arrays
    """
    l1, l2 = shape.upper_arm_length, shape.forearm_length
    wrist_rel = np.atleast_2d(wrist_rel)
    d = np.linalg.norm(wrist_rel, axis=1)
    d_min = math.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * math.cos(MAX_FLEXION_RAD)) + 1e-6
    d_max = l1 + l2 - 1e-6
    d_c = np.clip(d, d_min, d_max)
    n = _unit(wrist_rel)
    cos_a = (l1 * l1 + d_c * d_c - l2 * l2) / (2 * l1 * d_c)
    sin_a = np.sqrt(np.clip(1.0 - cos_a * cos_a, 0.0, 1.0))
    ref = elbow_reference(shape.side_sign)
    a = ref - np.sum(ref * n, axis=1, keepdims=True) * n
    a = _unit(np.where(np.linalg.norm(a, axis=1, keepdims=True) > 1e-6, a, np.array([1.0, 0.0, 0.0])))
    b = np.cross(n, a) * (-shape.side_sign)
    sw = np.asarray(swivel_rad, dtype=float)[:, None]
    e = np.cos(sw) * a + np.sin(sw) * b
    upper = _unit(cos_a[:, None] * n + sin_a[:, None] * e)
    elbow = l1 * upper
    fore = _unit(n * d_c[:, None] - elbow)
    hand = bent_hand(upper, fore, np.asarray(bend_rad, dtype=float), shape.side_sign)
    return upper, fore, hand


# ---------------------------------------------------------------------------- body and view checks
@dataclass(frozen=True)
class BodyBounds:
    """Ellipsoids (centre, semi-axes; world-aligned) the arm must stay out of, relative to the shoulder."""

    centres: tuple[tuple[float, float, float], ...]
    semi: tuple[tuple[float, float, float], ...]

    @staticmethod
    def for_side(side_sign: float) -> BodyBounds:
        m = -side_sign  # toward the body's midline along y
        return BodyBounds(
            centres=((-0.04, 0.18 * m, -0.19), (-0.05, 0.18 * m, -0.47), (-0.01, 0.18 * m, 0.24)),
            semi=((0.115, 0.185, 0.25), (0.105, 0.165, 0.23), (0.095, 0.08, 0.12)),
        )

    def penetration(self, pts_rel: FloatArray, radius: FloatArray) -> FloatArray:
        """(M,) largest intrusion (> 0 inside) of spheres at (M, 3) with radii (M,) into the body."""
        worst = np.full(len(pts_rel), -np.inf)
        for c, s in zip(self.centres, self.semi, strict=True):
            q = (pts_rel - np.array(c)) / (np.array(s) + radius[:, None])
            worst = np.maximum(worst, 1.0 - np.linalg.norm(q, axis=1))
        return worst


def arm_sample_points(shape: ArmShape, states: ArmStates) -> tuple[FloatArray, FloatArray]:
    """Points along the forearm and hand with their radii, (M, K, 3) and (K,), relative to the shoulder."""
    j = joints_from_states(shape, states)
    s = shape.shoulder_world
    fr = np.linspace(0.0, 1.0, 6)[1:]
    fore = (j.elbow - s)[:, None] + fr[None, :, None] * (j.wrist - j.elbow)[:, None]
    hand = (j.wrist - s)[:, None] + np.array([0.5, 1.0])[None, :, None] * (j.hand - j.wrist)[:, None]
    r_fore = np.interp(fr, [0, 1], [shape.forearm_diameter[0] / 2, shape.forearm_diameter[1] / 2])
    radii = np.concatenate([r_fore, [0.025, 0.015]])
    return np.concatenate([fore, hand], axis=1), radii


def collides(shape: ArmShape, states: ArmStates, body: BodyBounds) -> NDArray[np.bool_]:
    """(M,) True where the forearm or hand would be inside the torso or head."""
    pts, radii = arm_sample_points(shape, states)
    m, k, _ = pts.shape
    pen = body.penetration(pts.reshape(-1, 3), np.tile(radii, m)).reshape(m, k)
    out: NDArray[np.bool_] = pen.max(axis=1) > 0.0
    return out


def in_view(camera: Camera, pts_world: FloatArray, margin_px: float) -> NDArray[np.bool_]:
    """(M,) True where points project inside the image with ``margin_px`` to spare."""
    uv, front = camera.project(pts_world)
    ok = front & np.all(np.isfinite(uv), axis=1)
    uv = np.nan_to_num(uv, nan=-1e9)
    ok &= (uv[:, 0] >= margin_px) & (uv[:, 0] <= camera.width - 1 - margin_px)
    ok &= (uv[:, 1] >= margin_px) & (uv[:, 1] <= camera.height - 1 - margin_px)
    result: NDArray[np.bool_] = ok
    return result


# ---------------------------------------------------------------------------- motions
class Motion:
    """Base: a start pose and the arm's states at any times after it."""

    start: ArmStates

    def states(self, t_s: FloatArray) -> ArmStates:  # pragma: no cover - interface
        raise NotImplementedError


def start_states(shape: ArmShape) -> ArmStates:
    """The default held start pose, a relaxed 'ready' pose: upper arm down and a little out and
    forward, forearm forward and a little out, the hand clear of the body in the image."""
    lat = shape.side_sign
    up = _unit(np.array([[0.15, 0.25 * lat, -0.96]]))
    fo = _unit(np.array([[0.85, 0.3 * lat, 0.1]]))
    return ArmStates(up, fo, fo.copy(), np.array([-1], dtype=np.int64))


@dataclass(frozen=True, eq=False)
class Waypoint:
    """A planned arm configuration: wrist relative to the shoulder (3,), swivel and wrist bend (rad)."""

    wrist_rel: FloatArray
    swivel_rad: float
    bend_rad: float
    mark: int = -1


class PlannedMotion(Motion):
    """Minimum-jerk moves between waypoints with holds, times in output seconds.

    ``times`` (K+1,) are the knot times; segment k runs from ``times[k]`` to ``times[k+1]`` from
    waypoint ``points[k]`` to ``points[k+1]`` (equal waypoints make a hold, whose mark counts).
    """

    def __init__(self, shape: ArmShape, times: list[float], points: list[Waypoint]):
        if len(times) != len(points) or len(times) < 1:
            raise ValueError("times and points must have the same, non-zero length")
        self.shape = shape
        self.times = np.asarray(times, dtype=float)
        self.wrist = np.array([p.wrist_rel for p in points], dtype=float)
        self.swivel = np.array([p.swivel_rad for p in points], dtype=float)
        self.bend = np.array([p.bend_rad for p in points], dtype=float)
        self.marks = np.array([p.mark for p in points], dtype=np.int64)
        self.start = self._eval(np.array([0.0]))

    def _eval(self, t_s: FloatArray) -> ArmStates:
        t = np.asarray(t_s, dtype=float)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 1)
        k1 = np.minimum(k + 1, len(self.times) - 1)
        span = self.times[k1] - self.times[k]
        s = np.where(span > 0, (t - self.times[k]) / np.where(span > 0, span, 1.0), 1.0)
        w = minimum_jerk(s)
        wrist = self.wrist[k] + w[:, None] * (self.wrist[k1] - self.wrist[k])
        swivel = self.swivel[k] + w * (self.swivel[k1] - self.swivel[k])
        bend = self.bend[k] + w * (self.bend[k1] - self.bend[k])
        up, fo, ha = solve_arm(self.shape, wrist, swivel, bend)
        hold = np.all(self.wrist[k] == self.wrist[k1], axis=1) & (self.marks[k] == self.marks[k1])
        mark = np.where(hold | (k == k1), self.marks[k], -1)
        return ArmStates(up, fo, ha, mark.astype(np.int64))

    def states(self, t_s: FloatArray) -> ArmStates:
        return self._eval(np.asarray(t_s, dtype=float))


def _waypoint_from_states(shape: ArmShape, st: ArmStates) -> Waypoint:
    j = joints_from_states(shape, st)
    return Waypoint(j.wrist[0] - shape.shoulder_world, _swivel_of(shape, st), 0.0)


def _swivel_of(shape: ArmShape, st: ArmStates) -> float:
    """Swivel angle of the first state's elbow (inverse of :func:`solve_arm`)."""
    j = joints_from_states(shape, st)
    w = j.wrist[0] - shape.shoulder_world
    n = w / np.linalg.norm(w)
    ref = elbow_reference(shape.side_sign)
    a = ref - (ref @ n) * n
    a /= np.linalg.norm(a)
    b = np.cross(n, a) * (-shape.side_sign)
    e = j.elbow[0] - shape.shoulder_world
    e = e - (e @ n) * n
    return float(math.atan2(e @ b, e @ a))


@dataclass(frozen=True)
class Workspace:
    """Where random wrist targets are drawn, relative to the shoulder, metres.

    ``lateral`` is along the arm's own side (-y for a right arm), so negative values cross the body.
    """

    forward: tuple[float, float] = (0.12, 0.50)
    lateral: tuple[float, float] = (-0.32, 0.40)
    up: tuple[float, float] = (-0.45, 0.22)
    swivel_deg: tuple[float, float] = (-25.0, 30.0)
    min_travel_m: float = 0.15
    view_margin_px: float = 12.0


class TargetSampler:
    """Random reachable, collision-free, in-view arm configurations."""

    def __init__(
        self,
        shape: ArmShape,
        camera: Camera,
        rng: np.random.Generator,
        *,
        max_bend_rad: float,
        workspace: Workspace = Workspace(),
    ):
        self.shape = shape
        self.camera = camera
        self.rng = rng
        self.max_bend = max_bend_rad
        self.ws = workspace
        self.body = BodyBounds.for_side(shape.side_sign)

    def ok(self, wrist: FloatArray, swivel: FloatArray, bend: FloatArray) -> NDArray[np.bool_]:
        up, fo, ha = solve_arm(self.shape, wrist, swivel, bend)
        st = ArmStates(up, fo, ha, np.full(len(up), -1, dtype=np.int64))
        j = joints_from_states(self.shape, st)
        good = ~collides(self.shape, st, self.body)
        good &= in_view(self.camera, j.hand, self.ws.view_margin_px)
        good &= in_view(self.camera, j.wrist, self.ws.view_margin_px)
        good &= in_view(self.camera, j.elbow, 0.0)
        reach = np.linalg.norm(wrist, axis=1)
        l1, l2 = self.shape.upper_arm_length, self.shape.forearm_length
        d_min = math.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * math.cos(PLAN_FLEXION_RAD))
        good &= (reach > d_min) & (reach < 0.97 * (l1 + l2))
        return good

    def sample(self, n: int = 64) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Up to ``n`` candidate (wrist (K, 3), swivel (K,), bend (K,)) that pass :meth:`ok`."""
        ws = self.ws
        lat = self.shape.side_sign
        fwd = self.rng.uniform(*ws.forward, n)
        side = self.rng.uniform(*ws.lateral, n)
        upv = self.rng.uniform(*ws.up, n)
        wrist = np.stack([fwd, side * lat, upv], axis=1)
        swivel = np.radians(self.rng.uniform(*ws.swivel_deg, n))
        bend = self.rng.uniform(-0.4, 1.0, n) * self.max_bend
        good = self.ok(wrist, swivel, bend)
        return wrist[good], swivel[good], bend[good]

    def path_ok(self, a: Waypoint, b: Waypoint) -> bool:
        s = minimum_jerk(np.linspace(0.0, 1.0, 9))
        wrist = a.wrist_rel + s[:, None] * (b.wrist_rel - a.wrist_rel)
        swivel = a.swivel_rad + s * (b.swivel_rad - a.swivel_rad)
        bend = a.bend_rad + s * (b.bend_rad - a.bend_rad)
        up, fo, ha = solve_arm(self.shape, wrist, swivel, bend)
        st = ArmStates(up, fo, ha, np.full(len(up), -1, dtype=np.int64))
        return not bool(np.any(collides(self.shape, st, self.body)))

    def next_target(self, current: Waypoint) -> Waypoint:
        """A random reachable target at least ``min_travel_m`` away whose straight path is clear."""
        for _ in range(50):
            wrist, swivel, bend = self.sample()
            for k in range(len(wrist)):
                cand = Waypoint(wrist[k], float(swivel[k]), float(bend[k]))
                if np.linalg.norm(cand.wrist_rel - current.wrist_rel) < self.ws.min_travel_m:
                    continue
                if self.path_ok(current, cand):
                    return cand
        raise UserError("synth: no reachable target in view of the camera; check the camera placement")


def hand_travel(shape: ArmShape, a: Waypoint, b: Waypoint) -> float:
    """Straight-line distance (metres) the hand tip travels from waypoint ``a`` to ``b``."""
    up, fo, ha = solve_arm(
        shape,
        np.stack([a.wrist_rel, b.wrist_rel]),
        np.array([a.swivel_rad, b.swivel_rad]),
        np.array([a.bend_rad, b.bend_rad]),
    )
    hand = joints_from_states(shape, ArmStates(up, fo, ha, np.array([-1, -1]))).hand
    return float(np.linalg.norm(hand[1] - hand[0]))


def reach_motion(
    shape: ArmShape,
    camera: Camera,
    rng: np.random.Generator,
    *,
    seconds: float,
    speed: float,
    max_bend_rad: float,
    start: ArmStates | None = None,
) -> PlannedMotion:
    """Minimum-jerk reaches between random targets with short pauses, covering ``seconds``.

    Each reach lasts ``reach_duration_s(hand travel) / speed``; pauses are 0.15-0.6 s natural.
    The plan is drawn in natural time, so the same seed gives the same path at any speed.
    """
    sampler = TargetSampler(shape, camera, rng, max_bend_rad=max_bend_rad)
    start = start if start is not None else start_states(shape)
    cur = _waypoint_from_states(shape, start)
    times = [0.0]
    points = [cur]
    t = 0.0
    while t < seconds * speed + 1e-9:  # natural time
        nxt = sampler.next_target(cur)
        t += reach_duration_s(hand_travel(shape, cur, nxt))
        times.append(t)
        points.append(nxt)
        t += float(rng.uniform(0.15, 0.6))
        times.append(t)
        points.append(nxt)
        cur = nxt
    return PlannedMotion(shape, [x / speed for x in times], points)


def repeat_marks(shape: ArmShape) -> list[Waypoint]:
    """The four marked places of the repeatability protocol, spread over the workspace."""
    lat = shape.side_sign
    spots = [
        ((0.34, 0.06 * lat, -0.22), 0.0),  # low, in front
        ((0.30, -0.22 * lat, -0.20), 0.35),  # low, across the body
        ((0.26, -0.12 * lat, 0.06), 0.25),  # high, across
        ((0.30, 0.24 * lat, -0.02), -0.25),  # high, out to the side
    ]
    return [Waypoint(np.array(w, dtype=float), s, 0.0, k) for k, (w, s) in enumerate(spots)]


def repeat_motion(
    shape: ArmShape, rng: np.random.Generator, *, seconds: float, speed: float, hold_s: float = 1.0
) -> PlannedMotion:
    """Rounds of moves through the 4 marks, each held ``hold_s`` (output seconds, not scaled)."""
    marks = repeat_marks(shape)

    def move_s(a: Waypoint, b: Waypoint) -> float:
        return reach_duration_s(hand_travel(shape, a, b)) / speed * float(rng.uniform(0.9, 1.1))

    start = _waypoint_from_states(shape, start_states(shape))
    return _held_moves(shape, start, (marks[k % 4] for k in itertools.count()), move_s, hold_s, seconds)


def _held_moves(
    shape: ArmShape,
    start: Waypoint,
    targets: Iterable[Waypoint],
    move_s: Callable[[Waypoint, Waypoint], float],
    hold_s: float,
    until_s: float = math.inf,
) -> PlannedMotion:
    """Minimum-jerk moves from ``start`` to each of ``targets`` in turn, each lasting ``move_s``
    (from, to) and followed by a hold of ``hold_s``, until the targets run out or a move would
    start after ``until_s``."""
    cur = start
    times = [0.0]
    points = [cur]
    t = 0.0
    for nxt in targets:
        if not t < until_s + 1e-9:
            break
        t += move_s(cur, nxt)
        times.append(t)
        points.append(nxt)
        t += hold_s
        times.append(t)
        points.append(nxt)
        cur = nxt
    return PlannedMotion(shape, times, points)


#: The arm-calibration routine (``armtrack calibrate arm``): wrist relative to the shoulder
#: (forward, along the arm's own side, up; metres, for lengths 0.30 and 0.26, scaled to the arm's)
#: and swivel (degrees), each held still. The upper arm points a different way in each (out to
#: the side, raised, forward, hanging, across), so that the poses, which share the shoulder,
#: tell where it is.
CALIBRATION_POSES: tuple[tuple[tuple[float, float, float], float], ...] = (
    ((0.06, 0.52, 0.02), 0.0),  # straight out to the side, level
    ((0.08, 0.38, 0.34), 0.0),  # out to the side and up
    ((0.36, 0.34, -0.06), 0.0),  # forward and out to the side, level
    ((0.10, 0.36, 0.10), 60.0),  # elbow out to the side, forearm raised
    ((0.02, 0.16, -0.52), 0.0),  # hanging at the side, a little out
    ((0.30, -0.10, -0.10), 10.0),  # forward, the forearm across the body
)


def calibration_motion(
    shape: ArmShape, rng: np.random.Generator, *, speed: float, hold_s: float = 1.5
) -> PlannedMotion:
    """The calibration routine: from the start pose through :data:`CALIBRATION_POSES`, each held
    ``hold_s`` (output seconds, not scaled), moving at ``speed``, and back to the start pose.

    The seed moves each wrist target by up to 3 cm along each axis and each swivel by up to 8
    degrees, as a person follows the instructions only roughly.
    """
    scale = (shape.upper_arm_length + shape.forearm_length) / 0.56
    lat = shape.side_sign
    start = _waypoint_from_states(shape, start_states(shape))
    targets = []
    for (fwd, side, up), swivel_deg in CALIBRATION_POSES:
        wrist = np.array([fwd, side * lat, up]) * scale + rng.uniform(-0.03, 0.03, 3)
        swivel = math.radians(swivel_deg + float(rng.uniform(-8.0, 8.0)))
        targets.append(Waypoint(wrist, swivel, 0.0))
    return _held_moves(
        shape,
        start,
        [*targets, start],
        lambda a, b: reach_duration_s(hand_travel(shape, a, b)) / speed,
        hold_s,
    )


class FunctionMotion(Motion):
    """A motion given by a function of time (output seconds) to states."""

    def __init__(self, start: ArmStates, fn: Callable[[FloatArray], ArmStates]):
        self.start = start
        self._fn = fn

    def states(self, t_s: FloatArray) -> ArmStates:
        return self._fn(np.asarray(t_s, dtype=float))


def wave_motion(shape: ArmShape, *, speed: float, max_bend_rad: float, rng: np.random.Generator) -> Motion:
    """Raise the forearm and wave it side to side (about 1.4 Hz natural), then keep waving."""
    lat = shape.side_sign
    start = start_states(shape)
    up_w = _unit(np.array([0.45, 0.55 * lat, -0.70]))
    fo_w = _unit(np.array([0.35, -0.05 * lat, 0.94]))
    swing_axis = _unit(np.array([1.0, 0.0, 0.25]))  # toward the camera: the hand sweeps across the image
    freq = 1.4 * float(rng.uniform(0.9, 1.1))
    amp = math.radians(28.0)
    raise_s = 1.0 / speed
    phase0 = float(rng.uniform(0, 2 * math.pi))

    def fn(t: FloatArray) -> ArmStates:
        m = len(t)
        tau = np.maximum(t - raise_s, 0.0) * speed
        ang = amp * np.sin(2 * math.pi * freq * tau) * minimum_jerk(tau / 0.4)
        c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
        k = swing_axis
        fo = fo_w * c + np.cross(k, fo_w) * s + k * (k @ fo_w) * (1 - c)  # Rodrigues
        up = np.repeat(up_w[None], m, axis=0)
        ripple = 0.06 * np.sin(2 * math.pi * 0.3 * tau + phase0)
        up = _unit(up + ripple[:, None] * np.array([0.0, 0.0, 1.0]))
        bend = max_bend_rad * np.sin(2 * math.pi * freq * tau - 0.8)
        ha = bent_hand(up, fo, bend, lat)
        wave = ArmStates(up, fo, ha, np.full(m, -1, dtype=np.int64))
        w = minimum_jerk(t / raise_s)
        return blend_states(ArmStates.repeat(start, m), wave, w)

    return FunctionMotion(start, fn)


# ---------------------------------------------------------------------------- mocap
#: Joint names per skeleton: shoulder, elbow, wrist, hand end, other shoulder, neck, hips.
SKELETONS = {
    "cmu": {
        "right": ("RightArm", "RightForeArm", "RightHand", "RightHandIndex1", "LeftArm", "Neck", "Hips"),
        "left": ("LeftArm", "LeftForeArm", "LeftHand", "LeftHandIndex1", "RightArm", "Neck", "Hips"),
    },
    "cc": {
        "right": (
            "CC_Base_R_Upperarm",
            "CC_Base_R_Forearm",
            "CC_Base_R_Hand",
            "CC_Base_R_Mid1",
            "CC_Base_L_Upperarm",
            "CC_Base_NeckTwist01",
            "CC_Base_Hip",
        ),
        "left": (
            "CC_Base_L_Upperarm",
            "CC_Base_L_Forearm",
            "CC_Base_L_Hand",
            "CC_Base_L_Mid1",
            "CC_Base_R_Upperarm",
            "CC_Base_NeckTwist01",
            "CC_Base_Hip",
        ),
    },
}


def body_frames(
    shoulder: FloatArray, other_shoulder: FloatArray, neck: FloatArray, hips: FloatArray, side_sign: float
) -> FloatArray:
    """(F, 3, 3) rotations from the file's axes to the body's (rows: forward, left, up).

    Built from the joints, not the file's axes: left is along the shoulder line, up is the
    hips-to-neck direction made perpendicular to it, forward completes a right-handed frame.
    """
    left = _unit((other_shoulder - shoulder) * (-side_sign))  # tracked right arm: other shoulder is left
    up = neck - hips
    up = _unit(up - np.sum(up * left, axis=1, keepdims=True) * left)
    forward = np.cross(left, up)
    return np.stack([forward, left, up], axis=1)


#: Cut-off (-3 dB) of the low-pass applied to a clip's arm directions, Hz of natural time: above
#: the arm's own movements (below ~6 Hz), below the markers' frame-to-frame jitter.
MOCAP_CUTOFF_HZ = 8.0
#: Natural seconds over which mocap playback eases in from the held start pose, and out of and
#: back into each end of the clip when it turns round.
MOCAP_EASE_S = 0.4


@dataclass(frozen=True, eq=False)
class Retargeted:
    """A clip's arm directions in the body frame (= world frame of FORMATS.md), at the clip's rate.

    ``skipped`` leading frames of the file (a bind pose) are not part of the motion.
    """

    upper_dir: FloatArray  # (F, 3)
    fore_dir: FloatArray
    hand_dir: FloatArray
    frame_time_s: float
    skipped: int = 0


def lowpass_directions(dirs: FloatArray, frame_time_s: float, cutoff_hz: float) -> FloatArray:
    """Zero-phase Gaussian low-pass of (F, 3) unit directions along time, renormalised.

    The Gaussian's -3 dB point is ``cutoff_hz``; the ends are padded by reflection, so a
    clip's first and last frames keep their place and the filter adds no lag.
    """
    sigma = 0.1325 / (cutoff_hz * frame_time_s)  # frames; exp(-2 pi^2 sigma^2 f^2) = 1/sqrt(2) at f_c
    half = int(math.ceil(3.0 * sigma))
    if half < 1 or len(dirs) < 2:
        return dirs
    x = np.arange(-half, half + 1, dtype=float)
    kernel = np.exp(-0.5 * (x / sigma) ** 2)
    kernel /= kernel.sum()
    pad = min(half, len(dirs) - 1)
    padded = np.pad(dirs, ((pad, pad), (0, 0)), mode="reflect")
    if pad < half:  # a clip shorter than the kernel: hold its ends
        padded = np.pad(padded, ((half - pad, half - pad), (0, 0)), mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, len(kernel), axis=0)  # (F, 3, K)
    return _unit(windows @ kernel)


def retarget(clip: BvhClip, side: str, *, cutoff_hz: float = MOCAP_CUTOFF_HZ) -> Retargeted:
    """Shoulder-elbow, elbow-wrist and wrist-hand directions of ``side`` in the body's own frame.

    Leading bind-pose frames (the T-pose of CMU conversions) are dropped, and the directions
    are low-passed at ``cutoff_hz`` (natural time) so that resampling to the video rate does not
    alias the markers' jitter into the motion.

    Raises
    ------
    UserError
        If the clip is neither the CMU skeleton nor the CC rig.
    """
    for names in SKELETONS.values():
        joints = names[side]
        if all(clip.has(n) for n in joints):
            break
    else:
        raise UserError(
            f"{clip.path or '<bvh>'}: unknown skeleton; need the CMU joints (RightArm, RightForeArm, "
            "RightHand, ...) or the CC rig (CC_Base_R_Upperarm, ...)"
        )
    side_sign = -1.0 if side == "right" else 1.0
    skipped = bind_pose_frames(clip)
    clip = clip.frames_from(skipped)
    pts = forward_kinematics(clip)
    sh, el, wr, hd, other, neck, hips = (pts[:, clip.index(n)] for n in joints)
    rot = body_frames(sh, other, neck, hips, side_sign)

    def to_body(v: FloatArray) -> FloatArray:
        return lowpass_directions(_unit(np.einsum("fij,fj->fi", rot, v)), clip.frame_time_s, cutoff_hz)

    return Retargeted(to_body(el - sh), to_body(wr - el), to_body(hd - wr), clip.frame_time_s, skipped)


def ease_in(x: FloatArray, ease_s: float) -> FloatArray:
    """Time ``x`` (s) eased in from rest: its rate rises from 0 to 1 over ``ease_s`` on the
    minimum-jerk profile, after which it is ``x - ease_s / 2``."""
    x = np.asarray(x, dtype=float)
    s = np.clip(x / ease_s, 0.0, 1.0)
    out: FloatArray = np.where(x < ease_s, ease_s * s**4 * (2.5 + s * (-3.0 + s)), x - 0.5 * ease_s)
    return out


def _ease_in_inverse(y: float, ease_s: float) -> float:
    """The x >= 0 with ``ease_in(x, ease_s) == y`` (y >= 0)."""
    if y <= 0.0:
        return 0.0
    if y >= 0.5 * ease_s:
        return y + 0.5 * ease_s
    lo, hi = 0.0, ease_s
    for _ in range(60):  # bisection of a monotone quartic-to-sextic: 60 halvings reach float precision
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(ease_in(np.array(mid), ease_s)) < y else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class PingPong:
    """Clip time of a clip played forth and back forever, coming to rest and back at both ends.

    Play time ``p`` (natural seconds) runs legs of ``duration_s + ease_s``; each leg eases out of
    one end of the clip and into the other, so clip time is smooth with a continuous rate.
    """

    duration_s: float
    ease_s: float

    @property
    def leg_s(self) -> float:
        return self.duration_s + self.ease_s

    def clip_time(self, p: FloatArray) -> FloatArray:
        """(M,) clip times in [0, duration_s] for play times ``p`` (M,)."""
        leg = self.leg_s
        k = np.floor(np.asarray(p, dtype=float) / leg)
        u = p - k * leg
        u = np.where(np.mod(k, 2.0) == 0.0, u, leg - u)
        half = u <= 0.5 * leg
        out: FloatArray = np.where(
            half, ease_in(u, self.ease_s), self.duration_s - ease_in(leg - u, self.ease_s)
        )
        return out

    def play_time(self, clip_time_s: float) -> float:
        """The play time in the first leg at which the clip is at ``clip_time_s``."""
        if clip_time_s <= 0.5 * self.duration_s:
            return _ease_in_inverse(clip_time_s, self.ease_s)
        return self.leg_s - _ease_in_inverse(self.duration_s - clip_time_s, self.ease_s)


def mocap_motion(
    clip: BvhClip, shape: ArmShape, *, speed: float, start_time_s: float, max_bend_rad: float
) -> Motion:
    """Play the retargeted clip from ``start_time_s`` at ``speed``, ping-ponging past its end.

    Clip time 0 is its first frame of motion (after any bind pose). The start pose held before
    the motion is the clip's pose at ``start_time_s``, which is the motion's pose at t = 0; from
    there the playback eases in from rest over :data:`MOCAP_EASE_S` natural seconds, and it
    comes to rest and turns back smoothly at the clip's ends, so the hand never changes
    velocity in a step. The clip reaches ``start_time_s + x`` after ``x + MOCAP_EASE_S / 2``
    natural seconds (for ``start_time_s == 0`` the ease at the clip's start does this).
    """
    rt = retarget(clip, shape.side)
    n = len(rt.upper_dir)
    if n < 2:
        raise UserError(f"{clip.path or '<bvh>'}: a mocap clip needs at least 2 frames of motion, got {n}")
    duration = (n - 1) * rt.frame_time_s
    if not 0.0 <= start_time_s < duration:
        raise UserError(
            f"synth: --start-time must be in [0, {duration:.2f}) s for {clip.path}, got {start_time_s}"
        )
    ease = min(MOCAP_EASE_S, 0.5 * duration)
    pingpong = PingPong(duration, ease)
    play0 = pingpong.play_time(start_time_s)

    def at(clip_t: FloatArray) -> ArmStates:
        f = np.clip(clip_t / rt.frame_time_s, 0.0, n - 1)
        i0 = np.minimum(np.floor(f).astype(np.int64), n - 1)
        i1 = np.minimum(i0 + 1, n - 1)
        w = f - i0
        up = slerp(rt.upper_dir[i0], rt.upper_dir[i1], w)
        fo = limit_flexion(up, slerp(rt.fore_dir[i0], rt.fore_dir[i1], w))
        ha = limit_bend(fo, slerp(rt.hand_dir[i0], rt.hand_dir[i1], w), max_bend_rad)
        return ArmStates(up, fo, ha, np.full(len(clip_t), -1, dtype=np.int64))

    def fn(t: FloatArray) -> ArmStates:
        x = speed * np.maximum(t, 0.0)  # natural seconds since the motion started
        # from the clip's first frame the ping-pong's own ease starts the arm from rest
        p = play0 + (ease_in(x, ease) if start_time_s > 0.0 else x)
        return at(pingpong.clip_time(p))

    return FunctionMotion(fn(np.zeros(1)), fn)


def idle_arm_motion(side_sign: float, *, speed: float, rng: np.random.Generator) -> Motion:
    """The other arm of a person busy with the tracked one: it sways forward and back from the
    shoulder and bends and straightens at the elbow (sums of slow sines, 0.15 to 0.35 Hz of
    natural time), eased in from rest.

    ``side_sign`` is the *tracked* arm's (:attr:`ArmShape.side_sign`); the other arm lies on the
    opposite side and is abducted away from the body so that it clears the torso.
    """
    out = -side_sign  # the other arm's outward direction along y
    f = rng.uniform(0.15, 0.35, 3)
    ph = rng.uniform(0.0, 2.0 * math.pi, 4)

    def fn(t: FloatArray) -> ArmStates:
        x = ease_in(speed * np.maximum(t, 0.0), MOCAP_EASE_S)
        w = 2.0 * math.pi * x
        swing = math.radians(20.0) * np.sin(f[0] * w + ph[0]) + math.radians(8.0) * np.sin(f[1] * w + ph[1])
        abduct = math.radians(12.0) + math.radians(5.0) * np.sin(f[1] * w + ph[2])
        flex = math.radians(45.0) + math.radians(35.0) * np.sin(f[2] * w + ph[3])
        up = np.stack(
            [np.sin(swing) * np.cos(abduct), out * np.sin(abduct), -np.cos(swing) * np.cos(abduct)], axis=1
        )
        # the forearm bends forward, in the plane of the upper arm and the forward axis
        fwd = np.array([1.0, 0.0, 0.0]) - up[:, :1] * up
        fwd = _unit(fwd)
        fo = np.cos(flex)[:, None] * up + np.sin(flex)[:, None] * fwd
        return ArmStates(up, fo, fo.copy(), np.full(len(x), -1, dtype=np.int64))

    return FunctionMotion(fn(np.zeros(1)), fn)


# ---------------------------------------------------------------------------- events
def random_pose(
    shape: ArmShape, camera: Camera, rng: np.random.Generator, *, away_from: FloatArray, max_bend_rad: float
) -> ArmStates:
    """A random reachable in-view pose whose hand tip is at least 0.2 m from ``away_from`` (3,)."""
    sampler = TargetSampler(shape, camera, rng, max_bend_rad=max_bend_rad)
    for _ in range(50):
        wrist, swivel, bend = sampler.sample()
        for k in range(len(wrist)):
            up, fo, ha = solve_arm(shape, wrist[k : k + 1], swivel[k : k + 1], bend[k : k + 1])
            st = ArmStates(up, fo, ha, np.array([-1], dtype=np.int64))
            if np.linalg.norm(joints_from_states(shape, st).hand[0] - away_from) >= 0.2:
                return st
    raise UserError("synth: no reachable pose in view for --cut-at; check the camera placement")


def out_of_view_pose(shape: ArmShape, camera: Camera) -> ArmStates:
    """The pose, reaching forward and down, that puts the wrist and hand tip furthest below the image."""
    lat = shape.side_sign
    best: tuple[float, ArmStates] | None = None
    body = BodyBounds.for_side(lat)
    for up_el in np.radians(np.arange(-85.0, -20.0, 5.0)):
        for fo_el in np.radians(np.arange(-85.0, -10.0, 5.0)):
            up = np.array([[math.cos(up_el), 0.15 * lat * math.cos(up_el), math.sin(up_el)]])
            fo = np.array([[math.cos(fo_el), 0.0, math.sin(fo_el)]])
            up, fo = _unit(up), _unit(fo)
            if math.acos(float(np.clip(up[0] @ fo[0], -1, 1))) > MAX_FLEXION_RAD:
                continue
            st = ArmStates(up, fo, fo.copy(), np.array([-1], dtype=np.int64))
            if collides(shape, st, body)[0]:
                continue
            j = joints_from_states(shape, st)
            uv, _ = camera.project(np.concatenate([j.wrist, j.hand]))
            below = float(np.nanmin(uv[:, 1])) - camera.height
            if best is None or below > best[0]:
                best = (below, st)
    assert best is not None  # the grid always holds collision-free poses
    return best[1]


class CutMotion(Motion):
    """At ``at_s`` the arm jumps to ``pose`` and then blends back into ``base`` over ``back_s``."""

    def __init__(self, base: Motion, pose: ArmStates, at_s: float, back_s: float):
        self.base, self.pose, self.at_s, self.back_s = base, pose, at_s, back_s
        self.start = base.start

    def states(self, t_s: FloatArray) -> ArmStates:
        t = np.asarray(t_s, dtype=float)
        base = self.base.states(t)
        after = t >= self.at_s
        w = np.where(after, 1.0 - minimum_jerk((t - self.at_s) / self.back_s), 0.0)
        return blend_states(base, ArmStates.repeat(self.pose, len(t)), w)


class LeaveMotion(Motion):
    """From ``at_s`` the arm moves out of view over ``move_s``, stays ``away_s``, and comes back."""

    def __init__(self, base: Motion, pose: ArmStates, at_s: float, move_s: float, away_s: float = 1.0):
        self.base, self.pose, self.at_s, self.move_s, self.away_s = base, pose, at_s, move_s, away_s
        self.start = base.start

    def states(self, t_s: FloatArray) -> ArmStates:
        t = np.asarray(t_s, dtype=float)
        base = self.base.states(t)
        t_out = self.at_s + self.move_s
        t_back = t_out + self.away_s
        w_out = minimum_jerk((t - self.at_s) / self.move_s)
        w_back = 1.0 - minimum_jerk((t - t_back) / self.move_s)
        w = np.where(t < t_back, w_out, w_back)
        w = np.where(t < self.at_s, 0.0, w)
        return blend_states(base, ArmStates.repeat(self.pose, len(t)), w)
