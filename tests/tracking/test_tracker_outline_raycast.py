"""The projected outline of a truncated cone against a brute-force ray cast through the real camera.

For each predicted outline point, pixels are stepped along the outline's image normal in
0.02 px steps; each pixel is back-projected (distortion undone by ``Camera.rays_world``) and
its ray intersected analytically with the capped truncated cone. The predicted point must sit
where the rays change from hitting the cone to missing it.
"""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.geometry.camera import Camera
from armtrack.geometry.outline import cone_outline
from armtrack.io.setup import paper_camera

STEP_PX = 0.02
REACH_PX = 1.5


def rays_hit_capped_cone(
    origin_world: np.ndarray, rays_world: np.ndarray, start: np.ndarray, end: np.ndarray, r0: float, r1: float
) -> np.ndarray:
    """(N,) bool: does the ray ``origin + t d`` (t > 0) meet the solid truncated cone?

    The solid is ``{X : 0 <= s <= L, |X_perp| <= r0 + k s}`` with ``s`` the axial coordinate of
    ``X - start`` and ``k = (r1 - r0) / L``. Along a ray, ``s`` is linear in ``t`` and
    ``f(t) = |X_perp|^2 - (r0 + k s)^2`` is quadratic; the ray hits the solid exactly when the
    minimum of ``f`` over the ``t`` interval where ``0 <= s <= L`` (and ``t > 0``) is at most 0.
    """
    axis = end - start
    length = float(np.linalg.norm(axis))
    u = axis / length
    k = (r1 - r0) / length
    p = origin_world - start  # (3,)
    d = rays_world  # (N, 3)
    ps = float(p @ u)
    ds = d @ u  # (N,)
    p_perp = p - ps * u
    d_perp = d - ds[:, None] * u
    # f(t) = a t^2 + b t + c
    a = (d_perp * d_perp).sum(axis=1) - (k * ds) ** 2
    b = 2.0 * (d_perp @ p_perp) - 2.0 * (r0 + k * ps) * k * ds
    c = float(p_perp @ p_perp) - (r0 + k * ps) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t_a = (0.0 - ps) / ds
        t_b = (length - ps) / ds
    lo = np.maximum(np.minimum(t_a, t_b), 0.0)
    hi = np.maximum(t_a, t_b)
    parallel = np.abs(ds) < 1e-12
    inside_slab = (ps >= 0.0) & (ps <= length)
    lo = np.where(parallel, 0.0, lo)
    hi = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), hi)

    def f(t: np.ndarray) -> np.ndarray:
        result: np.ndarray = (a * t + b) * t + c
        return result

    candidates = [f(lo), np.where(np.isfinite(hi), f(np.where(np.isfinite(hi), hi, 0.0)), np.inf)]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_v = -b / (2.0 * a)
    vertex_in = (a > 0) & (t_v > lo) & (t_v < hi)
    candidates.append(np.where(vertex_in, f(np.where(vertex_in, t_v, 0.0)), np.inf))
    f_min = np.minimum.reduce(candidates)
    hit: np.ndarray = (hi >= lo) & (f_min <= 0.0)
    return hit


def edge_offsets_px(
    camera: Camera,
    cone: tuple[np.ndarray, np.ndarray, float, float],
    curve_uv: np.ndarray,
    centre_uv: np.ndarray,
) -> np.ndarray:
    """(K,) signed distance (px, positive outward) from each interior point of the polyline
    ``curve_uv`` (K + 2, 2) to where the ray cast along its normal changes from hit to miss."""
    start, end, r0, r1 = cone
    tangent = curve_uv[2:] - curve_uv[:-2]
    pts = curve_uv[1:-1]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal *= np.sign(((pts - centre_uv) * normal).sum(axis=1))[:, None]
    steps = np.arange(-REACH_PX, REACH_PX + STEP_PX / 2, STEP_PX)  # (S,)
    probe = pts[:, None, :] + steps[None, :, None] * normal[:, None, :]
    rays = camera.rays_world(probe.reshape(-1, 2))
    hit = rays_hit_capped_cone(camera.position, rays, start, end, r0, r1).reshape(len(pts), len(steps))
    # inside at the inner end, outside at the outer end, and a single change between
    assert hit[:, 0].all() and not hit[:, -1].any()
    changes = np.diff(hit.astype(int), axis=1)
    assert (np.abs(changes).sum(axis=1) == 1).all()
    last_hit = np.argmax(changes == -1, axis=1)
    result: np.ndarray = steps[last_hit] + STEP_PX / 2.0
    return result


