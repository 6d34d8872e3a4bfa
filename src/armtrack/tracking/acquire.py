"""Finding the arm with no prediction: a global search over poses, for the start and after a loss.

The paper's tracker needs its prediction to overlap the arm; once the arm is lost it is never
found again. Here the arm is searched for in the coarse blurred limb masks: upper-arm
directions from the known shoulder are scored on a sphere of directions, then forearm
directions from the best elbows, by how well a limb-shaped band along each direction fits the
mask (inside on it, beside it off it). The two mirror images of a limb (tilted toward or away
from the camera by the same angle) score alike; the body limits break such ties, and the caller
refines the best few proposals with the filter itself before trusting one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armtrack.estimation.constraints import BodyLimits
from armtrack.geometry.arm import ArmPose, ArmShape
from armtrack.geometry.camera import Camera
from armtrack.vision.sampling import BlurLevel, sample

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AcquireOptions:
    """How widely and how finely to search.

    Attributes
    ----------
    directions : int
        Candidate directions on the sphere for each limb.
    keep_upper, keep_fore : int
        Best upper arms kept, best forearms kept for each.
    proposals : int
        Poses handed back, best first.
    min_score : float
        Below this fit (1 = perfect) a proposal is not worth refining.
    """

    directions: int = 600
    keep_upper: int = 20
    keep_fore: int = 3
    proposals: int = 8
    min_score: float = 0.35


def sphere_directions(n: int) -> FloatArray:
    """(n, 3) unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(1.0 - z * z)
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def band_scores(
    camera: Camera,
    level: BlurLevel,
    start_world: FloatArray,
    dirs_world: FloatArray,
    length_m: float,
    radii_m: tuple[float, float],
    *,
    t_inside: FloatArray,
    tip_beyond: float | None = None,
    both_sides: bool = False,
) -> FloatArray:
    """How well a limb band along each direction fits the mask.

    Parameters
    ----------
    start_world : (3,) or (K, 3) array
    dirs_world : (K, 3) array
    t_inside : (S,) array
        Axial fractions sampled on the axis (expected inside the mask).
    tip_beyond : float or None
        Also sample this far beyond the end (as a fraction of the length), expected outside.
    both_sides : bool
        Expect both sides off the mask (a limb mask without the torso); otherwise the emptier
        side is taken, since the other may lie on the torso.

    Returns
    -------
    (K,) array
        Mean of the inside samples minus the mean of the side samples, in [-1, 1]; -1 for
        bands that leave the image or go behind the camera.
    """
    k = len(dirs_world)
    start = np.broadcast_to(np.asarray(start_world, float), (k, 3))
    t = np.asarray(t_inside, float)
    axis_pts = start[:, None, :] + (t[None, :, None] * length_m) * dirs_world[:, None, :]  # (K, S, 3)
    end_pts = start + length_m * dirs_world
    uv, front = camera.project(axis_pts.reshape(-1, 3))
    uv = uv.reshape(k, len(t), 2)
    uv_s, _ = camera.project(start)
    uv_e, front_e = camera.project(end_pts)
    along = uv_e - uv_s
    norm = np.linalg.norm(along, axis=1, keepdims=True)
    short = norm[:, 0] < 3.0
    along = along / np.maximum(norm, 1e-9)
    perp = np.stack([-along[:, 1], along[:, 0]], axis=1)
    depth = camera.world_to_camera(axis_pts.reshape(-1, 3))[:, 2].reshape(k, len(t))
    radius = radii_m[0] + t * (radii_m[1] - radii_m[0])
    r_px = camera.fx * radius[None, :] / np.maximum(depth, 1e-3)
    off = r_px + 2.0 * level.sigma_px + 2.0
    side_a = uv + off[..., None] * perp[:, None, :]
    side_b = uv - off[..., None] * perp[:, None, :]
    pts = [uv, side_a, side_b]
    if tip_beyond is not None:
        tip = end_pts + (tip_beyond * length_m) * dirs_world
        uv_t, _ = camera.project(tip)
        pts.append(uv_t[:, None, :])
    vals = []
    ok = front.reshape(k, len(t)).all(axis=1) & front_e & ~short
    for p in pts:
        v, _, inside = sample(level, p.reshape(-1, 2))
        vals.append(v.reshape(len(p), -1))
        ok &= inside.reshape(len(p), -1).all(axis=1)
    inside_score = vals[0].mean(axis=1)
    outside = np.concatenate(vals[1:], axis=1)
    # a side lying on the torso is as likely as one on the background: take the emptier side
    side_a_mean, side_b_mean = vals[1].mean(axis=1), vals[2].mean(axis=1)
    side = 0.5 * (side_a_mean + side_b_mean) if both_sides else np.minimum(side_a_mean, side_b_mean)
    beyond = vals[3].mean(axis=1) if tip_beyond is not None else side
    score = inside_score - 0.5 * (side + beyond)
    del outside
    result: FloatArray = np.where(ok, score, -1.0)
    return result


