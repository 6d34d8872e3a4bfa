"""Analytic ray-primitive intersections, vectorised over rays.

Every function takes ray origins ``(M, 3)`` (or one ``(3,)`` origin) and unit directions
``(M, 3)`` and returns the distance to the first hit in front of the origin, ``inf`` where
the ray misses, and the outward unit normal at the hit (rows of misses are arbitrary).
These shapes (round cones, ellipsoids, spheres, planes) are the renderer's own and are not
the tracker's truncated cones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Hits closer than this (metres) are ignored, so a shadow ray does not hit its own surface.
T_MIN_M = 1e-4


def _unit_rows(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    out: FloatArray = v / np.maximum(n, 1e-12)
    return out


@dataclass(frozen=True, eq=False)
class Sphere:
    centre: FloatArray  # (3,)
    radius: float
    material: int

    def bound(self) -> tuple[FloatArray, float]:
        return self.centre, self.radius

    def intersect(self, origin: FloatArray, dirs: FloatArray) -> FloatArray:
        oc = origin - self.centre
        b = np.einsum("...i,...i->...", np.broadcast_to(oc, dirs.shape), dirs)
        c = np.einsum("...i,...i->...", oc, oc) - self.radius**2
        disc = b * b - c
        ok = disc >= 0.0
        sq = np.sqrt(np.where(ok, disc, 0.0))
        t0 = -b - sq
        t1 = -b + sq
        t = np.where(t0 > T_MIN_M, t0, np.where(t1 > T_MIN_M, t1, np.inf))
        out: FloatArray = np.where(ok, t, np.inf)
        return out

    def normal_at(self, pts: FloatArray) -> FloatArray:
        out: FloatArray = (pts - self.centre) / self.radius
        return out


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """Centre ``(3,)``, orthonormal ``axes`` (3, 3) as rows, semi-axis lengths ``semi`` (3,)."""

    centre: FloatArray
    axes: FloatArray
    semi: FloatArray
    material: int

    def bound(self) -> tuple[FloatArray, float]:
        return self.centre, float(np.max(self.semi))

    def intersect(self, origin: FloatArray, dirs: FloatArray) -> FloatArray:
        # map to the unit sphere: x' = (axes @ (x - c)) / semi
        scale = self.axes / self.semi[:, None]
        o = (np.asarray(origin) - self.centre) @ scale.T
        d = dirs @ scale.T
        a = np.einsum("ij,ij->i", d, d)
        b = np.einsum("...i,...i->...", np.broadcast_to(o, d.shape), d)
        c = np.einsum("...i,...i->...", o, o) - 1.0
        disc = b * b - a * c
        ok = disc >= 0.0
        sq = np.sqrt(np.where(ok, disc, 0.0))
        t0 = (-b - sq) / a
        t1 = (-b + sq) / a
        t = np.where(t0 > T_MIN_M, t0, np.where(t1 > T_MIN_M, t1, np.inf))
        out: FloatArray = np.where(ok, t, np.inf)
        return out

    def normal_at(self, pts: FloatArray) -> FloatArray:
        # gradient of |x'|^2 in world coordinates
        local = (pts - self.centre) @ self.axes.T
        return _unit_rows((local / self.semi**2) @ self.axes)


@dataclass(frozen=True, eq=False)
class RoundCone:
    """The convex hull of two spheres: centres ``a``, ``b`` (3,), radii ``ra``, ``rb``.

    Intersection after I. Quilez's analytic round-cone routine.
    """

    a: FloatArray
    b: FloatArray
    ra: float
    rb: float
    material: int

    def bound(self) -> tuple[FloatArray, float]:
        return 0.5 * (self.a + self.b), 0.5 * float(np.linalg.norm(self.b - self.a)) + max(self.ra, self.rb)

    def intersect(self, origin: FloatArray, dirs: FloatArray) -> FloatArray:
        ra, rb = self.ra, self.rb
        ba = self.b - self.a
        oa = np.broadcast_to(np.asarray(origin) - self.a, dirs.shape)
        ob = np.broadcast_to(np.asarray(origin) - self.b, dirs.shape)
        rr = ra - rb
        m0 = float(ba @ ba)
        m1 = oa @ ba
        m2 = dirs @ ba
        m3 = np.einsum("ij,ij->i", dirs, oa)
        m5 = np.einsum("ij,ij->i", oa, oa)
        m6 = np.einsum("ij,ij->i", ob, dirs)
        m7 = np.einsum("ij,ij->i", ob, ob)
        d2 = m0 - rr * rr
        k2 = d2 - m2 * m2
        k1 = d2 * m3 - m1 * m2 + m2 * rr * ra
        k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra
        h = k1 * k1 - k0 * k2
        body_ok = (h >= 0.0) & (np.abs(k2) > 1e-12)
        with np.errstate(invalid="ignore", divide="ignore"):
            t_body = (-np.sqrt(np.where(body_ok, h, 0.0)) - k1) / np.where(body_ok, k2, 1.0)
        y = m1 - ra * rr + t_body * m2
        body_hit = body_ok & (y > 0.0) & (y < d2) & (t_body > T_MIN_M)
        h1 = m3 * m3 - m5 + ra * ra
        h2 = m6 * m6 - m7 + rb * rb
        t_a = np.where(h1 > 0.0, -m3 - np.sqrt(np.maximum(h1, 0.0)), np.inf)
        t_b = np.where(h2 > 0.0, -m6 - np.sqrt(np.maximum(h2, 0.0)), np.inf)
        t_a = np.where(t_a > T_MIN_M, t_a, np.inf)
        t_b = np.where(t_b > T_MIN_M, t_b, np.inf)
        cap_b = t_b < t_a
        t_cap = np.where(cap_b, t_b, t_a)
        out: FloatArray = np.where(body_hit, t_body, t_cap)
        return out

    def normal_at(self, pts: FloatArray) -> FloatArray:
        ba = self.b - self.a
        length = float(np.linalg.norm(ba))
        e = ba / length
        sin_t = (self.ra - self.rb) / length
        cos_t = np.sqrt(max(1.0 - sin_t * sin_t, 0.0))
        q = pts - self.a
        along = q @ e
        radial = _unit_rows(q - along[:, None] * e)
        n_body = cos_t * radial + sin_t * e
        # the body is tangent to cap A up to ra*sin and to cap B from length + rb*sin
        cap_a = along < self.ra * sin_t
        cap_b = along > length + self.rb * sin_t
        n = np.where(cap_a[:, None], q / self.ra, n_body)
        n = np.where(cap_b[:, None], (pts - self.b) / self.rb, n)
        return _unit_rows(n)


Primitive = Sphere | Ellipsoid | RoundCone


def ellipsoid_along(
    centre: FloatArray, axis: FloatArray, side: FloatArray, semi: tuple[float, float, float], material: int
) -> Ellipsoid:
    """An ellipsoid with its first semi-axis along ``axis`` and second along ``side`` (made orthogonal)."""
    e0 = np.asarray(axis, dtype=float)
    e0 = e0 / np.linalg.norm(e0)
    e1 = np.asarray(side, dtype=float) - (np.asarray(side) @ e0) * e0
    e1 = e1 / max(float(np.linalg.norm(e1)), 1e-12)
    e2 = np.cross(e0, e1)
    return Ellipsoid(
        np.asarray(centre, dtype=float), np.stack([e0, e1, e2]), np.array(semi, dtype=float), material
    )


def _near_bound(prim: Primitive, origins: FloatArray, dirs: FloatArray) -> NDArray[np.bool_]:
    """(M,) True where a ray passes through the primitive's bounding sphere (cheap culling)."""
    c, r = prim.bound()
    oc = c - origins
    proj = np.einsum("...i,...i->...", np.broadcast_to(oc, dirs.shape), dirs)
    d2 = np.einsum("...i,...i->...", oc, oc) - proj * proj
    out: NDArray[np.bool_] = (d2 < r * r) & (proj > -r)
    return out


