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

    def intersect(self, origin: FloatArray, dirs: FloatArray) -> tuple[FloatArray, FloatArray]:
        oc = origin - self.centre
        b = np.einsum("...i,...i->...", np.broadcast_to(oc, dirs.shape), dirs)
        c = np.einsum("...i,...i->...", oc, oc) - self.radius**2
        disc = b * b - c
        ok = disc >= 0.0
        sq = np.sqrt(np.where(ok, disc, 0.0))
        t0 = -b - sq
        t1 = -b + sq
        t = np.where(t0 > T_MIN_M, t0, np.where(t1 > T_MIN_M, t1, np.inf))
        t = np.where(ok, t, np.inf)
        hit = origin + dirs * np.where(np.isfinite(t), t, 0.0)[:, None]
        return t, (hit - self.centre) / self.radius


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """Centre ``(3,)``, orthonormal ``axes`` (3, 3) as rows, semi-axis lengths ``semi`` (3,)."""

    centre: FloatArray
    axes: FloatArray
    semi: FloatArray
    material: int

    def bound(self) -> tuple[FloatArray, float]:
        return self.centre, float(np.max(self.semi))

    def intersect(self, origin: FloatArray, dirs: FloatArray) -> tuple[FloatArray, FloatArray]:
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
        t = np.where(ok, t, np.inf)
        local = o + d * np.where(np.isfinite(t), t, 0.0)[:, None]
        # gradient of |x'|^2 in world coordinates
        normal = _unit_rows((local / self.semi) @ self.axes)
        return t, normal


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

    def intersect(self, origin: FloatArray, dirs: FloatArray) -> tuple[FloatArray, FloatArray]:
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
        t = np.where(body_hit, t_body, t_cap)
        ts = np.where(np.isfinite(t), t, 0.0)[:, None]
        n_body = d2 * (oa + ts * dirs) - ba * y[:, None]
        n_cap = np.where(cap_b[:, None], (ob + ts * dirs) / rb, (oa + ts * dirs) / ra)
        normal = _unit_rows(np.where(body_hit[:, None], n_body, n_cap))
        return t, normal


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
    return Ellipsoid(np.asarray(centre, dtype=float), np.stack([e0, e1, e2]), np.array(semi, dtype=float), material)


def nearest_hit(
    prims: list[Primitive], origin: FloatArray, dirs: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """First hit over ``prims``: distance (M,), normal (M, 3), material (M,) (-1 for a miss)."""
    m = len(dirs)
    best_t = np.full(m, np.inf)
    best_n = np.zeros((m, 3))
    best_mat = np.full(m, -1, dtype=np.int64)
    for prim in prims:
        t, n = prim.intersect(origin, dirs)
        closer = t < best_t
        best_t = np.where(closer, t, best_t)
        best_n[closer] = n[closer]
        best_mat[closer] = prim.material
    return best_t, best_n, best_mat


def any_hit(prims: list[Primitive], origins: FloatArray, dirs: FloatArray, t_max: FloatArray) -> NDArray[np.bool_]:
    """(M,) True where a ray hits any primitive before ``t_max`` (M,)."""
    blocked = np.zeros(len(dirs), dtype=bool)
    for prim in prims:
        t, _ = prim.intersect(origins, dirs)
        blocked |= t < t_max
    return blocked
