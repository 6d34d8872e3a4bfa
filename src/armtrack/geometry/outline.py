"""The projected outline of a truncated right-circular cone under perspective.

A plane through the camera centre ``O`` touches the cone along a ruling when its unit normal
``n`` satisfies ``n . (A - O) = -r_A c`` and ``n . (B - O) = -r_B c`` with
``c = 1 / sqrt(1 + k^2)`` and ``k = (r_B - r_A) / |B - A|`` the cone's slope. These two linear
conditions and ``|n| = 1`` have two solutions, the two silhouette planes; each touches the
surface along the ruling ``X(t) = C(t) + r(t) w`` with ``w = n / c + k u``. Projecting points of
that ruling through the full camera model (distortion included) gives the silhouette edges
exactly, with no assumption of a distant or undistorted camera. The end caps are the arcs of
the end circles between the two contact points that lie outside the lateral surface.

The contact rulings slide over the surface as the cone moves; :func:`silhouette_jacobian`
differentiates the solve so that the measurement Jacobian follows the contour points exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armtrack.geometry.camera import Camera

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ConeSilhouette:
    """The two silhouette rulings of a truncated cone seen from a camera.

    Attributes
    ----------
    ok : bool
        False when the camera is inside the cone or views it end-on (no two rulings).
    w : (2, 3) array
        Unit radial direction (perpendicular to the axis) of each contact ruling, world frame.
    plane_normal : (2, 3) array
        Unit normal of each silhouette plane, pointing away from the cone's axis.
    """

    ok: bool
    w: FloatArray
    plane_normal: FloatArray
    # intermediate values of the solve, kept for its derivative
    _a: FloatArray | None = None
    _b: FloatArray | None = None
    _solve: tuple[float, ...] = ()


def _cross(x: FloatArray, y: FloatArray) -> FloatArray:
    """Cross product of (3,) or (3, P) arrays along the first axis (np.cross is slow for tiny arrays)."""
    return np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])


_NO_SILHOUETTE = ConeSilhouette(False, np.full((2, 3), np.nan), np.full((2, 3), np.nan))


def cone_silhouette(
    camera_centre_world: FloatArray,
    start_world: FloatArray,
    end_world: FloatArray,
    radius_start: float,
    radius_end: float,
) -> ConeSilhouette:
    """Solve for the two silhouette planes of the cone from ``start`` to ``end``."""
    a = np.asarray(start_world, float) - camera_centre_world
    b = np.asarray(end_world, float) - camera_centre_world
    axis = b - a
    length = math.sqrt(float(axis @ axis))
    if length < 1e-9:
        return _NO_SILHOUETTE
    u = axis / length
    k = (radius_end - radius_start) / length
    c = 1.0 / math.sqrt(1.0 + k * k)
    m = _cross(a, b)
    aa, ab, bb = float(a @ a), float(a @ b), float(b @ b)
    m_norm = math.sqrt(float(m @ m))
    if m_norm < 1e-12 * aa:
        return _NO_SILHOUETTE  # end-on: the axis passes through the camera centre
    # n = p + gamma m_hat, with p in span(a, b) fixed by the two linear conditions
    det = aa * bb - ab * ab
    ra, rb = -c * radius_start, -c * radius_end
    lam = (bb * ra - ab * rb) / det
    mu = (aa * rb - ab * ra) / det
    p = lam * a + mu * b
    p2 = float(p @ p)
    if p2 >= 1.0:
        return _NO_SILHOUETTE  # the camera is inside the (extended) cone
    gamma = math.sqrt(1.0 - p2)
    m_hat = m / m_norm
    normals = np.stack([p + gamma * m_hat, p - gamma * m_hat])
    w = normals / c + k * u
    w /= np.sqrt((w * w).sum(axis=1))[:, None]
    # n . (C - O) = -r c < 0 and n . w = c > 0: each normal points from the axis outward
    return ConeSilhouette(True, w, normals, a, b, (length, k, c, aa, ab, bb, det, lam, mu, gamma, m_norm))


def ruling_points(
    start_world: FloatArray,
    end_world: FloatArray,
    radius_start: float,
    radius_end: float,
    w: FloatArray,
    t: FloatArray,
) -> FloatArray:
    """(2, K, 3) world points at axial fractions ``t`` (K,) on the two rulings ``w`` (2, 3)."""
    start = np.asarray(start_world, float)
    axis = np.asarray(end_world, float) - start
    radii = radius_start + t * (radius_end - radius_start)
    centres = start + t[:, None] * axis
    result: FloatArray = centres[None, :, :] + radii[None, :, None] * w[:, None, :]
    return result


def silhouette_jacobian(sil: ConeSilhouette, d_start: FloatArray, d_end: FloatArray) -> FloatArray:
    """Derivative of the contact directions ``w`` when the cone's end points move.

    Differentiates the solve of :func:`cone_silhouette` (the limb's length is fixed, so its
    slope is). ``d_start``, ``d_end`` are (3, P) Jacobians of the end points with respect to P
    parameters; returns (2, 3, P).
    """
    if not sil.ok or sil._a is None or sil._b is None:
        return np.full((2, 3, d_start.shape[1]), np.nan)
    a, b = sil._a, sil._b
    length, k, c, aa, ab, bb, det, lam, mu, gamma, m_norm = sil._solve
    p = lam * a + mu * b
    m_hat = _cross(a, b) / m_norm
    u = (b - a) / length
    da, db = d_start, d_end  # (3, P)
    a_da, a_db, b_da, b_db = a @ da, a @ db, b @ da, b @ db  # (P,)
    # d(lam, mu) = -G^-1 dG (lam, mu), with G the Gram matrix of a and b
    r0 = 2.0 * a_da * lam + (a_db + b_da) * mu
    r1 = (a_db + b_da) * lam + 2.0 * b_db * mu
    d_lam = -(bb * r0 - ab * r1) / det
    d_mu = -(aa * r1 - ab * r0) / det
    dp = a[:, None] * d_lam[None, :] + lam * da + b[:, None] * d_mu[None, :] + mu * db
    d_gamma = -(p @ dp) / gamma  # (P,)
    dm = _cross(da, b[:, None]) + _cross(a[:, None], db)  # (3, P)
    dm_hat = (dm - m_hat[:, None] * (m_hat @ dm)[None, :]) / m_norm
    d_axis = db - da
    du = (d_axis - u[:, None] * (u @ d_axis)[None, :]) / length
    swing = m_hat[:, None] * d_gamma[None, :] + gamma * dm_hat
    out = np.empty((2, 3, da.shape[1]))
    for side, sign in enumerate((1.0, -1.0)):
        dw = (dp + sign * swing) / c + k * du
        w = sil.w[side]
        out[side] = dw - w[:, None] * (w @ dw)[None, :]  # w is a unit vector: keep its derivative tangent
    return out


def contact_point_jacobian(
    t: FloatArray, radius: FloatArray, d_w: FloatArray, d_start: FloatArray, d_end: FloatArray
) -> FloatArray:
    """Derivative of the contact points ``X = S + t (E - S) + r w`` on one ruling.

    Parameters
    ----------
    t, radius : (K,) arrays
        Axial fractions and the radius there, metres.
    d_w : (3, P) array
        Derivative of the ruling's contact direction (from :func:`silhouette_jacobian`).
    d_start, d_end : (3, P) arrays
        Jacobians of the segment's end points.

    Returns
    -------
    (K, 3, P) array
    """
    axial = d_start[None, :, :] + t[:, None, None] * (d_end - d_start)[None, :, :]
    result: FloatArray = axial + radius[:, None, None] * d_w[None, :, :]
    return result


@dataclass(frozen=True, eq=False)
class ConeOutline:
    """A truncated cone's outline in the image.

    Attributes
    ----------
    ok : bool
        False when there is no proper outline (end-on view, camera inside, behind camera).
    edges_uv_px : (2, K, 2) array
        The two silhouette edges, from the start end to the end end.
    edges_world : (2, K, 3) array
        The contact points on the cone surface.
    caps_uv_px : (2, M, 2) array
        The outer arcs of the start and end circles.
    """

    ok: bool
    edges_uv_px: FloatArray
    edges_world: FloatArray
    caps_uv_px: FloatArray

    def polygon(self) -> FloatArray:
        """(2K + 2M, 2) closed outline: edge 0, end cap, edge 1 reversed, start cap."""
        e0, e1 = self.edges_uv_px
        cap_s, cap_e = self.caps_uv_px
        cap_e = _oriented(cap_e, e0[-1])
        cap_s = _oriented(cap_s, e1[0])
        return np.concatenate([e0, cap_e, e1[::-1], cap_s])


def _oriented(arc: FloatArray, start_near: FloatArray) -> FloatArray:
    if np.linalg.norm(arc[0] - start_near) <= np.linalg.norm(arc[-1] - start_near):
        return arc
    return arc[::-1]


def cone_outline(
    camera: Camera,
    start_world: FloatArray,
    end_world: FloatArray,
    radius_start: float,
    radius_end: float,
    *,
    edge_points: int = 32,
    cap_points: int = 24,
) -> ConeOutline:
    """The projected outline (silhouette edges and end-cap arcs) of a truncated cone."""
    start = np.asarray(start_world, float)
    end = np.asarray(end_world, float)
    sil = cone_silhouette(camera.position, start, end, radius_start, radius_end)
    nan_edges = np.full((2, edge_points, 2), np.nan)
    if not sil.ok:
        return ConeOutline(
            False, nan_edges, np.full((2, edge_points, 3), np.nan), np.full((2, cap_points, 2), np.nan)
        )
    t = np.linspace(0.0, 1.0, edge_points)
    pts = ruling_points(start, end, radius_start, radius_end, sil.w, t)
    uv, front = camera.project(pts.reshape(-1, 3))
    caps = np.stack(
        [
            _cap_arc(camera, start, end, radius_start, sil.w, cap_points),
            _cap_arc(camera, end, start, radius_end, sil.w, cap_points),
        ]
    )
    ok = bool(front.all() and np.isfinite(caps).all())
    return ConeOutline(ok, uv.reshape(2, edge_points, 2), pts, caps)


def _cap_arc(
    camera: Camera, centre: FloatArray, other: FloatArray, radius: float, w: FloatArray, count: int
) -> FloatArray:
    """(count, 2) the arc of the circle at ``centre`` between the contact directions that faces away
    from the segment's other end in the image."""
    u = other - centre
    u /= np.linalg.norm(u)
    e1 = w[0]
    e2 = np.cross(u, e1)
    # angle of the second contact direction in the (e1, e2) frame
    phi1 = float(np.arctan2(w[1] @ e2, w[1] @ e1)) % (2.0 * np.pi)
    arcs = [np.linspace(0.0, phi1, count), np.linspace(phi1, 2.0 * np.pi, count)]
    other_uv, _ = camera.project(other[None])
    best: FloatArray | None = None
    best_dist = -np.inf
    for phis in arcs:
        pts = centre + radius * (np.cos(phis)[:, None] * e1 + np.sin(phis)[:, None] * e2)
        uv, _ = camera.project(pts)
        mid = uv[count // 2]
        dist = float(np.linalg.norm(mid - other_uv[0]))
        if dist > best_dist:
            best, best_dist = uv, dist
    assert best is not None
    return best