def _allowed(
    shape: ArmShape,
    dirs: FloatArray,
    start: FloatArray,
    length: float,
    limits: BodyLimits | None,
    *,
    hand: bool,
) -> NDArray[np.bool_]:
    if limits is None:
        return np.ones(len(dirs), dtype=bool)
    end = start + length * dirs - shape.shoulder_world
    bound = limits.min_hand_x if hand else limits.min_elbow_x
    ok = end[:, 0] >= bound
    if hand:
        side = -shape.side_sign
        y = side * end[:, 1]
        inside = (
            (limits.torso_y[0] < y)
            & (y < limits.torso_y[1])
            & (limits.torso_x[0] < end[:, 0])
            & (end[:, 0] < limits.torso_x[1])
            & (limits.torso_z[0] < end[:, 2])
            & (end[:, 2] < limits.torso_z[1])
        )
        ok &= ~inside
    return ok


def propose_poses(
    camera: Camera,
    shape: ArmShape,
    upper_level: BlurLevel,
    fore_level: BlurLevel,
    *,
    limits: BodyLimits | None,
    options: AcquireOptions | None = None,
    max_flexion: float = math.radians(160.0),
    fore_both_sides: bool = False,
) -> list[tuple[float, ArmPose]]:
    """Candidate poses, best first, each with its fit score.

    ``fore_both_sides``: the forearm's mask holds no torso (a colour mask), so both of its
    sides should be off it.
    """
    opts = options or AcquireOptions()
    dirs = sphere_directions(opts.directions)
    shoulder = shape.shoulder_world
    up_allowed = _allowed(shape, dirs, shoulder, shape.upper_arm_length, limits, hand=False)
    up_dirs = dirs[up_allowed]
    r_up = (shape.upper_arm_diameter[0] / 2.0, shape.upper_arm_diameter[1] / 2.0)
    s_up = band_scores(
        camera,
        upper_level,
        shoulder,
        up_dirs,
        shape.upper_arm_length,
        r_up,
        t_inside=np.array([0.45, 0.65, 0.85]),
    )
    best_up = np.argsort(-s_up)[: opts.keep_upper]
    r_fo = (shape.forearm_diameter[0] / 2.0, shape.forearm_diameter[1] / 2.0)
    out: list[tuple[float, ArmPose]] = []
    for iu in best_up:
        if s_up[iu] < opts.min_score - 0.3:
            continue
        ud = up_dirs[iu]
        elbow = shoulder + shape.upper_arm_length * ud
        flex_ok = dirs @ ud >= math.cos(max_flexion)
        allowed = flex_ok & _allowed(shape, dirs, elbow, shape.hand_reach, limits, hand=True)
        fo_dirs = dirs[allowed]
        if len(fo_dirs) == 0:
            continue
        s_fo = band_scores(
            camera,
            fore_level,
            elbow,
            fo_dirs,
            shape.hand_reach,
            r_fo,
            t_inside=np.array([0.2, 0.4, 0.55, 0.75, 0.9]),
            tip_beyond=0.08,
            both_sides=fore_both_sides,
        )
        for jf in np.argsort(-s_fo)[: opts.keep_fore]:
            total = 0.3 * float(s_up[iu]) + 0.7 * float(s_fo[jf])
            out.append((total, ArmPose(ud.copy(), fo_dirs[jf].copy())))
    out.sort(key=lambda sp: -sp[0])
    return [sp for sp in out if sp[0] >= opts.min_score][: opts.proposals]