def nearest_hit(
    prims: list[Primitive], origin: FloatArray, dirs: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """First hit over ``prims`` of rays from one origin (3,).

    Returns distance (M,) (inf for a miss), outward normal (M, 3) and material (M,) (-1 for a miss).
    """
    m = len(dirs)
    best_t = np.full(m, np.inf)
    best_k = np.full(m, -1, dtype=np.int64)
    for k, prim in enumerate(prims):
        idx = np.flatnonzero(_near_bound(prim, origin, dirs))
        if len(idx) == 0:
            continue
        t = prim.intersect(origin, dirs[idx])
        closer = t < best_t[idx]
        best_t[idx[closer]] = t[closer]
        best_k[idx[closer]] = k
    normals = np.zeros((m, 3))
    materials = np.full(m, -1, dtype=np.int64)
    for k, prim in enumerate(prims):
        idx = np.flatnonzero(best_k == k)
        if len(idx) == 0:
            continue
        pts = origin + dirs[idx] * best_t[idx, None]
        normals[idx] = prim.normal_at(pts)
        materials[idx] = prim.material
    return best_t, normals, materials


def any_hit(
    prims: list[Primitive], origins: FloatArray, dirs: FloatArray, t_max: FloatArray
) -> NDArray[np.bool_]:
    """(M,) True where a ray from ``origins`` (M, 3) hits any primitive before ``t_max`` (M,)."""
    blocked = np.zeros(len(dirs), dtype=bool)
    for prim in prims:
        idx = np.flatnonzero(~blocked & _near_bound(prim, origins, dirs))
        if len(idx) == 0:
            continue
        t = prim.intersect(origins[idx], dirs[idx])
        blocked[idx[t < t_max[idx]]] = True
    return blocked
