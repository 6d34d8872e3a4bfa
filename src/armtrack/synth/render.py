"""A numpy ray caster for the synthetic world.

Each pixel casts one ray through the camera's lens model (``Camera.rays_world``, so the
images carry the setup's distortion). The room and the still parts of the person are cast
once per sequence; per frame only the pixels near the tracked arm's projection are cast,
plus shadow rays from the room and body toward the light where the arm may shadow them.
Shading is Lambert plus ambient with a point light and cast shadows; then a slight optical
blur, per-frame gain flicker and sensor noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.geometry.arm import ArmShape
from armtrack.geometry.camera import Camera
from armtrack.synth.primitives import Primitive, any_hit, nearest_hit
from armtrack.synth.scene import (
    SKIN,
    SLEEVE,
    Look,
    Room,
    arm_primitives,
    other_arm_primitives,
    other_shoulder,
    room_hit,
    static_body,
)

FloatArray = NDArray[np.float64]
F32Array = NDArray[np.float32]


@dataclass(frozen=True)
class RenderOptions:
    """Image effects. Noise in grey levels (std), flicker as the std of a relative gain."""

    shadows: bool = True
    noise: float = 2.0
    flicker: float = 0.01
    optical_blur_px: float = 0.6
    shadow_softness_px: float = 1.2
    jpeg_quality: int | None = None


@dataclass(frozen=True, eq=False)
class OtherArm3d:
    """The other arm at one instant, where it moves: joint centres and hand direction (3,)."""

    elbow: FloatArray
    wrist: FloatArray
    hand_dir: FloatArray


@dataclass(frozen=True, eq=False)
class ArmPose3d:
    """What the renderer needs of the tracked arm at one instant: joint centres and hand direction
    (3,); and of the other arm where it moves (None: it hangs still, drawn with the body)."""

    elbow: FloatArray
    wrist: FloatArray
    hand_dir: FloatArray
    other: OtherArm3d | None = None


class Renderer:
    """Renders frames of one sequence; the static parts are cast in the constructor.

    Parameters
    ----------
    camera : Camera
    shape : ArmShape
    options : RenderOptions
    look : Look
        The scene's colours and light (default: the scene every figure was made in).
    room : Room
    """

    def __init__(
        self,
        camera: Camera,
        shape: ArmShape,
        options: RenderOptions | None = None,
        look: Look | None = None,
        room: Room | None = None,
        *,
        other_arm_moves: bool = False,
        long_sleeves: bool = False,
    ):
        options = options if options is not None else RenderOptions()
        look = look if look is not None else Look()
        room = room if room is not None else Room()
        self.camera = camera
        self.shape = shape
        self.options = options
        self.light = shape.shoulder_world + np.asarray(look.lighting.light_rel, dtype=float)
        #: The light's distance from the shoulder, where its falloff is 1.
        self._ref_dist = float(np.linalg.norm(self.light - shape.shoulder_world))
        self.look = look
        self.albedo = look.albedo_table()
        h, w = camera.height, camera.width
        cols, rows = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        # one ray per pixel through the lens model: computed once per sequence
        self.rays = camera.rays_world(np.stack([cols.ravel(), rows.ravel()], axis=1)).reshape(h, w, 3)
        self.origin = camera.position.copy()
        #: Without the other arm where it moves: that is drawn per frame, with the tracked arm.
        self.forearm = SLEEVE if long_sleeves else SKIN
        self.body = static_body(shape, other_arm=not other_arm_moves, forearm=self.forearm)
        self.other_shoulder = other_shoulder(shape)
        self._cast_static(room)

    # ------------------------------------------------------------------ static layers
    def _shade(
        self, pts: FloatArray, normals: FloatArray, albedo: FloatArray, visible: NDArray[np.bool_] | None
    ) -> tuple[FloatArray, FloatArray]:
        """Ambient and diffuse radiance (M, 3) in grey levels; diffuse already includes ``visible``."""
        to_light = self.light - pts
        dist = np.linalg.norm(to_light, axis=1)
        ndotl = np.maximum(np.einsum("ij,ij->i", normals, to_light) / dist, 0.0)
        falloff = np.minimum((self._ref_dist / dist) ** 2, 1.6)
        diffuse = self.look.lighting.diffuse * ndotl * falloff
        if visible is not None:
            diffuse = diffuse * visible
        amb = 255.0 * albedo * self.look.lighting.ambient * np.asarray(self.look.lighting.ambient_bgr)
        dif = 255.0 * albedo * diffuse[:, None]
        return amb, dif

    def _cast_static(self, room: Room) -> None:
        h, w = self.camera.height, self.camera.width
        rays = self.rays.reshape(-1, 3)
        t_room, n_room, alb_room = room_hit(room, self.origin, rays, self.shape.shoulder_world, self.look)
        p_room = self.origin + rays * t_room[:, None]
        amb, dif = self._shade(p_room, n_room, alb_room, None)
        self.empty = (amb + dif).reshape(h, w, 3).astype(np.float32)

        t_body, n_body, mat = nearest_hit(self.body, self.origin, rays)
        on_body = t_body < t_room
        t = np.where(on_body, t_body, t_room)
        pts = self.origin + rays * t[:, None]
        normals = np.where(on_body[:, None], n_body, n_room)
        albedo = np.where(on_body[:, None], self.albedo[np.maximum(mat, 0)], alb_room)
        to_light = self.light - pts
        dist = np.linalg.norm(to_light, axis=1)
        dirs = to_light / dist[:, None]
        if self.options.shadows:
            lit = ~any_hit(self.body, pts, dirs, dist)
        else:
            lit = np.ones(len(pts), dtype=bool)
        amb, dif = self._shade(pts, normals, albedo, lit)
        self.person = (amb + dif).reshape(h, w, 3).astype(np.float32)
        self.t_static = t.reshape(h, w)
        self.pts_static = pts.reshape(h, w, 3)
        # what the arm's shadow takes away at each static point (zero where already in shadow)
        self.diffuse_static = dif.reshape(h, w, 3).astype(np.float32)
        self.light_dirs = (-dirs).reshape(h, w, 3).astype(np.float32)  # from the light to the point
        self.light_dist = dist.reshape(h, w)

    # ------------------------------------------------------------------ the arm
    def _arm_prims(self, pose: ArmPose3d) -> list[Primitive]:
        return arm_primitives(
            self.shape, self.shape.shoulder_world, pose.elbow, pose.wrist, pose.hand_dir, forearm=self.forearm
        )

    def _bbox(self, prims: list[Primitive]) -> tuple[int, int, int, int]:
        """Pixel box (x0, y0, x1, y1), exclusive ends, holding the projection of ``prims``."""
        cam = self.camera
        centres = np.array([p.bound()[0] for p in prims])
        radii = np.array([p.bound()[1] for p in prims])
        depth = cam.world_to_camera(centres)[:, 2]
        if np.any(depth < radii + 0.05):
            return 0, 0, cam.width, cam.height
        uv, _ = cam.project(centres)
        # barrel distortion shrinks sizes toward the edges, so the pinhole size is an upper bound
        r_px = 1.15 * cam.fx * radii / (depth - radii) + 3.0
        x0 = int(np.clip(np.floor(np.min(uv[:, 0] - r_px)), 0, cam.width))
        x1 = int(np.clip(np.ceil(np.max(uv[:, 0] + r_px)) + 1, 0, cam.width))
        y0 = int(np.clip(np.floor(np.min(uv[:, 1] - r_px)), 0, cam.height))
        y1 = int(np.clip(np.ceil(np.max(uv[:, 1] + r_px)) + 1, 0, cam.height))
        return x0, y0, x1, y1

    def _occluders(self, prims: list[Primitive], centre: FloatArray, radius: float) -> list[Primitive]:
        """The primitives that may lie between a sphere (centre, radius) and the light."""
        seg = self.light - centre
        seg_len2 = float(seg @ seg)
        out = []
        for p in prims:
            c, r = p.bound()
            s = float(np.clip((c - centre) @ seg / seg_len2, 0.0, 1.0))
            if np.linalg.norm(centre + s * seg - c) < r + radius:
                out.append(p)
        return out

    def _other_prims(self, pose: ArmPose3d) -> list[Primitive]:
        o = pose.other
        if o is None:
            return []
        return other_arm_primitives(self.other_shoulder, o.elbow, o.wrist, o.hand_dir, forearm=self.forearm)

    def _arm_layer(self, pose: ArmPose3d, frame: F32Array) -> None:
        """Draw the arm (and the other arm where it moves) and their shadows into ``frame``
        (H, W, 3) float32 in place."""
        prims = self._arm_prims(pose)
        other = self._other_prims(pose)
        # the arms' shadows on the room and the body
        if self.options.shadows:
            self._arm_shadow([prims, other] if other else [prims], frame)
        depth = self.t_static
        if other:
            depth = self.t_static.copy()
            self._draw(other, prims + other, frame, depth)
        self._draw(prims, prims + other, frame, depth)

    def _draw(
        self, prims: list[Primitive], casters: list[Primitive], frame: F32Array, depth: FloatArray
    ) -> None:
        """Draw ``prims`` where they lie in front of ``depth`` (H, W), which is updated there;
        ``casters`` (with the body near them) may shadow them."""
        x0, y0, x1, y1 = self._bbox(prims)
        if x1 <= x0 or y1 <= y0:
            return
        rays = self.rays[y0:y1, x0:x1].reshape(-1, 3)
        t, n, mat = nearest_hit(prims, self.origin, rays)
        front = t < depth[y0:y1, x0:x1].ravel()
        if not np.any(front):
            return
        if depth is not self.t_static:
            window = depth[y0:y1, x0:x1].reshape(-1)
            window[front] = t[front]
            depth[y0:y1, x0:x1] = window.reshape(y1 - y0, x1 - x0)
        t, n, mat, rays = t[front], n[front], mat[front], rays[front]
        pts = self.origin + rays * t[:, None]
        albedo = self.albedo[mat]
        visible = None
        if self.options.shadows:
            to_light = self.light - pts
            dist = np.linalg.norm(to_light, axis=1)
            centre, radius = self._arm_bound(prims)
            occ = self._occluders(self.body, centre, radius) + casters
            visible = ~any_hit(occ, pts, to_light / dist[:, None], dist)
        amb, dif = self._shade(pts, n, albedo, visible)
        patch = frame[y0:y1, x0:x1].reshape(-1, 3)
        patch[front] = (amb + dif).astype(np.float32)
        frame[y0:y1, x0:x1] = patch.reshape(y1 - y0, x1 - x0, 3)

    @staticmethod
    def _arm_bound(prims: list[Primitive]) -> tuple[FloatArray, float]:
        centres = np.array([p.bound()[0] for p in prims])
        radii = np.array([p.bound()[1] for p in prims])
        lo = (centres - radii[:, None]).min(axis=0)
        hi = (centres + radii[:, None]).max(axis=0)
        centre = 0.5 * (lo + hi)
        return centre, float(np.max(np.linalg.norm(centres - centre, axis=1) + radii))

    def _shadowed(
        self, prims: list[Primitive]
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], tuple[int, int, int, int]] | None:
        """Rows and columns of the static points that ``prims`` shadow, and the box (r0, r1, c0,
        c1, exclusive ends) of the points tested (None: none shadowed)."""
        centre, radius = self._arm_bound(prims)
        to_c = centre - self.light
        dist_c = float(np.linalg.norm(to_c))
        if dist_c <= radius:
            return None
        cos_cone = np.sqrt(1.0 - (radius / dist_c) ** 2)
        cand = (self.light_dirs @ (to_c / dist_c).astype(np.float32)) > cos_cone
        cand &= self.light_dist > dist_c - radius
        rows, cols = np.nonzero(cand)
        if len(rows) == 0:
            return None
        pts = self.pts_static[rows, cols]
        dirs = -self.light_dirs[rows, cols].astype(float)
        shadow = any_hit(prims, pts, dirs, self.light_dist[rows, cols])
        if not np.any(shadow):
            return None
        return (
            rows[shadow],
            cols[shadow],
            (int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1),
        )

    def _arm_shadow(self, groups: list[list[Primitive]], frame: F32Array) -> None:
        """Take the light off the static points that any group of primitives shadows (each
        group is culled by its own bounding sphere)."""
        hits = [h for h in (self._shadowed(g) for g in groups) if h is not None]
        if not hits:
            return
        rows = np.concatenate([h[0] for h in hits])
        cols = np.concatenate([h[1] for h in hits])
        r0, r1 = min(h[2][0] for h in hits), max(h[2][1] for h in hits)
        c0, c1 = min(h[2][2] for h in hits), max(h[2][3] for h in hits)
        mask = np.zeros((r1 - r0, c1 - c0), dtype=np.float32)
        mask[rows - r0, cols - c0] = 1.0
        # a real light has some size: soften the hard point-light edge
        soft = self.options.shadow_softness_px
        pad = int(np.ceil(3 * soft)) if soft > 0 else 0
        r0p, r1p = max(r0 - pad, 0), min(r1 + pad, frame.shape[0])
        c0p, c1p = max(c0 - pad, 0), min(c1 + pad, frame.shape[1])
        big = np.zeros((r1p - r0p, c1p - c0p), dtype=np.float32)
        big[r0 - r0p : r1 - r0p, c0 - c0p : c1 - c0p] = mask
        if soft > 0:
            big = cv2.GaussianBlur(big, (0, 0), soft)
        frame[r0p:r1p, c0p:c1p] -= self.diffuse_static[r0p:r1p, c0p:c1p] * big[:, :, None]

    # ------------------------------------------------------------------ frames
    def radiance(self, poses: list[ArmPose3d] | None) -> F32Array:
        """Noise-free radiance (H, W, 3) float32, BGR grey levels; ``None`` for the empty room.

        Several poses are averaged (motion blur over the exposure).
        """
        if poses is None:
            return self.empty.copy()
        acc: F32Array | None = None
        for pose in poses:
            frame = self.person.copy()
            self._arm_layer(pose, frame)
            acc = frame if acc is None else acc + frame
        assert acc is not None
        result: F32Array = acc / np.float32(len(poses))
        return result

    def finish(
        self,
        radiance: F32Array,
        rng: np.random.Generator,
        channel_gains: tuple[float, float, float] | None = None,
    ) -> NDArray[np.uint8]:
        """Camera effects on a radiance image: optical blur, the channels' gains (auto exposure
        and white balance, B, G, R), gain flicker, noise, 8 bits, JPEG."""
        opt = self.options
        img: F32Array = radiance
        if opt.optical_blur_px > 0:
            img = np.asarray(cv2.GaussianBlur(img, (0, 0), opt.optical_blur_px), dtype=np.float32)
        gain = 1.0 + opt.flicker * float(rng.standard_normal()) if opt.flicker > 0 else 1.0
        if channel_gains is not None:
            img = img * (np.float32(gain) * np.asarray(channel_gains, dtype=np.float32))
        else:
            img = img * np.float32(gain)
        if opt.noise > 0:
            img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(opt.noise)
        out: NDArray[np.uint8] = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        if opt.jpeg_quality is not None:
            ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(opt.jpeg_quality)])
            if ok:
                out = np.asarray(cv2.imdecode(buf, cv2.IMREAD_COLOR), dtype=np.uint8)
        return out
