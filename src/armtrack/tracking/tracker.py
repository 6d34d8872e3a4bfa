"""The tracker: the paper's system, composed from the background model, measurements and filter.

Per frame: predict the state with the velocity random walk; classify the pixels around the
predicted arm into foreground; blur the mask at a few levels, coarse to fine; at each level sample
it across the predicted contour and update the state (an iterated extended Kalman filter: each
level re-linearises at the previous level's estimate); re-centre the angle charts on the
estimate; decide the status from how much of the predicted contour the image supports.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from armtrack.estimation.dynamics import BIAS, N_ANGLES, N_STATE, Dynamics
from armtrack.estimation.filter import Gaussian, information_update, predict, symmetrise
from armtrack.estimation.measurements import (
    ContourGeometry,
    MeasurementOptions,
    Measurements,
    contour_geometry,
    limb_polygons,
    measure,
    merge_by_point,
    outline_polylines,
)
from armtrack.geometry.arm import (
    ArmChart,
    ArmPose,
    joint_angles,
    pose_from_angles,
    pose_from_positions,
    recentre,
)
from armtrack.geometry.camera import Camera
from armtrack.io.setup import Setup
from armtrack.tracking.result import FrameResult
from armtrack.vision.background import BackgroundLearner, BackgroundModel, BackgroundOptions, classify
from armtrack.vision.colour import ColourOptions, LimbColours, learn_limb_colours, limb_mask
from armtrack.vision.sampling import BlurLevel, blur_level

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrackerOptions:
    """Everything the tracker can be told.

    Attributes
    ----------
    levels : tuple of int
        Blur-pyramid factors, coarse to fine; ``(1,)`` is the paper's single level.
    robust_scale : float
        Residuals beyond this many ``value_sigma`` are down-weighted (Cauchy weights), so that a
        shadow or the other arm pulls little.
    initial_angle_std, initial_velocity_std : float
        Prior standard deviations at the start pose, rad and rad/s.
    lose_support, lose_frames : float, int
        The track is ``lost`` after ``lose_frames`` consecutive frames in which less than
        ``lose_support`` of the contour the image can judge agrees with it.
    max_elbow_flexion : float
        Joint limit, radians (0 is a straight arm).
    """

    background: BackgroundOptions = field(default_factory=BackgroundOptions)
    #: Colour models per limb (None: the paper's plain foreground mask).
    colour: ColourOptions | None = field(default_factory=ColourOptions)
    measurement: MeasurementOptions = field(default_factory=MeasurementOptions)
    dynamics: Dynamics = field(default_factory=Dynamics)
    levels: tuple[int, ...] = (4, 2, 1)
    robust_scale: float = 2.5
    initial_angle_std: float = 0.05
    initial_velocity_std: float = 0.3
    lose_support: float = 0.35
    lose_frames: int = 6
    max_elbow_flexion: float = math.radians(160.0)
    initial_bias_std_px: float = 1.0
    #: Fill ``FrameResult.outline_uv_px`` (for displays; costs about a millisecond a frame).
    want_outline: bool = False
    default_fps: float = 30.0


@dataclass
class _Track:
    chart: ArmChart
    state: Gaussian
    time_s: float
    bad_frames: int = 0
    colours: tuple[LimbColours, LimbColours] | None = None


class Tracker:
    """Stateful driver of the per-frame steps (the steps themselves are pure functions).

    Feed frames in order with :meth:`process`; the first ``setup.background_frames`` frames
    (or those given to :meth:`learn_background`) build the background model.
    """

    def __init__(self, setup: Setup, options: TrackerOptions | None = None):
        self.setup = setup
        self.options = options or TrackerOptions()
        self._learner = BackgroundLearner()
        self.background: BackgroundModel | None = None
        self._track: _Track | None = None
        self._status = "init"

    # ------------------------------------------------------------------ background
    def learn_background(self, frame_bgr: NDArray[np.uint8]) -> None:
        self._learner.add(frame_bgr)

    def finish_background(self) -> None:
        self.background = self._learner.model(self.options.background)

    @property
    def camera(self) -> Camera:
        return self.setup.camera

    # ------------------------------------------------------------------ per frame
    def process(self, frame_bgr: NDArray[np.uint8], time_s: float, frame: int) -> FrameResult:
        """Track one frame and say what is known of the arm."""
        if self.background is None:
            if frame < self.setup.background_frames:
                self.learn_background(frame_bgr)
                return FrameResult(frame, time_s, "init", "learning the background")
            if self._learner.count == 0:
                return FrameResult(frame, time_s, "init", "no background frames")
            self.finish_background()
        if self._track is None:
            start = self.setup.start
            if start is None or not start.has_pose or frame < start.frame:
                return FrameResult(frame, time_s, "init", "waiting for the start pose")
            self._track = self._initial_track(frame_bgr, time_s)
            return self._step(frame_bgr, time_s, frame, first=True)
        return self._step(frame_bgr, time_s, frame, first=False)

    def _initial_track(self, frame_bgr: NDArray[np.uint8], time_s: float) -> _Track:
        start = self.setup.start
        assert start is not None and start.elbow is not None and start.hand is not None
        pose = pose_from_positions(self.setup.arm, np.array(start.elbow), np.array(start.hand))
        opts = self.options
        cov = np.diag(
            [opts.initial_angle_std**2] * N_ANGLES
            + [opts.initial_velocity_std**2] * N_ANGLES
            + [opts.initial_bias_std_px**2]
        )
        chart = ArmChart.at(pose)
        return _Track(chart, Gaussian(np.zeros(N_STATE), cov), time_s, colours=self._learn_colours(frame_bgr, pose))

    def _learn_colours(self, frame_bgr: NDArray[np.uint8], pose: ArmPose) -> tuple[LimbColours, LimbColours] | None:
        """Colour models of both limbs from a frame where the arm is at ``pose``."""
        if self.options.colour is None or self.background is None:
            return None
        from armtrack.geometry.arm import joint_positions

        import cv2

        joints = joint_positions(self.setup.arm, pose)
        fg = classify(self.background, frame_bgr).mask
        masks = []
        for poly in limb_polygons(self.camera, self.setup.arm, joints):
            m = np.zeros(fg.shape, np.uint8)
            if poly is not None and np.isfinite(poly).all():
                cv2.fillPoly(m, [np.round(poly * 4).astype(np.int32)], 1, shift=2)
                m = cv2.erode(m, np.ones((5, 5), np.uint8))
            masks.append(m)
        upper, fore = learn_limb_colours(frame_bgr, fg, masks, self.options.colour)
        return upper, fore

    def _step(self, frame_bgr: NDArray[np.uint8], time_s: float, frame: int, *, first: bool) -> FrameResult:
        assert self._track is not None and self.background is not None
        opts = self.options
        track = self._track
        t0 = time.perf_counter()
        dt = time_s - track.time_s
        if not first:
            if not dt > 0:
                dt = 1.0 / (self.camera.fps or opts.default_fps)
            prior = predict(track.state, opts.dynamics.transition(dt), opts.dynamics.process_cov(dt))
        else:
            prior = track.state
        geom = contour_geometry(
            self.camera, self.setup.arm, track.chart, prior.mean[:N_ANGLES], opts.measurement
        )
        t1 = time.perf_counter()
        roi = _roi(geom, self.camera, max(opts.levels), opts)
        if roi is None:
            return self._lose(frame, time_s, track, prior, "the predicted arm left the image", {})
        fg = classify(self.background, frame_bgr, roi=roi)
        origin = (roi[0], roi[1])
        masks = [fg.mask, fg.mask]
        if track.colours is not None:
            masks = [limb_mask(fg.ycc, fg.mask, c) for c in track.colours]
        upper_levels = [blur_level(masks[0], factor=f, origin_px=origin) for f in opts.levels]
        fore_levels = (
            upper_levels if masks[1] is masks[0] else [blur_level(masks[1], factor=f, origin_px=origin) for f in opts.levels]
        )
        t2 = time.perf_counter()
        post, meas, geom_last, t_meas = self._iterate(track.chart, prior, geom, upper_levels, fore_levels)
        t3 = time.perf_counter()
        stage_ms = {
            "preprocess": (t2 - t1) * 1e3,
            "measure": (t_meas + (t1 - t0)) * 1e3,
            "filter": (t3 - t2 - t_meas) * 1e3,
        }
        if post is None or meas is None:
            return self._lose(frame, time_s, track, prior, "the update was singular", stage_ms)
        support, judged = _support(meas)
        reason = ""
        if judged < 4:
            track.bad_frames += 1
            reason = "no foreground where the arm should be"
        elif support < opts.lose_support:
            track.bad_frames += 1
            reason = f"only {support:.0%} of the contour agrees with the image"
        else:
            track.bad_frames = 0
        post = _apply_joint_limits(track.chart, post, opts.max_elbow_flexion)
        chart, post = _recentred(track.chart, post)
        self._track = _Track(chart, post, time_s, track.bad_frames, track.colours)
        status = "lost" if track.bad_frames >= opts.lose_frames else "tracking"
        self._status = status
        return self._result(frame, time_s, status, reason, chart, post, meas, stage_ms)

    def _iterate(
        self,
        chart: ArmChart,
        prior: Gaussian,
        geom: ContourGeometry,
        upper_levels: list[BlurLevel],
        fore_levels: list[BlurLevel],
    ) -> tuple[Gaussian | None, Measurements | None, ContourGeometry, float]:
        """Coarse-to-fine iterated EKF updates; returns the posterior, the last measurements."""
        opts = self.options
        sigma_v = opts.measurement.value_sigma
        x_i = prior.mean
        post: Gaussian | None = None
        meas: Measurements | None = None
        t_meas = 0.0
        upper_points = np.zeros(len(geom.uv_px), dtype=bool)
        upper_points[: 2 * opts.measurement.points_per_edge] = True
        for k, (level_u, level_f) in enumerate(zip(upper_levels, fore_levels, strict=True)):
            ts = time.perf_counter()
            if k > 0:
                geom = contour_geometry(self.camera, self.setup.arm, chart, x_i[:N_ANGLES], opts.measurement)
            bias = float(x_i[BIAS])
            meas = measure(geom, level_u, opts.measurement, bias_px=bias)
            if level_f is not level_u:
                meas = merge_by_point(meas, measure(geom, level_f, opts.measurement, bias_px=bias), upper_points)
            t_meas += time.perf_counter() - ts
            h = np.zeros((len(meas.residual), N_STATE))
            h[:, :N_ANGLES] = meas.jacobian
            h[:, BIAS] = -meas.d_expected_d_bias
            scaled = meas.residual / (opts.robust_scale * sigma_v)
            weights = np.where(meas.informative, 1.0 / (sigma_v**2 * (1.0 + scaled * scaled)), 0.0)
            upd = information_update(prior, meas.residual, h, weights, linearised_at=x_i)
            if not upd.ok or not np.all(np.isfinite(upd.state.mean)):
                return None, None, geom, t_meas
            post = upd.state
            x_i = post.mean
        return post, meas, geom, t_meas

    def _lose(
        self,
        frame: int,
        time_s: float,
        track: _Track,
        prior: Gaussian,
        reason: str,
        stage_ms: dict[str, float],
    ) -> FrameResult:
        track.bad_frames += 1
        chart, state = _recentred(track.chart, prior)
        self._track = _Track(chart, state, time_s, track.bad_frames, track.colours)
        status = "lost" if track.bad_frames >= self.options.lose_frames else "tracking"
        return self._result(frame, time_s, status, reason, chart, state, None, stage_ms)

    def _result(
        self,
        frame: int,
        time_s: float,
        status: str,
        reason: str,
        chart: ArmChart,
        state: Gaussian,
        meas: Measurements | None,
        stage_ms: dict[str, float],
    ) -> FrameResult:
        arm = self.setup.arm
        pose, _, _ = pose_from_angles(chart, state.mean[:N_ANGLES])
        from armtrack.geometry.arm import joint_positions_with_jacobian

        joints, d_joints = joint_positions_with_jacobian(arm, chart, state.mean[:N_ANGLES])
        hand_cov = d_joints[2] @ state.cov[:N_ANGLES, :N_ANGLES] @ d_joints[2].T
        ang = joint_angles(pose)
        angles = np.array(
            [ang.upper_azimuth, ang.upper_elevation, ang.fore_azimuth, ang.fore_elevation, ang.elbow_flexion]
        )
        nis = float("nan")
        samples = np.empty((0, 2))
        if meas is not None:
            inf = meas.informative
            if inf.any():
                nis = float(np.mean((meas.residual[inf] / self.options.measurement.value_sigma) ** 2))
            samples = meas.uv_px[meas.valid]
        return FrameResult(
            frame=frame,
            time_s=time_s,
            status=status,
            reason=reason,
            elbow_world=joints.elbow,
            wrist_world=joints.wrist,
            hand_world=joints.hand,
            angles=angles,
            velocities=state.mean[N_ANGLES:BIAS].copy(),
            hand_std_world=np.sqrt(np.maximum(np.diag(hand_cov), 0.0)),
            nis=nis,
            outline_uv_px=outline_polylines(self.camera, arm, joints) if self.options.want_outline else [],
            samples_uv_px=samples,
            stage_ms=stage_ms,
        )


def _roi(
    geom: ContourGeometry, camera: Camera, coarsest: int, opts: TrackerOptions
) -> tuple[int, int, int, int] | None:
    """Pixel rectangle (x0, y0, x1, y1) holding every sample of every level, sides multiples of
    the coarsest factor; None when the predicted arm is not in the image."""
    from armtrack.vision.sampling import effective_sigma

    pts = geom.uv_px[geom.valid]
    if len(pts) == 0:
        return None
    sigma = effective_sigma(coarsest)
    margin = max(abs(o) for o in opts.measurement.offsets) * sigma + 3.0 * sigma + 4.0
    x0 = int(max(0, math.floor(pts[:, 0].min() - margin)))
    y0 = int(max(0, math.floor(pts[:, 1].min() - margin)))
    x1 = int(min(camera.width, math.ceil(pts[:, 0].max() + margin)))
    y1 = int(min(camera.height, math.ceil(pts[:, 1].max() + margin)))
    if x1 - x0 < 2 * coarsest or y1 - y0 < 2 * coarsest:
        return None
    x1 = x0 + (x1 - x0) // coarsest * coarsest
    y1 = y0 + (y1 - y0) // coarsest * coarsest
    return x0, y0, x1, y1


def _support(meas: Measurements) -> tuple[float, int]:
    """Share of the judged contour points whose samples agree with the model, and how many were
    judged. A point inside a larger foreground region (the torso behind the arm) is not judged."""
    n = int(meas.contour_index.max()) + 1 if len(meas.contour_index) else 0
    if n == 0:
        return 0.0, 0
    valid_count = np.bincount(meas.contour_index, weights=meas.valid.astype(float), minlength=n)
    abs_res = np.bincount(meas.contour_index, weights=np.abs(meas.residual) * meas.valid, minlength=n)
    flat_fg = np.bincount(
        meas.contour_index, weights=((meas.measured > 0.85) & meas.valid).astype(float), minlength=n
    )
    has = valid_count > 0
    mean_res = np.where(has, abs_res / np.maximum(valid_count, 1.0), np.inf)
    occluded = has & (flat_fg == valid_count)
    judged = has & ~occluded
    agree = judged & (mean_res < 0.25)
    count = int(judged.sum())
    return (float(agree.sum()) / count if count else 0.0), count


def _apply_joint_limits(chart: ArmChart, state: Gaussian, max_flexion: float) -> Gaussian:
    """Keep the elbow within its range by pulling the forearm toward the limit if it passed it."""
    pose, _, _ = pose_from_angles(chart, state.mean[:N_ANGLES])
    cos_flex = float(pose.upper_dir @ pose.fore_dir)
    if cos_flex >= math.cos(max_flexion):
        return state
    # rotate the forearm direction in the plane of both segments to the limit
    up = pose.upper_dir
    perp = pose.fore_dir - cos_flex * up
    perp /= np.linalg.norm(perp)
    fore = math.cos(max_flexion) * up + math.sin(max_flexion) * perp
    from armtrack.geometry.arm import chart_from_direction

    mean = state.mean.copy()
    mean[2:4] = chart_from_direction(chart.fore, fore)
    return replace(state, mean=mean)


def _recentred(chart: ArmChart, state: Gaussian) -> tuple[ArmChart, Gaussian]:
    """Move the charts to the estimate so that its angles are zero; velocities are carried along."""
    pose, _, _ = pose_from_angles(chart, state.mean[:N_ANGLES])
    new_chart = ArmChart(recentre(chart.upper, pose.upper_dir), recentre(chart.fore, pose.fore_dir))
    mean = state.mean.copy()
    mean[:N_ANGLES] = 0.0
    return new_chart, Gaussian(mean, symmetrise(state.cov))


__all__ = ["ArmPose", "Tracker", "TrackerOptions"]