def _random_cones(
    rng: np.random.Generator, camera: Camera, count: int
) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    cones: list[tuple[np.ndarray, np.ndarray, float, float]] = []
    while len(cones) < count:
        start = rng.uniform(-0.25, 0.25, 3) + np.array([0.1, 0.0, -0.1])
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        view = start - camera.position
        view /= np.linalg.norm(view)
        if abs(float(axis @ view)) > np.cos(np.radians(25.0)):
            continue  # nearly end-on
        end = start + rng.uniform(0.2, 0.32) * axis
        r0, r1 = float(rng.uniform(0.03, 0.06)), float(rng.uniform(0.02, 0.05))
        uv, front = camera.project(np.stack([start, end]))
        if not front.all() or not (
            (uv > 40).all() and (uv[:, 0] < camera.width - 40).all() and (uv[:, 1] < camera.height - 40).all()
        ):
            continue
        cones.append((start, end, r0, r1))
    return cones


@pytest.mark.parametrize("seed", [0, 1])
def test_outline_agrees_with_a_ray_cast(seed: int) -> None:
    camera = paper_camera()
    assert camera.has_distortion
    rng = np.random.default_rng(seed)
    worst_edge = 0.0
    worst_cap = 0.0
    for start, end, r0, r1 in _random_cones(rng, camera, 6):
        outline = cone_outline(camera, start, end, r0, r1, edge_points=24, cap_points=24)
        assert outline.ok
        centre_uv = outline.polygon().mean(axis=0)
        for edge in outline.edges_uv_px:
            # leave out the end points, where the edge meets the caps and the normal turns
            off = edge_offsets_px(camera, (start, end, r0, r1), edge[1:-1], centre_uv)
            worst_edge = max(worst_edge, float(np.abs(off).max()))
        for cap in outline.caps_uv_px:
            off = edge_offsets_px(camera, (start, end, r0, r1), cap[1:-1], centre_uv)
            worst_cap = max(worst_cap, float(np.abs(off).max()))
    # the step is 0.02 px: a correct outline is within half a step plus the undistortion's error
    assert worst_edge < 0.05
    assert worst_cap < 0.05


def test_ray_cast_itself_on_a_cylinder_seen_side_on() -> None:
    """The hit test: a cylinder of radius 0.04 m at 1 m, seen side on by a pinhole, is 2 x 0.04 m wide."""
    start, end = np.array([1.0, -0.2, 0.0]), np.array([1.0, 0.2, 0.0])
    origin = np.zeros(3)
    z = np.linspace(-0.06, 0.06, 1201)
    # rays toward the points (1, 0, z): the tangent rays are at z = +-0.04 / sqrt(1 - 0.04^2)
    rays = np.stack([np.ones_like(z), np.zeros_like(z), z], axis=1)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    hit = rays_hit_capped_cone(origin, rays, start, end, 0.04, 0.04)
    half = 0.04 / np.sqrt(1 - 0.04**2)
    np.testing.assert_array_equal(hit, np.abs(z) <= half)
    # beyond the caps: a ray along +y from the axis side misses a cylinder that ends at y = 0.2
    miss = rays_hit_capped_cone(
        np.array([1.0, 0.3, 0.0]), np.array([[0.0, 1.0, 0.0]]), start, end, 0.04, 0.04
    )
    assert not miss[0]