def _ray_sphere(origin: FloatArray, ray: FloatArray, centre: FloatArray, radius: float) -> tuple[float, ...]:
    """Distances along the unit ``ray`` from ``origin`` at which it meets the sphere (centre,
    radius): two, one where it grazes, none where it passes by."""
    b = float(ray @ (origin - centre))
    c = float((origin - centre) @ (origin - centre)) - radius * radius
    disc = b * b - c
    if disc < 0:
        return ()
    if disc == 0:
        return (-b,)
    return (-b - math.sqrt(disc), -b + math.sqrt(disc))


def _other_root(
    camera_centre: FloatArray, point: FloatArray, centre: FloatArray, radius: float
) -> FloatArray | None:
    """The other point where the camera ray through ``point`` meets the sphere (centre, radius)."""
    ray = point - camera_centre
    dist = float(np.linalg.norm(ray))
    if dist < 1e-9:
        return None
    ray /= dist
    roots = _ray_sphere(camera_centre, ray, centre, radius)
    if not roots:
        return None
    other = max(roots, key=lambda t: abs(t - dist))  # the root farther from ``point``
    if other <= 0 or abs(other - dist) < 1e-4:
        return None
    result: FloatArray = camera_centre + other * ray
    return result


def tip_poses(camera: Camera, shape: ArmShape, upper_dir: FloatArray, tip_uv_px: FloatArray) -> list[ArmPose]:
    """Poses with the upper arm along ``upper_dir`` whose hand tip images at ``tip_uv_px``.

    The tip lies where its camera ray meets the sphere of the forearm's reach around the elbow:
    two points (the forearm tilted toward or away from the camera), or one where the ray grazes
    the sphere. Where the ray passes beyond reach, no pose puts the tip on it; then the one pose
    returned points the forearm at the ray's nearest point.

    Parameters
    ----------
    upper_dir : (3,) array
        Unit direction of the upper arm, world frame.
    tip_uv_px : (2,) array
        The hand tip's pixel.
    """
    c = camera.position
    elbow = shape.shoulder_world + shape.upper_arm_length * upper_dir
    ray = camera.rays_world(tip_uv_px[None, :])[0]
    # beyond reach: the ray's nearest point to the elbow
    roots = _ray_sphere(c, ray, elbow, shape.hand_reach) or (float(ray @ (elbow - c)),)
    out = []
    for t in roots:
        if t <= 0:
            continue
        fore = c + t * ray - elbow
        norm = float(np.linalg.norm(fore))
        if norm > 1e-9:
            out.append(ArmPose(upper_dir.copy(), fore / norm))
    return out


def mirror_poses(camera: Camera, shape: ArmShape, pose: ArmPose) -> list[ArmPose]:
    """``pose`` and the poses that project alike: each limb tilted the other way in depth.

    The elbow may lie at either point where its camera ray meets the sphere of the upper arm's
    length around the shoulder, and the hand tip at either point where its ray meets the sphere
    of the forearm-and-hand length around the elbow: up to four poses with the same joint images.
    """
    c = camera.position
    sh = shape.shoulder_world
    elbow = sh + shape.upper_arm_length * pose.upper_dir
    hand = elbow + shape.hand_reach * pose.fore_dir
    elbows = [elbow]
    other_elbow = _other_root(c, elbow, sh, shape.upper_arm_length)
    if other_elbow is not None:
        elbows.append(other_elbow)
    out = []
    for e in elbows:
        # keep the hand tip's image: put it on its ray, at the forearm's reach from this elbow
        ray = hand - c
        ray /= np.linalg.norm(ray)
        for t in _ray_sphere(c, ray, e, shape.hand_reach):
            if t <= 0:
                continue
            h = c + t * ray
            up = (e - sh) / np.linalg.norm(e - sh)
            fo = (h - e) / np.linalg.norm(h - e)
            out.append(ArmPose(up, fo))
    return out or [pose]
