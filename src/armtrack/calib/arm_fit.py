"""The shoulder's place from a few held poses.

The tracker takes the shoulder's position and the arm's lengths as given, and where they are a
few centimetres off, the outline that best fits the image is that of a pose tilted in depth: a
shoulder stated 3 cm low costs 21 points of the 74 % of frames tracked (docs/figures.md, "A setup
measured a little wrong"). While the arm tracks one pose, the angles absorb the shoulder's error;
over poses that point the upper arm different ways (out to the side, raised, forward, hanging),
they cannot, as the shoulder is the point all of them turn about.

:func:`fit_arm` takes the foreground masks of such poses and a first guess of each pose (from
the tracker, told the setup as measured) and fits the shoulder's position and each pose's four
angles by least squares on the difference between the model's silhouette and the mask, both
blurred, coarse to fine (:func:`scipy.optimize.least_squares`, robust loss). The model's blurred
silhouette is computed in closed form from the outline (:func:`blurred_silhouette`), so that the
cost is smooth in the pose, as no rasterised fill is at the scale of the finite differences. The
pixels that are foreground in most of the poses (the torso, the head, the other arm) are the
body's and carry no evidence, as the paper's flat regions.

The scale of the scene is not in the images (an arm twice as large twice as far away images
alike): what places the shoulder along the camera's line of sight is the outline's width and
length against the stated diameters and lengths, and where those are off, so is the depth. On
this project's renderer, which draws the forearm about a tenth slimmer than the cone of its
stated diameters (and the upper arm with a bulge, the hand wider), the found shoulder lies 2 to 3
cm too far from the camera, whatever the error it started from, and within a centimetre across
the line of sight. The lengths and the diameters
can be fitted too (``fit_lengths``, ``fit_diameters``, each with a prior), but on that renderer
both made the shoulder worse (docs/figures.md, "A setup measured a little wrong"), so neither is the
default, nor offered by ``armtrack calibrate arm``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import least_squares
from scipy.special import ndtr

from armtrack.geometry.arm import (
    ArmChart,
    ArmPose,
    ArmShape,
    joint_positions,
    pose_from_angles,
    tangent_basis,
)
from armtrack.geometry.camera import Camera

FloatArray = NDArray[np.float64]
U8Array = NDArray[np.uint8]

#: Units of the fitted parameters: centimetres for the shoulder and lengths, centiradians for the
#: angles, so that a unit moves the outline by a few pixels at the paper's distance.
_CM = 0.01
_CRAD = 0.01
#: Unit of the fitted diameter scales (2 %).
_DIAMETER_UNIT = 0.02


@dataclass(frozen=True)
class ArmFitOptions:
    """How the fit runs.

    Attributes
    ----------
    levels : tuple of int
        Image reduction factors, coarse to fine; each level starts from the last one's estimate.
    sigma_px : float
        Blur of both silhouettes, in each level's pixels.
    body_share : float
        A pixel foreground in at least this share of the poses is the body's, not the arm's.
    margin_px : float
        How far around the first guess's silhouette the image is compared (full-size pixels).
    fit_diameters : bool
        Also fit a scale of each limb's diameters. Off by default: the outline's width is much of
        what tells the shoulder's distance from the camera, and with the diameters free the fit
        slides along the line of sight (on this project's renderer, 11 cm toward the camera).
    diameter_prior : float
        Standard deviation of those scales around 1 (a weak prior).
    fit_lengths : bool
        Also fit the upper arm's length and the elbow-to-hand-tip reach. Off by default: with
        both stated 2 cm long, the reach came out 8 cm long (the drawn hand is wider than the
        model's, and a longer forearm covers more of it).
    length_prior_m : float
        Standard deviation of the measured lengths (their prior) where they are fitted.
    shoulder_prior_m : float
        Standard deviation of the stated shoulder (a weak prior that keeps the fit from running
        off where the poses say little).
    pixel_sigma : float
        Standard deviation of one blurred-mask pixel's difference (model error and noise); with
        the blur's correlation area it scales the parameters' reported standard deviations.
    robust_scale : float
        Where a pixel's difference is larger than this, its weight falls (soft L1 loss).
    max_evaluations : int
        Evaluations of the cost per level, at most (each Jacobian takes 2 (n + 4) more, n the
        shared numbers fitted).
    """

    levels: tuple[int, ...] = (4, 2)
    sigma_px: float = 1.5
    body_share: float = 0.75
    margin_px: float = 12.0
    fit_diameters: bool = False
    diameter_prior: float = 0.3
    fit_lengths: bool = False
    length_prior_m: float = 0.02
    shoulder_prior_m: float = 0.10
    pixel_sigma: float = 0.1
    robust_scale: float = 0.3
    max_evaluations: int = 50


@dataclass(frozen=True, eq=False)
class PoseView:
    """One held pose: the frame's foreground ``mask`` (H, W) of 0 and 1, and a first guess."""

    mask: U8Array
    pose: ArmPose


@dataclass(frozen=True, eq=False)
class ArmFit:
    """What :func:`fit_arm` found.

    Attributes
    ----------
    arm : ArmShape
        The arm with the fitted shoulder (and lengths and diameters, where fitted), in the
        setup's world frame.
    poses : list of ArmPose
        Each view's fitted pose.
    shoulder_shift_m : (3,) array
        Fitted shoulder minus the stated one, world frame.
    shoulder_std_m : (3,) array
        Its standard deviation (from the fit's curvature; a guide, not a guarantee).
    lengths_shift_m : (2,) array
        Upper-arm length and elbow-to-tip reach minus the stated ones (zero where not fitted).
    diameter_scales : (2,) array
        The upper arm's and the forearm's fitted diameters over the stated ones (one where not
        fitted).
    agreement_before, agreement_after : (K,) arrays
        Per view, the two silhouettes' intersection over their union (each where its blurred
        value is above one half), with the first guess and with the fit, both over the pixels the
        fit's finest level compares last.
    cost : float
        The fit's robust cost at the finest level (half the sum of the loss over the pixels and
        the priors' rows).
    """

    arm: ArmShape
    poses: list[ArmPose]
    shoulder_shift_m: FloatArray
    shoulder_std_m: FloatArray
    lengths_shift_m: FloatArray
    diameter_scales: FloatArray
    agreement_before: FloatArray
    agreement_after: FloatArray
    cost: float


def body_mask(masks: Sequence[U8Array], share: float) -> U8Array:
    """Pixels foreground in at least ``share`` of ``masks``: the body, which the arm moves in
    front of but which stays where it is."""
    count = np.zeros(masks[0].shape, dtype=np.int32)
    for m in masks:
        count += m > 0
    return (count >= math.ceil(share * len(masks) - 1e-9)).astype(np.uint8)


def arm_with(
    arm: ArmShape,
    shoulder_shift_m: FloatArray,
    lengths_shift_m: FloatArray,
    diameter_scales: FloatArray | None = None,
) -> ArmShape:
    """``arm`` with its shoulder moved, its upper-arm length and elbow-to-tip reach changed (the
    change of reach goes to the forearm, so that the hand's length stays as measured) and the
    upper arm's and the forearm's diameters scaled."""
    shoulder = arm.shoulder_world + np.asarray(shoulder_shift_m, dtype=float)
    su, sf = (1.0, 1.0) if diameter_scales is None else (float(v) for v in diameter_scales)
    return replace(
        arm,
        shoulder=(float(shoulder[0]), float(shoulder[1]), float(shoulder[2])),
        upper_arm_diameter=(arm.upper_arm_diameter[0] * su, arm.upper_arm_diameter[1] * su),
        forearm_diameter=(arm.forearm_diameter[0] * sf, arm.forearm_diameter[1] * sf),
        upper_arm_length=arm.upper_arm_length + float(lengths_shift_m[0]),
        forearm_length=arm.forearm_length + float(lengths_shift_m[1]),
    )


def limb_hulls(camera: Camera, arm: ArmShape, pose: ArmPose, points: int = 24) -> list[FloatArray]:
    """Image outlines (K, 2) of the upper arm, and of the forearm with the hand (the forearm's
    wrist end carried on to the tip, as :func:`armtrack.estimation.measurements.limb_polygons`
    has it): each the convex hull of the images of its two end circles, the image of a truncated
    cone; a limb with a point behind the camera is left out."""
    joints = joint_positions(arm, pose)
    phi = np.linspace(0.0, 2.0 * np.pi, points, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    out = []
    limbs = (
        (joints.shoulder, joints.elbow, arm.upper_arm_diameter[0] / 2.0, arm.upper_arm_diameter[1] / 2.0),
        (joints.elbow, joints.hand, arm.forearm_diameter[0] / 2.0, arm.forearm_diameter[1] / 2.0),
    )
    for start, end, r0, r1 in limbs:
        e1, e2 = tangent_basis(end - start)
        circle = ring[:, :1] * e1 + ring[:, 1:] * e2
        pts = np.concatenate([start + r0 * circle, end + r1 * circle])
        uv, front = camera.project(pts)
        if not front.all() or not np.all(np.isfinite(uv)):
            continue
        hull = cv2.convexHull(uv.astype(np.float32))
        out.append(np.asarray(hull, dtype=np.float64).reshape(-1, 2))
    return out


def blurred_silhouette(hulls: list[FloatArray], u: FloatArray, v: FloatArray, sigma_px: float) -> FloatArray:
    """The union of convex outlines ``hulls`` blurred by a Gaussian of ``sigma_px``, at the points
    ``(u, v)``: the normal distribution's tail at the signed distance to the outline (the largest
    of the distances to its edges' lines, negative inside), which is the blurred edge of a shape
    wider than a few sigma, and smooth in the outline's vertices."""
    if not hulls:
        return np.zeros(len(u))
    points = np.stack([u, v, np.ones_like(u)], axis=1)
    nearest = np.full(len(u), np.inf)
    for hull in hulls:
        edge = np.roll(hull, -1, axis=0) - hull
        length = np.hypot(edge[:, 0], edge[:, 1])
        ok = length > 1e-9
        a, edge, length = hull[ok], edge[ok], length[ok]
        normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / length[:, None]
        # outward normals: the polygon's centre lies on their negative side
        side = np.einsum("ij,ij->i", hull.mean(axis=0) - a, normal)
        normal = np.where((side > 0)[:, None], -normal, normal)
        lines = np.concatenate([normal, -np.einsum("ij,ij->i", a, normal)[:, None]], axis=1)
        nearest = np.minimum(nearest, (points @ lines.T).max(axis=1))
    return np.asarray(ndtr(-nearest / sigma_px), dtype=float)


class _Level:
    """The views at one image reduction: blurred masks, compared pixels, and the model's render."""

    def __init__(
        self,
        camera: Camera,
        masks: Sequence[U8Array],
        body: U8Array,
        guesses: list[tuple[ArmShape, ArmPose]],
        factor: int,
        options: ArmFitOptions,
    ):
        self.camera = camera
        self.factor = factor
        self.sigma = options.sigma_px
        h, w = masks[0].shape
        self.shape_px = (math.ceil(h / factor), math.ceil(w / factor))
        size = (self.shape_px[1], self.shape_px[0])
        # the body grown by the blur's reach: its edge is no evidence of the arm either
        grow = max(1, int(round(2 * self.sigma)))
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1))
        body_small = cv2.dilate((_reduced(body, factor) > 0.5).astype(np.uint8), kernel)
        margin = int(math.ceil(options.margin_px / factor + 3 * self.sigma))
        # the blur of the model's silhouette in full-size pixels, with the averaging of each
        # full-size pixel and of each reduced one (boxes of 1 / f and 1 reduced pixel)
        self.sigma_full = factor * math.sqrt(self.sigma**2 + 1.0 / 12.0 + 1.0 / (12.0 * factor**2))
        self.pixels: list[tuple[FloatArray, FloatArray]] = []
        self.targets: list[FloatArray] = []
        for mask, (arm, pose) in zip(masks, guesses, strict=True):
            small = _reduced(mask, factor)
            hulls = limb_hulls(camera, arm, pose)
            if hulls:
                pts = np.concatenate(hulls)
                lo = np.floor((pts.min(axis=0) + 0.5) / factor - 0.5).astype(int) - margin
                hi = np.ceil((pts.max(axis=0) + 0.5) / factor - 0.5).astype(int) + margin + 1
                x0, y0 = max(0, int(lo[0])), max(0, int(lo[1]))
                x1, y1 = min(size[0], int(hi[0])), min(size[1], int(hi[1]))
            else:
                x0, y0, x1, y1 = 0, 0, 0, 0
            target = self._blur(small)[y0:y1, x0:x1]
            # only near an edge, the mask's or the first guess's, does a pixel tell anything: the
            # band around both, as wide as the outline may move, less the body
            yy, xx = np.mgrid[y0:y1, x0:x1]
            u_all = ((xx + 0.5) * factor - 0.5).ravel().astype(float)
            v_all = ((yy + 0.5) * factor - 0.5).ravel().astype(float)
            guess = blurred_silhouette(hulls, u_all, v_all, self.sigma_full).reshape(target.shape)
            edge = ((target > 0.02) & (target < 0.98)) | ((guess > 0.02) & (guess < 0.98))
            reach = max(1, int(math.ceil(options.margin_px / factor)))
            grown = cv2.dilate(
                edge.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach + 1,) * 2)
            )
            rows, cols = np.nonzero((grown > 0) & (body_small[y0:y1, x0:x1] == 0))
            # reduced pixel (r, c) is centred on full-size (c + 0.5) f - 0.5, (r + 0.5) f - 0.5
            u = ((cols + x0 + 0.5) * factor - 0.5).astype(np.float64)
            v = ((rows + y0 + 0.5) * factor - 0.5).astype(np.float64)
            self.pixels.append((u, v))
            self.targets.append(target[rows, cols].astype(np.float64))

    def _blur(self, img: NDArray[np.float32]) -> NDArray[np.float32]:
        blurred = cv2.GaussianBlur(img, (0, 0), self.sigma, borderType=cv2.BORDER_REPLICATE)
        return np.asarray(blurred, dtype=np.float32)

    def model(self, k: int, arm: ArmShape, pose: ArmPose) -> FloatArray:
        """The model's blurred silhouette at view ``k``'s compared pixels: a smooth function of
        the pose, unlike any rasterised fill."""
        u, v = self.pixels[k]
        return blurred_silhouette(limb_hulls(self.camera, arm, pose), u, v, self.sigma_full)

    def residual(self, k: int, arm: ArmShape, pose: ArmPose) -> FloatArray:
        return self.model(k, arm, pose) - self.targets[k]

    def agreement(self, k: int, arm: ArmShape, pose: ArmPose) -> float:
        model = self.model(k, arm, pose) > 0.5
        image = self.targets[k] > 0.5
        judged = model | image
        return float(np.mean(model[judged] == image[judged])) if judged.any() else 0.0


