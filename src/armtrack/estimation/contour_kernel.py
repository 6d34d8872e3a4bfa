"""The predicted contour and its Jacobian, compiled: the per-frame path's hottest function;
and, beside it, which of the contour's points the other limb covers (``covered_kernel``).

:func:`armtrack.estimation.measurements.contour_geometry` is called one to three times a frame
and is built of about a hundred small array operations (the chart's exponential map, the joint
positions, each cone's silhouette planes and their derivative, the projection with distortion),
so in NumPy it is bound by per-call overhead rather than arithmetic. Here the same mathematics
runs as one compiled function (numba) over plain arrays. The building blocks it repeats keep
their NumPy form beside their derivations (``geometry/arm.py``: ``direction_from_chart``,
``joint_positions_with_jacobian``; ``geometry/outline.py``: ``cone_silhouette``,
``silhouette_jacobian``, ``contact_point_jacobian``; ``geometry/camera.py``:
``project_with_jacobian``), where drawing, the global search and the tests use them; the tests
check this kernel against them and against finite differences. The kernel keeps its own copy
rather than calling compiled versions of them in those modules: numba's on-disk cache is
invalidated only when the kernel's own file changes, not a file it calls into
(numba/numba#8396), so an edit there would leave a stale compiled kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Same as ``geometry.camera.MIN_DEPTH_M`` (numba reads module globals as constants).
_MIN_DEPTH_M = 1e-6


@njit(cache=True, nogil=True, error_model="numpy")
def _direction(centre, e1, e2, a, b, out_dir, out_jac):  # type: ignore[no-untyped-def]
    """Exponential map of one chart (``direction_from_chart``) into ``out_dir`` (3,), ``out_jac`` (3, 2)."""
    r = math.hypot(a, b)
    if r < 1e-8:
        s2 = 0.0
        for i in range(3):
            out_dir[i] = centre[i] + e1[i] * a + e2[i] * b - 0.5 * r * r * centre[i]
            s2 += out_dir[i] * out_dir[i]
        inv = 1.0 / math.sqrt(s2)
        for i in range(3):
            out_dir[i] *= inv
            out_jac[i, 0] = e1[i] - centre[i] * a
            out_jac[i, 1] = e2[i] - centre[i] * b
        return
    c = math.cos(r)
    s = math.sin(r)
    sinc = s / r
    dsinc_dr = (c * r - s) / (r * r)
    da = a / r
    db = b / r
    for i in range(3):
        t = e1[i] * a + e2[i] * b
        out_dir[i] = c * centre[i] + sinc * t
        out_jac[i, 0] = -s * da * centre[i] + dsinc_dr * da * t + sinc * e1[i]
        out_jac[i, 1] = -s * db * centre[i] + dsinc_dr * db * t + sinc * e2[i]


@njit(cache=True, nogil=True, error_model="numpy")
def _cross3(x, y):  # type: ignore[no-untyped-def]
    return np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])


@njit(cache=True, nogil=True, error_model="numpy")
def _segment(cam_pos, start, end, r0, r1, d_start, d_end, t, pts, d_pts, tangents, centres):  # type: ignore[no-untyped-def]
    """One cone's contact points (2K, 3), their Jacobian (2K, 3, 4), the rulings' tangents (2K, 3)
    and the axis points (K, 3), written into the arrays given; False without a silhouette.

    The solve and its derivative are ``cone_silhouette`` and ``silhouette_jacobian``."""
    a = start - cam_pos
    b = end - cam_pos
    axis = b - a
    length = math.sqrt(axis @ axis)
    if length < 1e-9:
        return False
    u = axis / length
    k = (r1 - r0) / length
    c = 1.0 / math.sqrt(1.0 + k * k)
    m = _cross3(a, b)
    aa = a @ a
    ab = a @ b
    bb = b @ b
    m_norm = math.sqrt(m @ m)
    if m_norm < 1e-12 * aa:
        return False
    det = aa * bb - ab * ab
    ra = -c * r0
    rb = -c * r1
    lam = (bb * ra - ab * rb) / det
    mu = (aa * rb - ab * ra) / det
    p = lam * a + mu * b
    p2 = p @ p
    if p2 >= 1.0:
        return False
    gamma = math.sqrt(1.0 - p2)
    m_hat = m / m_norm
    w = np.empty((2, 3))
    for side in range(2):
        sign = 1.0 if side == 0 else -1.0
        ws = (p + sign * gamma * m_hat) / c + k * u
        w[side] = ws / math.sqrt(ws @ ws)
    # derivative of w with respect to the four angles (``silhouette_jacobian``)
    da = d_start
    db = d_end
    a_da = a @ da
    a_db = a @ db
    b_da = b @ da
    b_db = b @ db
    r_0 = 2.0 * a_da * lam + (a_db + b_da) * mu
    r_1 = (a_db + b_da) * lam + 2.0 * b_db * mu
    d_lam = -(bb * r_0 - ab * r_1) / det
    d_mu = -(aa * r_1 - ab * r_0) / det
    n_par = da.shape[1]
    dp = np.empty((3, n_par))
    for i in range(3):
        for q in range(n_par):
            dp[i, q] = a[i] * d_lam[q] + lam * da[i, q] + b[i] * d_mu[q] + mu * db[i, q]
    d_gamma = -(p @ dp) / gamma
    dm = np.empty((3, n_par))
    for q in range(n_par):
        dm[:, q] = _cross3(da[:, q], b) + _cross3(a, db[:, q])
    mh_dm = m_hat @ dm
    d_axis = db - da
    u_dax = u @ d_axis
    dw = np.empty((2, 3, n_par))
    for side in range(2):
        sign = 1.0 if side == 0 else -1.0
        raw = np.empty((3, n_par))
        for i in range(3):
            for q in range(n_par):
                dm_hat = (dm[i, q] - m_hat[i] * mh_dm[q]) / m_norm
                swing = m_hat[i] * d_gamma[q] + gamma * dm_hat
                du = (d_axis[i, q] - u[i] * u_dax[q]) / length
                raw[i, q] = (dp[i, q] + sign * swing) / c + k * du
        w_raw = w[side] @ raw
        for i in range(3):
            for q in range(n_par):
                dw[side, i, q] = raw[i, q] - w[side, i] * w_raw[q]
    n_t = len(t)
    for j in range(n_t):
        radius = r0 + t[j] * (r1 - r0)
        for i in range(3):
            centres[j, i] = start[i] + t[j] * (end[i] - start[i])
        for side in range(2):
            row = side * n_t + j
            for i in range(3):
                pts[row, i] = centres[j, i] + radius * w[side, i]
                tangents[row, i] = end[i] - start[i] + (r1 - r0) * w[side, i]
                for q in range(n_par):
                    d_pts[row, i, q] = (
                        d_start[i, q] + t[j] * (d_end[i, q] - d_start[i, q]) + radius * dw[side, i, q]
                    )
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def _project(pt, cam_pos, world2cam, fx, fy, cx, cy, dist, uv, jac):  # type: ignore[no-untyped-def]
    """One world point to pixels (``project_with_jacobian``) into ``uv`` (2,), ``jac`` (2, 3);
    returns whether it is in front of the camera (NaN behind)."""
    pc = world2cam @ (pt - cam_pos)
    z = pc[2]
    if not z > _MIN_DEPTH_M:
        uv[:] = np.nan
        jac[:, :] = np.nan
        return False
    inv_z = 1.0 / z
    x = pc[0] * inv_z
    y = pc[1] * inv_z
    k1, k2, p1, p2, k3, k4, k5, k6 = dist[0], dist[1], dist[2], dist[3], dist[4], dist[5], dist[6], dist[7]
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6
    den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6
    radial = num / den
    uv[0] = fx * (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)) + cx
    uv[1] = fy * (y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y) + cy
    dnum = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4
    dden = k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4
    drad = (dnum * den - num * dden) / (den * den)
    j00 = fx * (radial + x * drad * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x)
    j01 = fx * (x * drad * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y)
    j10 = fy * (y * drad * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y)
    j11 = fy * (radial + y * drad * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x)
    # d(x, y)/d(camera point) = [[1/z, 0, -x/z], [0, 1/z, -y/z]], then the rotation
    for i in range(3):
        dx = (world2cam[0, i] - x * world2cam[2, i]) * inv_z
        dy = (world2cam[1, i] - y * world2cam[2, i]) * inv_z
        jac[0, i] = j00 * dx + j01 * dy
        jac[1, i] = j10 * dx + j11 * dy
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def contour_kernel(  # type: ignore[no-untyped-def]
    cam_pos,
    world2cam,
    intrinsics,
    dist,
    shoulder,
    lengths,
    radii,
    charts,
    angles,
    t_upper,
    t_fore,
):
    """The predicted contour of the arm for chart ``angles``.

    Parameters
    ----------
    cam_pos : (3,) array
        Camera centre, world frame, metres.
    world2cam : (3, 3) array
    intrinsics : (4,) array
        ``fx, fy, cx, cy``, pixels.
    dist : (8,) array
        OpenCV's distortion coefficients.
    shoulder : (3,) array
        Shoulder centre, world frame, metres.
    lengths : (3,) array
        Upper arm, forearm (elbow to wrist) and elbow to hand tip, metres.
    radii : (2, 2) array
        Start and end radius of the upper arm and of the forearm, metres.
    charts : (2, 3, 3) array
        Per segment (upper arm, forearm): the chart's centre, ``e1`` and ``e2``.
    angles : (4,) array
        Chart coordinates ``[a_upper, b_upper, a_fore, b_fore]``, radians.
    t_upper, t_fore : (K,) arrays
        Axial fractions of the edge points on each segment.

    Returns
    -------
    uv : (4K + 1, 2) array
        The upper arm's two edges, the forearm's two edges (K points each), the hand tip; NaN
        where a segment has no silhouette.
    normal : (4K + 1, 2) array
        Outward unit normals; the hand tip's points along the forearm outward.
    width : (4K + 1,) array
        The limb's width across each edge point, pixels (inf at the hand tip).
    d_uv : (4K + 1, 2, 4) array
        Motion of each point with respect to the angles, pixels per radian.
    valid : (4K + 1,) bool array
    joints : (4, 3) array
        Shoulder, elbow, wrist, hand tip, world frame.
    d_joints : (3, 3, 4) array
        Derivatives of elbow, wrist and hand tip with respect to the angles.
    wrist_uv : (2,) array
    """
    k = len(t_upper)
    n = 4 * k + 1
    uv = np.full((n, 2), np.nan)
    normal = np.zeros((n, 2))
    normal[:, 0] = 1.0
    width = np.full(n, np.inf)
    d_uv = np.zeros((n, 2, 4))
    valid = np.zeros(n, dtype=np.bool_)
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]

    up = np.empty(3)
    j_up = np.empty((3, 2))
    fo = np.empty(3)
    j_fo = np.empty((3, 2))
    _direction(charts[0, 0], charts[0, 1], charts[0, 2], angles[0], angles[1], up, j_up)
    _direction(charts[1, 0], charts[1, 1], charts[1, 2], angles[2], angles[3], fo, j_fo)
    joints = np.empty((4, 3))
    joints[0] = shoulder
    joints[1] = shoulder + lengths[0] * up
    joints[2] = joints[1] + lengths[1] * fo
    joints[3] = joints[1] + lengths[2] * fo
    d_joints = np.zeros((3, 3, 4))
    reach = (0.0, lengths[1], lengths[2])
    for j in range(3):
        d_joints[j, :, 0:2] = lengths[0] * j_up
        d_joints[j, :, 2:4] = reach[j] * j_fo

    pts = np.empty((2 * k, 3))
    d_pts = np.empty((2 * k, 3, 4))
    tangents = np.empty((2 * k, 3))
    centres = np.empty((k, 3))
    uv_p = np.empty(2)
    jac_p = np.empty((2, 3))
    uv_c = np.empty((k, 2))
    front_c = np.empty(k, dtype=np.bool_)
    zero = np.zeros((3, 4))
    for seg in range(2):
        if seg == 0:
            ok = _segment(
                cam_pos, joints[0], joints[1], radii[0, 0], radii[0, 1], zero, d_joints[0], t_upper,
                pts, d_pts, tangents, centres,
            )  # fmt: skip
        else:
            ok = _segment(
                cam_pos, joints[1], joints[2], radii[1, 0], radii[1, 1], d_joints[0], d_joints[1], t_fore,
                pts, d_pts, tangents, centres,
            )  # fmt: skip
        if not ok:
            continue
        for j in range(k):
            front_c[j] = _project(centres[j], cam_pos, world2cam, fx, fy, cx, cy, dist, uv_p, jac_p)
            uv_c[j] = uv_p
        base = 2 * k * seg
        for row in range(2 * k):
            front = _project(pts[row], cam_pos, world2cam, fx, fy, cx, cy, dist, uv_p, jac_p)
            out = base + row
            uv[out] = uv_p
            tx = jac_p[0] @ tangents[row]
            ty = jac_p[1] @ tangents[row]
            inv = 1.0 / math.sqrt(tx * tx + ty * ty)
            nx = -ty * inv
            ny = tx * inv
            # outward: away from the axis point at the same fraction
            j = row % k
            side = (uv_p[0] - uv_c[j, 0]) * nx + (uv_p[1] - uv_c[j, 1]) * ny
            if side < 0.0:
                nx, ny = -nx, -ny
            elif not side > 0.0 and side != 0.0:  # NaN stays NaN, as in NumPy
                nx, ny = np.nan, np.nan
            normal[out, 0] = nx
            normal[out, 1] = ny
            for i in range(2):
                for q in range(4):
                    acc = 0.0
                    for c in range(3):
                        acc += jac_p[i, c] * d_pts[row, c, q]
                    d_uv[out, i, q] = acc
            valid[out] = front and front_c[j] and math.isfinite(uv_p[0]) and math.isfinite(uv_p[1])
        for j in range(k):
            r0 = base + j
            r1 = base + k + j
            wid = abs((uv[r0, 0] - uv[r1, 0]) * normal[r0, 0] + (uv[r0, 1] - uv[r1, 1]) * normal[r0, 1])
            width[r0] = wid
            width[r1] = wid
    # hand tip: on the forearm axis, measured along the axis outward
    uv_h = np.empty(2)
    jac_h = np.empty((2, 3))
    wrist_uv = np.empty(2)
    jac_w = np.empty((2, 3))
    front_h = _project(joints[3], cam_pos, world2cam, fx, fy, cx, cy, dist, uv_h, jac_h)
    front_w = _project(joints[2], cam_pos, world2cam, fx, fy, cx, cy, dist, wrist_uv, jac_w)
    ax = uv_h[0] - wrist_uv[0]
    ay = uv_h[1] - wrist_uv[1]
    axis_norm = math.hypot(ax, ay)
    if front_h and front_w and axis_norm > 2.0:
        uv[n - 1] = uv_h
        normal[n - 1, 0] = ax / axis_norm
        normal[n - 1, 1] = ay / axis_norm
        d_uv[n - 1] = jac_h @ d_joints[2]
        valid[n - 1] = True
    return uv, normal, width, d_uv, valid, joints, d_joints, wrist_uv


@njit(cache=True, nogil=True, error_model="numpy")
def covered_kernel(  # type: ignore[no-untyped-def]
    uv, valid, joints, lengths, radii, t_upper, t_fore, cam_pos, world2cam, intrinsics, dist
):
    """Which limb edge points the other limb hides: a point is covered where it images inside
    the other limb's band (its axis from the shoulder to the elbow, or from the elbow to the
    hand tip, the hand as wide as the wrist) and that limb's axis there is nearer the camera
    than the point's own limb's axis at the point's station.

    Parameters are :func:`contour_kernel`'s (``uv``, ``valid``, ``joints`` its outputs). The
    band's half-width is the cone's radius over its depth times ``fx`` (distortion left out);
    an image fraction along the other axis is taken back to the world's by its endpoints'
    depths (perspective), where the radius and the depth are read.

    Returns
    -------
    covered : (4K + 1,) bool array
        False at the hand tip.
    """
    n = uv.shape[0]
    k = len(t_upper)
    covered = np.zeros(n, dtype=np.bool_)
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    ends = np.empty((2, 2, 2))  # per limb: image of its axis' start and end
    depth = np.empty((2, 2))
    jac = np.empty((2, 3))
    uv_p = np.empty(2)
    for limb in range(2):
        for e in range(2):
            pt = joints[limb + e] if limb == 0 else joints[1 + 2 * e]  # forearm: elbow, hand tip
            if not _project(pt, cam_pos, world2cam, fx, fy, cx, cy, dist, uv_p, jac):
                return covered
            ends[limb, e] = uv_p
            depth[limb, e] = (world2cam @ (pt - cam_pos))[2]
    for seg in range(2):
        other = 1 - seg
        ax = ends[other, 1, 0] - ends[other, 0, 0]
        ay = ends[other, 1, 1] - ends[other, 0, 1]
        len2 = ax * ax + ay * ay
        if len2 < 1.0:
            continue
        z_s, z_e = depth[other, 0], depth[other, 1]
        # the point's own axis depth at its station (the forearm's stations run to the wrist)
        own_s = depth[seg, 0]
        own_e = (
            depth[0, 1] if seg == 0 else depth[1, 0] + (depth[1, 1] - depth[1, 0]) * lengths[1] / lengths[2]
        )
        t_own = t_upper if seg == 0 else t_fore
        for row in range(2 * k):
            out = 2 * k * seg + row
            if not valid[out]:
                continue
            du = uv[out, 0] - ends[other, 0, 0]
            dv = uv[out, 1] - ends[other, 0, 1]
            t = (du * ax + dv * ay) / len2
            if not 0.0 < t < 1.0:
                continue
            lateral = abs(du * ay - dv * ax) / math.sqrt(len2)
            s = t * z_s / ((1.0 - t) * z_e + t * z_s)
            z = z_s + s * (z_e - z_s)
            if other == 0:
                radius = radii[0, 0] + s * (radii[0, 1] - radii[0, 0])
            else:
                along = min(s * lengths[2] / lengths[1], 1.0)
                radius = radii[1, 0] + along * (radii[1, 1] - radii[1, 0])
            tj = t_own[row % k]
            if lateral < fx * radius / z and z < own_s + tj * (own_e - own_s):
                covered[out] = True
    return covered
