"""The synthetic scene: a room, a standing person, and the tracked arm's own shapes.

Everything is placed relative to the tracked shoulder (the world origin of FORMATS.md when
``[arm] shoulder`` is zero). The person faces the camera (+x); for a right arm the body's
midline lies at y = +0.18 m and the other shoulder at y = +0.36 m (mirrored for a left arm).
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armtrack.geometry.arm import ArmShape
from armtrack.synth.motion import palm_normals
from armtrack.synth.primitives import Ellipsoid, Primitive, RoundCone, Sphere, ellipsoid_along

FloatArray = NDArray[np.float64]

# Materials: indices into ``Look.albedo_bgr``.
SHIRT, SKIN, TROUSERS, HAIR, SHOES, SLEEVE = 0, 1, 2, 3, 4, 5

BGR = tuple[float, float, float]

#: The default scene's albedos (BGR, 0..1), one per material.
DEFAULT_ALBEDO_BGR: tuple[BGR, ...] = (
    (0.62, 0.36, 0.18),  # shirt: muted blue
    (0.42, 0.56, 0.82),  # skin
    (0.22, 0.20, 0.19),  # trousers: charcoal
    (0.07, 0.10, 0.16),  # hair: dark brown
    (0.10, 0.10, 0.11),  # shoes
    (0.58, 0.33, 0.16),  # sleeve: the shirt, a shade darker
)

#: Shoulder height above the floor, metres (a standing adult).
SHOULDER_HEIGHT_M = 1.42


@dataclass(frozen=True)
class Lighting:
    """A point light (position relative to the shoulder, metres) plus ambient light, the
    ambient's colour relative to the light's as BGR factors (light bounced off the room's walls
    is seldom the lamp's own colour, so a shadow's chroma is not quite the lit surface's)."""

    light_rel: tuple[float, float, float] = (1.7, 1.1, 1.4)
    ambient: float = 0.36
    diffuse: float = 0.78
    ambient_bgr: tuple[float, float, float] = (1.0, 1.0, 1.0)


#: Skin albedos (BGR, 0..1) from light to dark, between which :func:`drawn_look` picks.
SKIN_TONES_BGR: tuple[BGR, ...] = (
    (0.58, 0.70, 0.92),
    (0.42, 0.56, 0.82),
    (0.30, 0.44, 0.64),
    (0.18, 0.29, 0.46),
    (0.10, 0.16, 0.28),
)


@dataclass(frozen=True)
class Look:
    """What the scene looks like: the person's colours (BGR albedos, 0..1, one per material:
    shirt, skin, trousers, hair, shoes, sleeve), the walls' and the floor's base colours (their
    texture is kept) and the light. The defaults are the scene every test and figure was made in."""

    albedo_bgr: tuple[BGR, ...] = DEFAULT_ALBEDO_BGR
    back_wall: BGR = (0.70, 0.77, 0.80)
    side_wall: BGR = (0.62, 0.72, 0.66)
    floor: BGR = (0.24, 0.40, 0.58)
    lighting: Lighting = Lighting()

    def albedo_table(self) -> FloatArray:
        """The person's albedos as an (n_materials, 3) array, indexed by material."""
        return np.asarray(self.albedo_bgr, dtype=float)


def drawn_look(seed: int) -> Look:
    """Another scene's colours and light, drawn from ``seed`` (0: the default :class:`Look`):
    a skin tone between light and dark; a shirt of any hue, pale to dark, grey to saturated (so
    at times of the skin's or the wall's colour); trousers, hair and shoes dark or not; walls and
    floor of other tints; the light elsewhere in front of the person, brighter or dimmer, with
    more or less ambient light (harder or softer shadows)."""
    if seed == 0:
        return Look()
    rng = np.random.default_rng([seed, 0x100C])

    def hsv(h: float, s: float, v: float) -> BGR:
        r, g, b = colorsys.hsv_to_rgb(h, s, v)
        return (b, g, r)

    k = rng.uniform(0.0, len(SKIN_TONES_BGR) - 1)
    lo, hi = SKIN_TONES_BGR[int(k)], SKIN_TONES_BGR[min(int(k) + 1, len(SKIN_TONES_BGR) - 1)]
    f = k - int(k)
    skin = (lo[0] + f * (hi[0] - lo[0]), lo[1] + f * (hi[1] - lo[1]), lo[2] + f * (hi[2] - lo[2]))
    shirt = hsv(rng.uniform(), rng.uniform(0.0, 0.85), rng.uniform(0.15, 0.92))
    sleeve = (0.92 * shirt[0], 0.92 * shirt[1], 0.92 * shirt[2])
    trousers = hsv(rng.uniform(), rng.uniform(0.0, 0.6), rng.uniform(0.08, 0.6))
    hair = hsv(rng.uniform(0.02, 0.12), rng.uniform(0.3, 0.8), rng.uniform(0.05, 0.6))
    shoes = hsv(rng.uniform(), rng.uniform(0.0, 0.5), rng.uniform(0.05, 0.5))
    back = hsv(rng.uniform(), rng.uniform(0.0, 0.35), rng.uniform(0.45, 0.92))
    side = hsv(rng.uniform(), rng.uniform(0.0, 0.35), rng.uniform(0.45, 0.92))
    floor = hsv(rng.uniform(), rng.uniform(0.1, 0.6), rng.uniform(0.2, 0.7))
    ambient = float(rng.uniform(0.2, 0.5))
    light_rel = (float(rng.uniform(1.0, 2.5)), float(rng.uniform(-1.6, 1.6)), float(rng.uniform(0.4, 2.0)))
    diffuse = float(rng.uniform(0.95, 1.25) - ambient)
    # the ambient cooler or warmer than the lamp, a little greener or more magenta (drawn last,
    # so that the draws above are those of the looks without it)
    cool, green = float(rng.uniform(-0.08, 0.08)), float(rng.uniform(-0.03, 0.03))
    tint = (1.0 + cool, 1.0 + green, 1.0 - cool)
    lighting = Lighting(light_rel=light_rel, ambient=ambient, diffuse=diffuse, ambient_bgr=tint)
    return Look((shirt, skin, trousers, hair, shoes, sleeve), back, side, floor, lighting)


def _v(x: float, y: float, z: float) -> FloatArray:
    return np.array([x, y, z], dtype=float)


def static_body(shape: ArmShape, *, other_arm: bool = True, forearm: int = SKIN) -> list[Primitive]:
    """The person without the tracked arm: torso, hips, legs, neck, head and, with
    ``other_arm``, the other arm hanging at the side (without it, the arm is drawn per frame:
    :func:`other_arm_primitives`), its forearm of material ``forearm``."""
    s = shape.shoulder_world
    m = -shape.side_sign  # +1: the midline is toward +y
    c = 0.18 * m
    o = 0.36 * m

    def p(x: float, y: float, z: float) -> FloatArray:
        return s + _v(x, y, z)

    eye = np.eye(3)
    prims: list[Primitive] = [
        Ellipsoid(p(-0.04, c, -0.19), eye, _v(0.11, 0.185, 0.25), SHIRT),  # chest
        Ellipsoid(p(-0.05, c, -0.47), eye, _v(0.10, 0.165, 0.23), SHIRT),  # belly
        Ellipsoid(p(-0.05, c, -0.72), eye, _v(0.11, 0.18, 0.14), TROUSERS),  # pelvis
        RoundCone(p(-0.01, 0.0, -0.01), p(-0.01, o, -0.01), 0.05, 0.05, SHIRT),  # shoulder line
        Sphere(p(0.0, o, 0.0), 0.056, SHIRT),  # other deltoid
        RoundCone(p(-0.04, c, -0.02), p(-0.03, c, 0.13), 0.056, 0.05, SKIN),  # neck
        Ellipsoid(p(-0.01, c, 0.24), eye, _v(0.095, 0.078, 0.118), SKIN),  # head
        Ellipsoid(p(-0.035, c, 0.275), eye, _v(0.085, 0.083, 0.10), HAIR),  # hair cap
        Sphere(p(0.08, c + 0.03, 0.245), 0.011, HAIR),  # eyes: a hint of a face
        Sphere(p(0.08, c - 0.03, 0.245), 0.011, HAIR),
    ]
    if other_arm:
        # hanging at the side, slightly bent
        sh_o = other_shoulder(shape)
        el_o = p(-0.02, o + 0.04 * m, -0.29)
        wr_o = p(0.09, o + 0.03 * m, -0.53)
        fo_o = (wr_o - el_o) / np.linalg.norm(wr_o - el_o)
        prims += other_arm_primitives(sh_o, el_o, wr_o, fo_o, _v(1.0, 0.0, 0.0), forearm=forearm)
    # legs down to the floor
    floor = -SHOULDER_HEIGHT_M
    for dy in (-0.09, 0.09):
        hip = p(-0.05, c + dy, -0.76)
        knee = p(-0.02, c + 1.1 * dy, -0.76 - 0.44)
        ankle = p(-0.05, c + 1.1 * dy, floor + 0.09)
        prims += [
            RoundCone(hip, knee, 0.085, 0.06, TROUSERS),
            RoundCone(knee, ankle, 0.058, 0.042, TROUSERS),
            ellipsoid_along(
                ankle + _v(0.07, 0.0, -0.045), _v(1, 0, 0), _v(0, 1, 0), (0.12, 0.045, 0.045), SHOES
            ),
        ]
    return prims


#: The other arm's segment lengths (shoulder to elbow, elbow to wrist), metres.
OTHER_ARM_LENGTHS = (0.29, 0.26)


def other_shoulder(shape: ArmShape) -> FloatArray:
    """The other arm's shoulder joint, world frame."""
    return shape.shoulder_world + _v(0.0, -0.36 * shape.side_sign, 0.0)


def other_arm_primitives(
    shoulder: FloatArray,
    elbow: FloatArray,
    wrist: FloatArray,
    hand_dir: FloatArray,
    palm_side: FloatArray | None = None,
    *,
    forearm: int = SKIN,
) -> list[Primitive]:
    """The other (untracked) arm: plain cones and a flat hand, joint centres in the world frame;
    the hand is broad along ``palm_side`` (default: level, square to the hand's direction), the
    forearm of material ``forearm`` (bare skin, or a long sleeve)."""
    side = np.cross(hand_dir, _v(0.0, 0.0, 1.0)) if palm_side is None else palm_side
    if float(np.linalg.norm(side)) < 1e-6:
        side = _v(1.0, 0.0, 0.0)
    return [
        RoundCone(shoulder, elbow, 0.05, 0.04, SLEEVE),
        RoundCone(elbow, wrist, 0.038, 0.027, forearm),
        ellipsoid_along(wrist + 0.085 * hand_dir, hand_dir, side, (0.09, 0.045, 0.016), SKIN),
    ]


def arm_primitives(
    shape: ArmShape,
    shoulder: FloatArray,
    elbow: FloatArray,
    wrist: FloatArray,
    hand_dir: FloatArray,
    *,
    forearm: int = SKIN,
) -> list[Primitive]:
    """The tracked arm as the renderer sees it: rounded, bulging segments and a flat hand with a thumb.

    Parameters
    ----------
    shoulder, elbow, wrist : (3,) arrays
        Joint centres, world frame, metres.
    hand_dir : (3,) array
        Unit direction from the wrist to the hand tip (which lies at ``hand_length`` along it).
    forearm : int
        The forearm's material: bare skin, or a long sleeve (``SLEEVE``).
    """
    r_s, r_e = shape.upper_arm_diameter[0] / 2, shape.upper_arm_diameter[1] / 2
    r_fe, r_fw = shape.forearm_diameter[0] / 2, shape.forearm_diameter[1] / 2
    l1, l2, lh = shape.upper_arm_length, shape.forearm_length, shape.hand_length
    up = (elbow - shoulder) / l1
    fo = (wrist - elbow) / l2
    palm = palm_normals(up[None], fo[None], shape.side_sign)[0]
    palm = palm - (palm @ hand_dir) * hand_dir
    palm /= np.linalg.norm(palm)
    thumb_side = -shape.side_sign * np.cross(fo, palm)
    thumb_side = thumb_side - (thumb_side @ hand_dir) * hand_dir
    thumb_side /= max(float(np.linalg.norm(thumb_side)), 1e-9)
    hand_w = 0.85 * shape.forearm_diameter[1]  # half-width of the palm
    thumb_axis = hand_dir + 0.9 * thumb_side
    return [
        RoundCone(shoulder, elbow, r_s, 0.95 * r_e, SLEEVE),
        # biceps/triceps bulge: the sleeve is fuller than a straight cone at mid-arm
        ellipsoid_along(
            shoulder + 0.45 * l1 * up, up, palm, (0.33 * l1, 1.08 * (r_s + r_e) / 2, r_s * 0.98), SLEEVE
        ),
        RoundCone(elbow, wrist, 0.92 * r_fe, 0.9 * r_fw, forearm),
        # forearm muscles bulge just below the elbow
        ellipsoid_along(elbow + 0.3 * l2 * fo, fo, thumb_side, (0.3 * l2, 1.05 * r_fe, 0.9 * r_fe), forearm),
        ellipsoid_along(
            wrist + 0.5 * lh * hand_dir, hand_dir, thumb_side, (0.5 * lh, hand_w, 0.35 * hand_w), SKIN
        ),
        ellipsoid_along(
            wrist + 0.22 * lh * hand_dir + 0.9 * hand_w * thumb_side + 0.2 * hand_w * palm,
            thumb_axis,
            palm,
            (0.28 * lh, 0.28 * hand_w, 0.3 * hand_w),
            SKIN,
        ),
    ]


# ---------------------------------------------------------------------------- the room
@dataclass(frozen=True)
class Room:
    """Axis-aligned walls relative to the shoulder, metres."""

    back_x: float = -0.60
    front_x: float = 3.0
    right_y: float = -1.10  # the person's right: image left
    left_y: float = 1.70
    floor_z: float = -SHOULDER_HEIGHT_M
    ceiling_z: float = 1.20


def _waves(u: FloatArray, v: FloatArray, seed: int, n: int, scale: float) -> FloatArray:
    """Smooth pseudo-random texture in [-1, 1] from a sum of ``n`` plane waves of wavelength ~``scale`` m."""
    rng = np.random.default_rng(seed)
    out = np.zeros_like(u)
    for _ in range(n):
        ang = rng.uniform(0, np.pi)
        k = 2 * np.pi / (scale * rng.uniform(0.5, 2.0))
        out += np.sin(k * (np.cos(ang) * u + np.sin(ang) * v) + rng.uniform(0, 2 * np.pi))
    result: FloatArray = out / np.sqrt(n / 2.0)
    return np.clip(result, -3.0, 3.0) / 3.0


def room_hit(
    room: Room, origin: FloatArray, dirs: FloatArray, shoulder: FloatArray, look: Look | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """First wall hit of each ray: distance (M,), normal (M, 3) and textured albedo (M, 3) BGR in
    0..1, the walls' and floor's base colours from ``look`` (default: :class:`Look`)."""
    look = look if look is not None else Look()
    o = np.asarray(origin, dtype=float) - shoulder
    planes = [  # (axis, position, inward normal sign, kind)
        (0, room.back_x, 1.0, "back"),
        (0, room.front_x, -1.0, "plain"),
        (1, room.right_y, 1.0, "side"),
        (1, room.left_y, -1.0, "plain"),
        (2, room.floor_z, 1.0, "floor"),
        (2, room.ceiling_z, -1.0, "ceiling"),
    ]
    m = len(dirs)
    best_t = np.full(m, np.inf)
    kind = np.full(m, -1)
    for k, (axis, pos, _, _) in enumerate(planes):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (pos - o[axis]) / dirs[:, axis]
        t = np.where(t > 0, t, np.inf)
        closer = t < best_t
        best_t = np.where(closer, t, best_t)
        kind = np.where(closer, k, kind)
    hit = o + dirs * best_t[:, None]
    normal = np.zeros((m, 3))
    albedo = np.zeros((m, 3))
    x, y, z = hit[:, 0], hit[:, 1], hit[:, 2]
    for k, (axis, _, sign, name) in enumerate(planes):
        sel = kind == k
        if not np.any(sel):
            continue
        normal[sel, axis] = sign
        xs, ys, zs = x[sel], y[sel], z[sel]
        if name == "back":
            base = np.array(look.back_wall)
            tex = 1.0 + 0.05 * _waves(ys, zs, 1, 12, 0.6) + 0.025 * _waves(ys, zs, 2, 16, 0.05)
            col = base[None] * tex[:, None]
            skirting = zs < room.floor_z + 0.10
            col[skirting] = [0.85, 0.86, 0.86]
            # a framed picture
            frame = (ys > 0.50) & (ys < 1.00) & (zs > -0.10) & (zs < 0.32)
            inner = (ys > 0.53) & (ys < 0.97) & (zs > -0.07) & (zs < 0.29)
            col[frame] = [0.12, 0.20, 0.28]
            pic = 0.5 + 0.5 * _waves(ys[inner], zs[inner], 3, 6, 0.25)
            col[inner] = np.stack([0.25 + 0.5 * pic, 0.45 + 0.2 * (1 - pic), 0.3 + 0.4 * pic**2], axis=1)
            # a power socket
            sock = (np.abs(ys + 0.70) < 0.04) & (np.abs(zs - (room.floor_z + 0.35)) < 0.04)
            col[sock] = [0.93, 0.93, 0.92]
        elif name == "side":
            base = np.array(look.side_wall)
            stripes = 0.04 * np.sign(np.sin(2 * np.pi * xs / 0.16))
            col = base[None] * (1.0 + stripes + 0.03 * _waves(xs, zs, 4, 10, 0.5))[:, None]
            door = (xs > 0.2) & (xs < 1.05) & (zs < room.floor_z + 2.05)
            col[door] = (
                np.array([0.30, 0.42, 0.55]) * (1.0 + 0.04 * _waves(xs[door], zs[door], 5, 8, 0.3))[:, None]
            )
        elif name == "floor":
            plank = np.floor(ys / 0.14)
            shade = 0.85 + 0.15 * np.sin(plank * 12.9898) ** 2
            grain = 1.0 + 0.08 * np.sin(xs * 40.0 + 3.0 * np.sin(plank * 7.0 + xs * 3.0))
            seam = np.abs(ys / 0.14 - np.round(ys / 0.14)) < 0.03
            col = np.array(look.floor)[None] * (shade * grain)[:, None]
            col[seam] *= 0.55
        elif name == "ceiling":
            col = np.full((len(xs), 3), 0.92)
        else:
            col = np.full((len(xs), 3), 0.75) * (1.0 + 0.03 * _waves(xs + ys, zs, 6, 8, 0.5))[:, None]
        albedo[sel] = np.clip(col, 0.0, 1.0)
    return best_t, normal, albedo