def _reduced(mask: U8Array, factor: int) -> NDArray[np.float32]:
    """``mask``'s share of foreground in each ``factor`` x ``factor`` block: the image padded to
    whole blocks first (its edge repeated), so that a reduced pixel covers exactly one block."""
    h, w = mask.shape
    padded = cv2.copyMakeBorder(mask.astype(np.float32), 0, -h % factor, 0, -w % factor, cv2.BORDER_REPLICATE)
    size = (padded.shape[1] // factor, padded.shape[0] // factor)
    return np.asarray(cv2.resize(padded, size, interpolation=cv2.INTER_AREA), dtype=np.float32)


def grouped_jacobian(
    residuals: Callable[[FloatArray], FloatArray],
    x: FloatArray,
    n_global: int,
    offsets: NDArray[np.int64],
    *,
    step: float,
    per_view: int = 4,
) -> FloatArray:
    """Central differences of ``residuals`` at ``x`` for a fit whose first ``n_global`` numbers
    are shared by all views and whose every view then has ``per_view`` numbers of its own, its
    residuals being rows ``offsets[k]:offsets[k + 1]`` (any rows after ``offsets[-1]`` depend on
    the shared numbers alone): the shared numbers one at a time, then each of a view's numbers
    for all views at once, since a view's residuals depend on its own numbers only. That takes
    ``2 * (n_global + per_view)`` evaluations, not ``2 * len(x)``.
    """
    n_views = len(offsets) - 1

    def difference(along: NDArray[np.bool_]) -> FloatArray:
        d = np.where(along, step, 0.0)
        return np.asarray((residuals(x + d) - residuals(x - d)) / (2 * step))

    index = np.arange(len(x))
    shared = [difference(index == j) for j in range(n_global)]
    own = [difference((index >= n_global) & ((index - n_global) % per_view == a)) for a in range(per_view)]
    jac = np.zeros((len((shared + own)[0]), len(x)))
    for j, col in enumerate(shared):
        jac[:, j] = col
    for a, col in enumerate(own):
        for k in range(n_views):
            lo, hi = int(offsets[k]), int(offsets[k + 1])
            jac[lo:hi, n_global + per_view * k + a] = col[lo:hi]
    return jac


def fit_arm(
    camera: Camera, arm: ArmShape, views: Sequence[PoseView], options: ArmFitOptions | None = None
) -> ArmFit:
    """Fit the shoulder (and, where the options ask, the diameters and lengths) to held poses;
    see the module docstring.

    Parameters
    ----------
    camera : Camera
    arm : ArmShape
        The arm as stated; the shoulder starts where it says.
    views : sequence of PoseView
        At least three held poses, each a full-size mask and a first guess of the pose.
    options : ArmFitOptions, optional

    Returns
    -------
    ArmFit

    Raises
    ------
    ValueError
        With fewer than three views, or views whose masks differ in size from the camera's.
    """
    opts = options or ArmFitOptions()
    if len(views) < 3:
        raise ValueError(f"the arm's fit needs at least 3 held poses, got {len(views)}")
    for v in views:
        if v.mask.shape != (camera.height, camera.width):
            h, w = v.mask.shape
            raise ValueError(f"a mask of {w}x{h} for a camera of {camera.width}x{camera.height}")
    # the fitted numbers shared by all views: the shoulder, then the diameters' scales, then the
    # lengths; each view's four angles follow
    i_diam = 3
    i_len = i_diam + (2 if opts.fit_diameters else 0)
    n_global = i_len + (2 if opts.fit_lengths else 0)
    charts = [ArmChart.at(v.pose) for v in views]
    masks = [v.mask for v in views]
    body = body_mask(masks, opts.body_share)
    x = np.zeros(n_global + 4 * len(views))

    def unpack(xv: FloatArray) -> tuple[ArmShape, list[ArmPose]]:
        lengths = xv[i_len : i_len + 2] * _CM if opts.fit_lengths else np.zeros(2)
        scales = 1.0 + xv[i_diam : i_diam + 2] * _DIAMETER_UNIT if opts.fit_diameters else np.ones(2)
        shape = arm_with(arm, xv[:3] * _CM, lengths, scales)
        poses = [
            pose_from_angles(c, xv[n_global + 4 * k : n_global + 4 * k + 4] * _CRAD)[0]
            for k, c in enumerate(charts)
        ]
        return shape, poses

    def prior_rows(xv: FloatArray) -> FloatArray:
        rows = [xv[:3] * _CM / opts.shoulder_prior_m]
        if opts.fit_diameters:
            rows.append(xv[i_diam : i_diam + 2] * _DIAMETER_UNIT / opts.diameter_prior)
        if opts.fit_lengths:
            rows.append(xv[i_len : i_len + 2] * _CM / opts.length_prior_m)
        return np.concatenate(rows)

    shape0, poses0 = unpack(x)
    cov = np.full((n_global, n_global), np.nan)
    sol = None
    for factor in opts.levels:
        shape_i, poses_i = unpack(x)
        level = _Level(camera, masks, body, [(shape_i, p) for p in poses_i], factor, opts)
        # pixels, as the blurred values differ, scaled so that the prior rows compare with them:
        # the samples within one blur's area share their errors, counting as about one
        corr = math.sqrt(4.0 * math.pi * opts.sigma_px**2)
        w_px = 1.0 / (opts.pixel_sigma * corr)
        sizes = [len(t) for t in level.targets]
        offsets = np.concatenate([[0], np.cumsum(sizes)])

        def residuals(xv: FloatArray, level: _Level = level, w_px: float = w_px) -> FloatArray:
            shape, poses = unpack(xv)
            parts = [level.residual(k, shape, p) * w_px for k, p in enumerate(poses)]
            return np.concatenate([*parts, prior_rows(xv)])

        def jacobian(
            xv: FloatArray,
            residuals: Callable[[FloatArray], FloatArray] = residuals,
            offsets: NDArray[np.int64] = offsets,
        ) -> FloatArray:
            # a quarter of a centimetre or centiradian: about a full-size pixel
            return grouped_jacobian(residuals, xv, n_global, offsets, step=0.25)

        sol = least_squares(
            residuals,
            x,
            jac=jacobian,  # type: ignore[arg-type]
            method="trf",
            tr_solver="exact",
            loss="soft_l1",
            f_scale=opts.robust_scale * w_px,
            max_nfev=opts.max_evaluations,
            x_scale=1.0,
        )
        x = sol.x
        try:
            factor_jtj = cho_factor(sol.jac.T @ sol.jac)
            cov = cho_solve(factor_jtj, np.eye(len(x)))[:n_global, :n_global]
        except np.linalg.LinAlgError:
            cov = np.full((n_global, n_global), np.nan)
    assert sol is not None, "at least one level"
    shape_f, poses_f = unpack(x)
    # both judged on the same pixels, those around the fit's outline and the mask's edges
    last = _Level(camera, masks, body, [(shape_f, p) for p in poses_f], opts.levels[-1], opts)
    agreement_before = np.array([last.agreement(k, shape0, p) for k, p in enumerate(poses0)])
    agreement_after = np.array([last.agreement(k, shape_f, p) for k, p in enumerate(poses_f)])
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * _CM
    return ArmFit(
        arm=shape_f,
        poses=poses_f,
        shoulder_shift_m=x[:3] * _CM,
        shoulder_std_m=std[:3],
        lengths_shift_m=x[i_len : i_len + 2] * _CM if opts.fit_lengths else np.zeros(2),
        diameter_scales=1.0 + x[i_diam : i_diam + 2] * _DIAMETER_UNIT if opts.fit_diameters else np.ones(2),
        agreement_before=agreement_before,
        agreement_after=agreement_after,
        cost=float(sol.cost),
    )
