"""The paper's measurements: the blurred mask sampled across the predicted contour.

At points on both silhouette edges of each limb and at the hand tip, a few samples are taken
across the contour (the paper uses 4). The value the model expects at each sample is that of its
own blurred silhouette, a Gaussian-blurred band of the limb's image width; the innovation is the
difference from the blurred foreground mask. The measurement is implicit,
``h(y, theta) = y(p(theta)) - e = 0``, with sample points ``p`` that move with the state, so its
Jacobian with respect to the state is the *measured* image gradient at the sample times the
motion of the sample point. Where the body lies behind the arm the mask is flat, the gradient is
zero and the sample carries no weight, as the paper observes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.special import ndtr

from armtrack.estimation.contour_kernel import contour_kernel, covered_kernel
from armtrack.geometry.arm import ArmChart, ArmShape, JointPositions
from armtrack.geometry.camera import Camera
from armtrack.geometry.outline import cone_outline
from armtrack.vision.sampling import BlurLevel, blob_end_kernel, sample, sample_across

FloatArray = NDArray[np.float64]
F32Array = NDArray[np.float32]
BoolArray = NDArray[np.bool_]

N_ANGLES = 4


@dataclass(frozen=True)
class MeasurementOptions:
    """Where and how densely to measure.

    Attributes
    ----------
    points_per_edge : int
        Contour points on each silhouette edge of each limb (4 edges in all).
    offsets : tuple of float
        Sample positions across the contour, in units of the level's blur sigma
        (positive = outward).
    upper_span, fore_span : (float, float)
        Axial fractions of each limb that are measured; the ends meet the torso and the other
        limb, where the model's contour is not the image's.
    value_sigma : float
        Standard deviation of one blurred-mask sample (mask noise plus model error).
    """

    points_per_edge: int = 6
    offsets: tuple[float, ...] = (-1.5, -0.5, 0.5, 1.5)
    upper_span: tuple[float, float] = (0.3, 0.9)
    fore_span: tuple[float, float] = (0.12, 0.9)
    value_sigma: float = 0.15
    #: A contour point whose samples, after the best shift along the normal, still differ from
    #: the model's profile by more than this (RMS) is left out.
    edge_fit_tol: float = 0.12
    #: Shifts beyond this many blur sigmas are outside the linear range: the point is left out.
    max_shift_sigma: float = 2.5
    #: Edge points the other limb hides (it images over them, nearer the camera, and its mask
    #: is at least half full there) are not judged when the tracker asks how much of the
    #: contour agrees with the image; their samples enter the update as before. Off by default:
    #: it mends a forearm before the upper arm taken for a wrong pose, but over whole
    #: sequences it measured no better (docs/investigations.md, "A limb the other hides").
    hidden_points: bool = False

    @property
    def count(self) -> int:
        """Number of measurement values per level."""
        return (4 * self.points_per_edge + 1) * len(self.offsets)


@dataclass(frozen=True, eq=False)
class ContourGeometry:
    """The model's predicted contour at one state; independent of the image.

    Attributes
    ----------
    uv_px : (N, 2) array
        Contour points: the 4 limb edges (``points_per_edge`` each), then the hand tip.
    normal_px : (N, 2) array
        Outward unit normals in the image.
    width_px : (N,) array
        Image width of the limb at each point (inf at the hand tip).
    d_uv_d_angles : (N, 2, 4) array
        Motion of each contour point with the four chart angles.
    valid : (N,) bool array
    joints : JointPositions
    d_joints_d_angles : (3, 3, 4) array
    wrist_uv_px : (2,) array
        The wrist's image point.
    covered : (N,) bool array
        Edge points the other limb covers (it images over them, nearer the camera), so that
        their own limb's edge is not in view there where that limb is
        (:func:`~armtrack.estimation.contour_kernel.covered_kernel`; ``Measurements.hidden``).
    """

    uv_px: FloatArray
    normal_px: FloatArray
    width_px: FloatArray
    d_uv_d_angles: FloatArray
    valid: BoolArray
    joints: JointPositions
    d_joints_d_angles: FloatArray
    wrist_uv_px: FloatArray
    covered: BoolArray


def contour_geometry(
    camera: Camera, shape: ArmShape, chart: ArmChart, angles: FloatArray, options: MeasurementOptions
) -> ContourGeometry:
    """Predicted contour points, normals and their motion for chart ``angles`` (4,).

    The edge points lie on each cone's two silhouette rulings (``geometry.outline``), the hand
    tip on the forearm's axis; the work is done by the compiled
    :func:`armtrack.estimation.contour_kernel.contour_kernel`.
    """
    intrinsics, shoulder, lengths, radii = _constants(camera, shape)
    t_upper = _span(options.upper_span[0], options.upper_span[1], options.points_per_edge)
    t_fore = _span(options.fore_span[0], options.fore_span[1], options.points_per_edge)
    uv, normal, width, d_uv, valid, joints, d_joints, wrist_uv = contour_kernel(
        camera.position,
        camera.world2cam,
        intrinsics,
        camera.distortion,
        shoulder,
        lengths,
        radii,
        np.array(
            [
                [chart.upper.centre, chart.upper.e1, chart.upper.e2],
                [chart.fore.centre, chart.fore.e1, chart.fore.e2],
            ]
        ),
        np.asarray(angles, dtype=float),
        t_upper,
        t_fore,
    )
    if options.hidden_points:
        covered = covered_kernel(
            uv, valid, joints, lengths, radii, t_upper, t_fore, camera.position, camera.world2cam,
            intrinsics, camera.distortion,
        )  # fmt: skip
    else:
        covered = np.zeros(len(uv), dtype=bool)
    return ContourGeometry(
        uv, normal, width, d_uv, valid, JointPositions(*joints), d_joints, wrist_uv, covered
    )


#: The camera's intrinsics and the arm's shoulder, lengths and radii, as the kernel takes them.
_Constants = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def _constants(camera: Camera, shape: ArmShape) -> _Constants:
    """The camera's and the arm's numbers as :func:`contour_kernel` takes them: intrinsics, the
    shoulder, the lengths and the radii; made once per camera and arm (read-only), or each time
    for an arm whose numbers cannot be hashed (a shoulder given as a list or an array)."""
    try:
        return _cached_constants(camera, shape)
    except TypeError:
        return _make_constants(camera, shape)


@lru_cache(maxsize=8)
def _cached_constants(camera: Camera, shape: ArmShape) -> _Constants:
    out = _make_constants(camera, shape)
    for a in out:
        a.flags.writeable = False
    return out


def _make_constants(camera: Camera, shape: ArmShape) -> _Constants:
    return (
        np.array([camera.fx, camera.fy, camera.cx, camera.cy]),
        shape.shoulder_world,
        np.array([shape.upper_arm_length, shape.forearm_length, shape.hand_reach]),
        np.array([shape.upper_arm_diameter, shape.forearm_diameter]) / 2.0,
    )


@lru_cache(maxsize=16)
def _span(lo: float, hi: float, points: int) -> FloatArray:
    """Where along a limb its edge points lie (fractions of its length); read-only, as it is
    shared between calls (made once rather than twice per update)."""
    span = np.linspace(lo, hi, points)
    span.flags.writeable = False
    return span


def outline_polylines(camera: Camera, shape: ArmShape, joints: JointPositions) -> list[FloatArray]:
    """Closed outlines of both limbs and the hand-tip segment, for drawing."""
    out = []
    for start, end, diam in (
        (joints.shoulder, joints.elbow, shape.upper_arm_diameter),
        (joints.elbow, joints.wrist, shape.forearm_diameter),
    ):
        outline = cone_outline(camera, start, end, diam[0] / 2.0, diam[1] / 2.0, edge_points=8, cap_points=8)
        if outline.ok:
            out.append(outline.polygon())
    uv, front = camera.project(np.stack([joints.wrist, joints.hand]))
    if front.all():
        out.append(uv)
    return out


def limb_polygons(camera: Camera, shape: ArmShape, joints: JointPositions) -> list[FloatArray | None]:
    """Image polygons of the upper arm, and of the forearm with the hand (the hand taken as the
    forearm's wrist end carried on to the tip); None for a limb without a proper outline."""
    out: list[FloatArray | None] = []
    r_wrist = shape.forearm_diameter[1] / 2.0
    for start, end, r0, r1 in (
        (joints.shoulder, joints.elbow, shape.upper_arm_diameter[0] / 2.0, shape.upper_arm_diameter[1] / 2.0),
        (joints.elbow, joints.hand, shape.forearm_diameter[0] / 2.0, r_wrist),
    ):
        outline = cone_outline(camera, start, end, r0, r1, edge_points=12, cap_points=12)
        out.append(outline.polygon() if outline.ok else None)
    return out


def expected_profile(
    offsets_px: FloatArray, width_px: FloatArray, sigma_px: float, bias_px: float | FloatArray = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Blurred silhouette of a band at signed distances from its edge, and its bias derivative.

    The band occupies offsets in ``[-width - bias, bias]`` (0 is the model's edge, positive is
    outward): ``bias_px`` widens it on both sides.

    Returns
    -------
    expected : (M,) array
    d_expected_d_bias : (M,) array
    """
    near = (bias_px - offsets_px) / sigma_px
    finite = np.isfinite(width_px)
    far = np.where(finite, (offsets_px + width_px + bias_px) / sigma_px, np.inf)
    expected = ndtr(near) - np.where(finite, ndtr(-far), 0.0)
    d_bias = (_pdf(near) + np.where(finite, _pdf(far), 0.0)) / sigma_px
    return expected, d_bias


_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


def _pdf(x: FloatArray) -> FloatArray:
    result: FloatArray = _INV_SQRT_2PI * np.exp(-0.5 * np.minimum(x * x, 1e4))
    return result


@dataclass(frozen=True, eq=False)
class Measurements:
    """Samples of one level for one linearisation point.

    Attributes
    ----------
    uv_px : (M, 2) array
        Sample points.
    residual : (M,) array
        Expected minus measured value (the innovation at the linearisation point).
    jacobian : (M, 4) array
        d(measured value at the moving sample point) / d(chart angles).
    d_expected_d_bias : (M,) array
        How the expected value changes with the edge bias, per pixel.
    expected, measured : (M,) arrays
    informative : (M,) bool array
        Where the measured gradient is large enough to say where an edge is.
    valid : (M,) bool array
    contour_index : (M,) int array
        Which contour point each sample belongs to.
    hidden : (N,) bool array
        Per contour point, whether the other limb hides it: ``ContourGeometry.covered`` where
        the covering limb's mask is at least half full over the point's samples (so that a pose
        cannot excuse its limb's misses by covering them where the other limb is not).
    """

    uv_px: FloatArray
    residual: FloatArray
    jacobian: FloatArray
    d_expected_d_bias: FloatArray
    expected: FloatArray
    measured: FloatArray
    informative: BoolArray
    valid: BoolArray
    contour_index: NDArray[np.intp]
    hidden: BoolArray


def measure(
    geometry: ContourGeometry,
    level: BlurLevel,
    options: MeasurementOptions,
    *,
    bias_px: float | FloatArray = 0.0,
    other: tuple[BlurLevel, BoolArray] | None = None,
) -> Measurements:
    """Sample ``level`` across the contour ``geometry`` whose edges the mask widens by ``bias_px``
    (one number, or one per contour point).

    ``other = (level_b, points)`` samples the contour points where ``points`` (N,) holds in
    ``level_b`` instead: another limb's mask at the same pyramid level (the same factor and blur,
    which the expected profiles assume). A point the other limb covers is hidden where that
    limb is seen: in the level the point is not sampled in (or the one level)."""
    offsets = np.asarray(options.offsets, dtype=float) * level.sigma_px  # (S,)
    n = len(geometry.uv_px)
    bias = np.ascontiguousarray(np.broadcast_to(np.asarray(bias_px, dtype=float), (n,)))
    level_b, points_b = (level, _NO_POINTS) if other is None else other
    if other is not None and len(points_b) != n:
        raise ValueError(f"measure: {len(points_b)} flags for the other level, {n} contour points")
    pts, idx, value, grad, inside, tiled, width, bias_s = sample_across(
        geometry.uv_px,
        geometry.normal_px,
        geometry.width_px,
        offsets,
        bias,
        *level.kernel_args,
        *level_b.kernel_args,
        np.ascontiguousarray(points_b),
        other is not None,
    )
    expected, d_bias = expected_profile(tiled, width, level.sigma_px, bias_s)
    residual, jac, d_bias, informative, valid = _compare(
        value,
        grad,
        inside,
        expected,
        d_bias,
        geometry.valid,
        geometry.normal_px,
        geometry.d_uv_d_angles,
        len(offsets),
        n,
        level.sigma_px,
        options.edge_fit_tol,
        options.max_shift_sigma * level.sigma_px,
    )
    covered = hidden = geometry.covered
    if covered.any():
        # hidden where the covering limb is seen: its mask at least half full over the point's
        # valid samples (one mask for both limbs, or the other limb's)
        rows = covered[idx] & valid
        cover = value[rows]
        if other is not None:
            at, in_b = pts[rows], points_b[idx[rows]]
            for where, lev in ((in_b, level), (~in_b, level_b)):
                if where.any():
                    cover[where] = sample(lev, at[where])[0]
        full = np.bincount(idx[rows], weights=cover, minlength=n) / np.maximum(
            np.bincount(idx[rows], minlength=n), 1
        )
        hidden = covered & (full >= 0.5)
    return Measurements(pts, residual, jac, d_bias, expected, value, informative, valid, idx, hidden)


_NO_POINTS = np.zeros(0, dtype=bool)


@njit(cache=True, nogil=True)
def _compare(
    value: FloatArray,
    grad: FloatArray,
    inside: BoolArray,
    expected: FloatArray,
    d_expected_d_bias: FloatArray,
    point_valid: BoolArray,
    normal: FloatArray,
    d_uv: FloatArray,
    s_count: int,
    n: int,
    sigma_px: float,
    edge_fit_tol: float,
    max_shift_px: float,
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray, BoolArray]:
    """:func:`measure`'s residuals, Jacobian and informative samples, compiled, with the edge
    test: (residual, jacobian, d_expected_d_bias, informative, valid).

    The edge test asks of each contour point whether its profile looks like the model's edge,
    shifted: its informative samples are fitted with a single shift along the normal
    (``r = g_n * shift``); where the profile left after that fit is still large (RMS above
    ``edge_fit_tol``), or the shift is beyond ``max_shift_px``, the image there holds something
    other than this edge (another body part's edge, a shadow's, a hole in the mask) and the
    point's samples are not informative, rather than allowed to pull.

    The arithmetic is the array formulation's, in its order: the Jacobian's sum starts from 0
    (as ``np.einsum``'s), the per-point sums run over the samples in order (as ``np.bincount``'s).
    """
    m = value.shape[0]
    n_par = d_uv.shape[2]
    residual = np.zeros(m)
    jac = np.zeros((m, n_par))
    d_bias = np.zeros(m)
    valid = np.zeros(m, dtype=np.bool_)
    informative = np.zeros(m, dtype=np.bool_)
    g_n = np.zeros(m)
    sgg = np.zeros(n)
    sgr = np.zeros(n)
    for k in range(m):
        p = k // s_count
        valid[k] = inside[k] and point_valid[p]
        if not valid[k]:
            continue
        g0, g1 = grad[k, 0], grad[k, 1]
        # an edge seen by the level has a gradient of about phi'(0)/sigma = 0.4/sigma per pixel
        informative[k] = np.sqrt(g0 * g0 + g1 * g1) * sigma_px > 0.04
        residual[k] = expected[k] - value[k]
        d_bias[k] = d_expected_d_bias[k]
        for q in range(n_par):
            acc = 0.0
            acc = acc + g0 * d_uv[p, 0, q]
            jac[k, q] = acc + g1 * d_uv[p, 1, q]
        if informative[k]:
            g_n[k] = g0 * normal[p, 0] + g1 * normal[p, 1]
            sgg[p] += g_n[k] * g_n[k]
            sgr[p] += g_n[k] * residual[k]
    # the samples across one contour point fitted with a single shift along the normal
    shift = np.zeros(n)
    for p in range(n):
        if sgg[p] > 0:
            shift[p] = sgr[p] / max(sgg[p], 1e-12)
    count = np.zeros(n)
    left2 = np.zeros(n)
    for k in range(m):
        if informative[k]:
            p = k // s_count
            left = residual[k] - g_n[k] * shift[p]
            count[p] += 1.0
            left2[p] += left * left
    for k in range(m):
        if informative[k]:
            p = k // s_count
            rms = np.sqrt(left2[p] / max(count[p], 1.0))
            informative[k] = rms < edge_fit_tol and abs(shift[p]) < max_shift_px
    return residual, jac, d_bias, informative, valid


def search_tip(
    geometry: ContourGeometry,
    level: BlurLevel,
    *,
    half_angle_deg: float = 30.0,
    rays: int = 9,
    max_stretch: float = 1.6,
    full_length_px: float | None = None,
    full_stretch: float = 1.2,
    body: BlurLevel | None = None,
) -> FloatArray | None:
    """Find the hand tip in the mask: the farthest reach of the forearm's blob beyond the wrist.

    Rays leave the wrist's image point within ``half_angle_deg`` of the forearm's image axis;
    along each, the mask's last fall through 0.5 within ``max_stretch`` times the predicted
    wrist-to-tip length marks the blob's end. The ray reaching farthest gives the tip. The hand
    may bend at the wrist, so the tip is sought over an angle, not only along the axis.

    Where the prediction tilts the forearm in depth more than the arm does, its wrist-to-tip
    image is short and the true tip lies beyond ``max_stretch`` times it: the rays then run
    inside the hand to their end and find nothing. ``full_length_px``, the hand's length as it
    would image at the wrist's depth square to the line of sight (the longest it can look,
    perspective aside), lets the rays run to ``full_stretch`` times that instead.

    ``body``, the blurred mask of the rest of the body where it has the forearm's colours (the
    other hand, the face), is not seen: a ray that runs into it has no end in view, as one that
    leaves the image, since the hand cannot be told from it there.

    Returns
    -------
    (2,) array or None
        The tip in pixels, or None where no ray finds an end (the tip outside the image, the
        forearm seen end-on).
    """
    if not geometry.valid[-1]:
        return None
    tip = geometry.uv_px[-1]
    axis = geometry.normal_px[-1]
    wrist = geometry.wrist_uv_px
    length = float(np.hypot(*(tip - wrist)))
    if not np.isfinite(length) or length < 4.0:
        return None
    far = max_stretch * length
    if full_length_px is not None and np.isfinite(full_length_px):
        far = max(far, full_stretch * full_length_px)
    c, s = _fan(half_angle_deg, rays)
    dirs = np.stack([c * axis[0] - s * axis[1], s * axis[0] + c * axis[1]], axis=1)  # (R, 2)
    return blob_end(level, wrist, dirs, 0.3 * length, far, body=body)


@lru_cache(maxsize=8)
def _fan(half_angle_deg: float, rays: int) -> tuple[FloatArray, FloatArray]:
    """Cosines and sines of ``rays`` angles evenly over +-``half_angle_deg``; read-only, shared."""
    ang = np.radians(np.linspace(-half_angle_deg, half_angle_deg, rays))
    c, s = np.cos(ang), np.sin(ang)
    c.flags.writeable = False
    s.flags.writeable = False
    return c, s


def search_tip_around(
    level: BlurLevel,
    elbow_uv_px: FloatArray,
    toward_shoulder: FloatArray,
    *,
    start_px: float,
    reach_px: float,
    rays: int = 32,
    clear_deg: float = 40.0,
    body: BlurLevel | None = None,
) -> FloatArray | None:
    """Find the hand tip where the predicted forearm is seen nearly end-on: the farthest reach
    of the forearm's blob from the elbow's image point, in any direction but back along the
    upper arm.

    A forearm foreshortened in the prediction has no image axis to search along: where the arm
    is in fact across the line of sight, its blob runs on from the elbow in a direction the
    prediction does not know (the prediction sits inside the blob, where the flat mask pulls it
    nowhere).

    Parameters
    ----------
    level : BlurLevel
        The forearm's blurred mask.
    elbow_uv_px : (2,) array
        The elbow's image point, pixels.
    toward_shoulder : (2,) array
        Unit image direction from the elbow toward the shoulder; rays within ``clear_deg``
        degrees of it are not cast (the upper arm's own blob, where it has the forearm's
        colours).
    start_px, reach_px : float
        The rays run from this far from the elbow (about the forearm's image radius: the elbow
        itself may lie on the sleeve's edge) to this far (the forearm and hand's image length
        square to the line of sight, with a margin).
    rays : int
        How many directions around the full turn, before those toward the shoulder are left out.
    body : BlurLevel or None
        As for :func:`search_tip`.

    Returns
    -------
    (2,) array or None
        The blob's farthest end in pixels, or None (see :func:`blob_end`).
    """
    if not (np.isfinite(elbow_uv_px).all() and np.isfinite(toward_shoulder).all()) or reach_px <= start_px:
        return None
    ang = np.arange(rays) * (2.0 * np.pi / rays)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    if clear_deg > 0:
        keep = dirs @ toward_shoulder < np.cos(np.radians(clear_deg))
        # listed from just past the cleared arc round to it, so that rays next to each other in
        # the list are next to each other on the circle (blob_end joins the blob across them)
        cleared = np.nonzero(~keep)[0]
        first = int(cleared[-1] + 1) % rays if len(cleared) else 0
        dirs = np.roll(dirs, -first, axis=0)[np.roll(keep, -first)]
    return blob_end(level, elbow_uv_px, dirs, start_px, reach_px, body=body)


def blob_end(
    level: BlurLevel,
    origin_px: FloatArray,
    dirs: FloatArray,
    start_px: float,
    far_px: float,
    *,
    body: BlurLevel | None = None,
) -> FloatArray | None:
    """The farthest end of the blob that holds ``origin_px``, along rays from it.

    Along each ray the blob's end is the mask's last fall through 0.5 onto a seen sample, where
    the blob reaches the ray (from its start, or across from a neighbouring ray it reaches: a
    hole where the rays start is no other blob) and the ray stays mostly inside from there up to
    that fall. Samples out of the image, or on ``body`` (blurred above 0.25), are not seen.

    Parameters
    ----------
    level : BlurLevel
        The blurred mask.
    origin_px : (2,) array
        Where the rays leave from, pixels.
    dirs : (R, 2) array
        Unit image directions of the rays.
    start_px, far_px : float
        The stretch of each ray that is sampled, pixels from ``origin_px``.
    body : BlurLevel or None
        Where the blob cannot be told from the rest of the body.

    Returns
    -------
    (2,) array or None
        The farthest end in pixels; None where no ray ends within reach, or where a ray still
        inside the blob where it stops being seen runs on farther than that end (the blob goes
        on out of view: the end found is its side).
    """
    step = max(1.0, level.sigma_px / 2.0)
    dist = np.arange(start_px, far_px, step)
    if len(dist) < 2 or len(dirs) == 0:  # a short tip on a coarse level: no profile to find an end in
        return None
    body_args: tuple[F32Array, float, float, float, bool] = (
        (_NO_BODY, 1.0, 0.0, 0.0, False) if body is None else (*body.kernel_args, True)
    )
    found, x, y = blob_end_kernel(
        *(level.kernel_args + body_args),
        np.asarray(origin_px, dtype=float),
        np.ascontiguousarray(dirs, dtype=float),
        dist,
        float(step),
    )
    return np.array([x, y]) if found else None


_NO_BODY = np.zeros((1, 1), np.float32)


def tip_beyond_view(
    geometry: ContourGeometry,
    level: BlurLevel,
    width: int,
    height: int,
    *,
    within_px: float = 60.0,
    body: BlurLevel | None = None,
) -> float | None:
    """How far the hand tip must at least move along the forearm's image axis to leave the view,
    when the forearm's blob runs on from the predicted tip to the image border (so the hand ends
    beyond it); with ``body``, also to where the blob runs into the rest of the body of the
    forearm's colours (the other hand, the face), beyond which the tip cannot be told.

    Parameters
    ----------
    geometry : ContourGeometry
        The predicted contour; its hand tip and the forearm's image axis there are used.
    level : BlurLevel
        The forearm's blurred mask. Only its rectangle is seen: where that stops short of the
        border, the answer is None.
    width, height : int
        Image size, pixels.
    within_px : float
        The border is looked for this far from the predicted tip at most, pixels.
    body : BlurLevel or None
        The rest of the body where it has the forearm's colours, blurred (above 0.25 counts).

    Returns
    -------
    float or None
        Distance from the predicted tip to the border (or the body) along the axis, pixels;
        None when the blob does not run on to it, or it is farther than ``within_px``.
    """
    if not geometry.valid[-1]:
        return None
    tip = geometry.uv_px[-1]
    axis = geometry.normal_px[-1]
    # distance along the axis to the border of the image (pixel centres 0 .. size - 1)
    reach = []
    for k, size in ((0, width), (1, height)):
        if axis[k] > 1e-9:
            reach.append((size - 1 - tip[k]) / axis[k])
        elif axis[k] < -1e-9:
            reach.append(-tip[k] / axis[k])
    if not reach:
        return None
    to_border = float(min(reach))
    step = max(1.0, level.sigma_px / 2.0)
    if body is not None:
        # the first step along the axis onto the body, if it comes before the border
        dist = np.arange(0.0, min(to_border, within_px), step)
        on_body, _, seen = sample(body, tip[None, :] + dist[:, None] * axis[None, :])
        hit = np.nonzero(seen & (on_body > 0.25))[0]
        if len(hit):
            to_border = float(dist[hit[0]])
    if not 0.0 < to_border <= within_px:
        return None
    pts = tip[None, :] + np.arange(0.0, to_border - level.sigma_px, step)[:, None] * axis[None, :]
    if len(pts) == 0:
        return None
    value, _, ok = sample(level, pts)
    if not (ok.all() and (value >= 0.5).all()):
        return None
    return to_border
