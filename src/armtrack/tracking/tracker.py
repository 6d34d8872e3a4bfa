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
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

from armtrack.estimation.constraints import BodyLimits, constraint_rows
from armtrack.estimation.dynamics import (
    BIAS_FORE,
    BIAS_UPPER,
    BIASES,
    N_ANGLES,
    N_STATE,
    VELOCITIES,
    Dynamics,
)
from armtrack.estimation.filter import Gaussian, Update, information_update, predict, symmetrise
from armtrack.estimation.measurements import (
    ContourGeometry,
    MeasurementOptions,
    Measurements,
    blob_end,
    contour_geometry,
    limb_polygons,
    measure,
    outline_polylines,
    search_tip,
    search_tip_around,
    tip_beyond_view,
)
from armtrack.geometry.arm import (
    ArmChart,
    ArmPose,
    ArmShape,
    JointPositions,
    angles_from_pose,
    chart_from_direction,
    joint_angles,
    joint_positions,
    joint_positions_with_jacobian,
    pose_from_angles,
    pose_from_positions,
    recentre,
    tangent_basis,
)
from armtrack.geometry.camera import Camera
from armtrack.geometry.outline import cone_outline
from armtrack.geometry.setup import Setup
from armtrack.tracking.acquire import AcquireOptions, mirror_poses, propose_poses, tip_poses
from armtrack.tracking.result import FrameResult
from armtrack.tracking.uncertainty import UncertaintyOptions, branch_depths, report, search_doubt
from armtrack.vision.background import (
    BackgroundLearner,
    BackgroundModel,
    BackgroundOptions,
    Foreground,
    build_model,
    classify,
    estimate_gains,
)
from armtrack.vision.colour import (
    BINS,
    ColourOptions,
    LimbColours,
    learn_limb_colours,
    limb_mask,
    limb_masks,
    skin_colours,
)
from armtrack.vision.sampling import (
    BlurLevel,
    PyramidLevel,
    blur_level,
    mark_on_level,
    sample,
    scaled_pyramid,
)

FloatArray = NDArray[np.float64]


#: Pixels per metre at the shoulder for which the pixel sizes of :class:`TrackerOptions` were
#: chosen: the default synthetic camera's (640 px across 65 degrees, 1.3 m from the shoulder).
REFERENCE_PX_PER_M = 386.4


def image_scale(camera: Camera, shoulder_world: FloatArray) -> float:
    """How large the arm images against the default camera's: the camera's pixels per metre at
    the shoulder's depth over :data:`REFERENCE_PX_PER_M`, to two decimals (1.0 for that camera;
    0.65 at 2 m from the shoulder, 2.0 for a 1280-px image of the same field of view)."""
    depth = float(camera.world_to_camera(np.asarray(shoulder_world, float)[None, :])[0, 2])
    return round(camera.fx / max(depth, 0.1) / REFERENCE_PX_PER_M, 2)


#: The tracker says that the picture changed while the background was learned where this share
#: of it did, or more (a hand waving in view, 40 by 40 pixels of a 640x480 image).
_MOVED_NOTE_SHARE = 0.005


def moved_note(moved: NDArray[np.bool_]) -> str:
    """What to tell the user of the parts of the picture that changed while the background was
    learned (:attr:`BackgroundModel.moved`): there the model takes a wide spread for the empty
    scene's, and an arm that passes there may be taken for background."""
    rows, cols = np.nonzero(moved)
    return (
        f"while the empty scene was learned {moved.mean():.1%} of the picture changed, pixels "
        f"{cols.min()}-{cols.max()} across and {rows.min()}-{rows.max()} down (someone in view, something "
        f"moving, or the camera's exposure settling?): the arm may pass for background there; learn "
        f"it with the scene empty and still (step out of view, or --background FILE)"
    )


@dataclass(frozen=True)
class TrackerOptions:
    """Everything the tracker can be told.

    Attributes
    ----------
    levels : tuple of int
        Blur-pyramid factors, coarse to fine; ``(1,)`` is the paper's single level. They hold
        for an arm imaged at :data:`REFERENCE_PX_PER_M`; with ``scale_to_image`` the levels'
        blurs follow the setup's image scale (:func:`image_scale`).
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
    #: Where the body leaves room for the arm (None: no constraints, as in the paper).
    body: BodyLimits | None = field(default_factory=BodyLimits)
    #: Colour models per limb (None: the paper's plain foreground mask).
    colour: ColourOptions | None = field(default_factory=ColourOptions)
    measurement: MeasurementOptions = field(default_factory=MeasurementOptions)
    dynamics: Dynamics = field(default_factory=Dynamics)
    levels: tuple[int, ...] = (4, 2, 1)
    #: The pyramid's blurs follow the arm's size in the image (the setup's pixels per metre at
    #: the shoulder against :data:`REFERENCE_PX_PER_M`), so that a camera farther away or a
    #: larger image sees the arm as the default camera does; none is finer than the paper's
    #: 1.66 px (False: ``levels`` as given, whatever the image). The other sizes in pixels
    #: (``body_margin_px``, ``search_sigma_px``, ``converged_px``) stay as given: scaled too, they
    #: gained at 2 m and lost in 1280x720 images (docs/investigations.md, "The arm's size in the image").
    scale_to_image: bool = True
    robust_scale: float = 2.5
    #: Global search for the arm when there is no start pose, when the track is lost, and while
    #: the outline agrees poorly (``redetect_support``) (None: never, as in the paper).
    acquire: AcquireOptions | None = field(default_factory=AcquireOptions)
    #: Search on every n-th frame while lost (a search costs tens of milliseconds).
    search_every: int = 3
    #: A found pose is taken when at least this share of its contour agrees with the image.
    reacquire_support: float = 0.65
    #: ... and when at least this many of its contour points agree.
    reacquire_points: int = 10
    #: Found poses that explain within this many contour points of the best are ties, which the
    #: hand's place in front of the body breaks.
    tie_points: float = 0.5
    #: A search while tracking (:attr:`redetect_support`) breaks its ties by the estimate's
    #: branches rather than by the hand in front: the tie whose limbs lie on the sides of their
    #: branch points that the predicted pose's do (:func:`branch_depths`), the hand in front
    #: among equals; the track the search replaces has followed the arm through its branch
    #: points, which the frame alone cannot tell. Thirty-first session: +0.6 ± 0.3 points of the
    #: development set's windows at natural speed (+1.9 ± 1.1 whole), +0.1 ± 0.1 at 1/3 speed
    #: (−0.8 ± 0.8 whole, one sequence); False is the hand in front, as before.
    redetect_keeps_branch: bool = True
    #: How many of the best proposals of a search are refined (each with its mirror images).
    refine_proposals: int = 8
    #: Prior standard deviation of the angles around a found pose, rad.
    search_angle_std: float = 0.1
    #: Re-estimate the global gain every this many frames.
    gain_every: int = 1
    #: The iterations stop when an update moves no contour point by more than this, pixels.
    converged_px: float = 1.0
    #: The fine level alone is trusted when at least this share of the judged contour agrees.
    accept_support: float = 0.7
    initial_angle_std: float = 0.02
    initial_velocity_std: float = 0.3
    lose_support: float = 0.35
    lose_frames: int = 6
    max_elbow_flexion: float = math.radians(160.0)
    initial_bias_std_px: float = 1.0
    #: How far (standard deviation, pixels at the default camera's image scale, scaled with
    #: ``scale_to_image`` as the blurs are) a limb's width at each place along it departs from
    #: its cone's, independently between places: muscles, clothes, the hand. The departure is
    #: marginalised out of the edges' samples, so that a real limb's profile is not read as depth
    #: (a limb nearer the camera images wider). None: exact cones, as in the paper.
    station_width_std_px: float | None = 1.0
    #: How many independent measurements the samples across one contour point are worth.
    correlation_factor: float = 2.0
    #: Relative weight of the hand-tip samples (the model has no hand shape).
    hand_tip_weight: float = 0.3
    #: Search the forearm's blob for the hand tip, which the samples see only near the
    #: predicted tip.
    tip_search: bool = True
    #: Where the predicted forearm and hand image shorter than this share of their length square
    #: to the line of sight (seen nearly end-on, their image axis unknown), the tip is sought
    #: first around the elbow in every direction; where that finds no end farther than the
    #: predicted hand could reach bent at the wrist, along the predicted axis as elsewhere
    #: (None: along the predicted axis only).
    end_on_ratio: float | None = 0.5
    #: Where no tip is found and the forearm's blob runs on from the predicted tip into the rest
    #: of the body of the forearm's colours (the hand over the other hand), the tip reaches at
    #: least that far (as it does where the blob runs out of the image).
    tip_into_body: bool = False
    #: Where the forearm is sleeved (its colours are not the hand's: fewer than this share of its
    #: pixels at the start have the hand's colours), the hand tip is sought in a mask of the
    #: hand's own colours, which tells a bare hand from a sleeve and a shirt of one colour
    #: (None: always in the forearm's mask).
    hand_colours_below: float | None = 0.5
    #: Standard deviation of a searched tip, pixels.
    search_sigma_px: float = 4.0
    #: Chi-square gate (2 degrees of freedom) of a searched tip against the prediction.
    tip_gate: float = 9.21
    #: Where the hand tip found in the image lies beyond the gate, also try the forearms that
    #: reach it (toward and away from the camera) and keep whichever explains the most.
    reanchor: bool = True
    #: Learn where the rest of the body is (the foreground, less the arm, when the arm's pose is
    #: known: at the start pose or when found) and take no evidence from samples on it that a
    #: limb's colour model accepts too: a sleeve over a shirt of the same colour, a hand before
    #: the face. Without it, the body's own outline (the torso's side) passes for a limb's edge.
    #: It is learned with the colour models, so it needs ``colour``; it is learned once, at the
    #: first pose the tracker starts from (the setup's start pose, the first pose found, or one
    #: given to :meth:`Tracker.start_at`).
    body_mask: bool = True
    #: Width of the band around the arm left out of the body, pixels.
    body_margin_px: int = 7
    #: Fill ``FrameResult.outline_uv_px`` (for displays; costs about a millisecond a frame).
    want_outline: bool = False
    default_fps: float = 30.0
    #: Search the whole frame again, while still tracking, when less than this share of the
    #: contour (or of either limb's) has agreed with the image for ``redetect_after`` frames
    #: running; a found pose replaces the estimate if it explains more contour points (None:
    #: search only once the track is lost, after ``lose_frames``).
    redetect_support: float | None = 0.5
    redetect_after: int = 2
    #: At most one such search every this many frames.
    redetect_every: int = 3
    #: Every this many frames while tracking, the estimate's mirror images (each limb tilted the
    #: other way in depth, the joints' images kept) whose hand lies at least ``mirror_min_m``
    #: away are refined against the image, as is the estimate itself from the same loose prior;
    #: one that then explains more than ``mirror_margin`` contour points more, with no smaller a
    #: share of its judged points agreeing, replaces the estimate (None: never).
    mirror_every: int | None = None
    mirror_min_m: float = 0.1
    mirror_margin: float = 4.0
    #: A mirror image taken moves as the estimate did, mirrored (False: from rest).
    mirror_velocity: bool = True
    #: Where a frame's update has taken a limb across to its other branch in depth (its far end
    #: at least this far, metres, from the branch point, where the limb lies square to its camera
    #: ray, both where the prediction put it and where the update did: :func:`branch_depths`),
    #: the estimate's mirror images on the predicted branch are refined beside it as in the mirror
    #: check, and one that explains more than ``jump_margin`` contour points more replaces it
    #: (None: never). "The update" includes a re-anchor to a found hand tip on that frame; only
    #: the limbs that jumped are held to their predicted branch, the other may take either.
    jump_check_m: float | None = 0.01
    jump_margin: float = 0.0
    #: Where the shadow test takes more than this share of the arm for shadow at the first pose
    #: the tracker starts from (of the pixels within its outline that depart from the empty
    #: scene: grey or dark clothes or skin before a grey or pale wall are darker than the wall
    #: at about its chromaticity, as a shadow is), the test is turned off for the rest of the
    #: run, so that the arm's own pixels count (None: never, the default; ``--shadows auto`` sets
    #: 0.2). Measured, it did not pay (docs/figures.md, "Other looks"): with the test off, the cast
    #: shadows are foreground too (4 to 9 % of the other pixels on a reach), and may hide the edges.
    shadow_arm_share: float | None = None
    #: How the hand tip's reported standard deviations are made from the filter's.
    uncertainty: UncertaintyOptions = field(default_factory=UncertaintyOptions)


@dataclass
class _Track:
    chart: ArmChart
    state: Gaussian
    time_s: float
    bad_frames: int = 0
    colours: tuple[LimbColours, LimbColours] | None = None
    #: Each limb's doubt, the chance that it lies the other way in depth (module
    #: :mod:`armtrack.tracking.uncertainty`).
    doubt: tuple[float, float] = (0.0, 0.0)


#: A pose found by a search and refined: (contour points it explains, its joints, the track
#: it starts, its last measurements).
_Found = tuple[float, JointPositions, _Track, Measurements]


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
        self._searches = 0
        self._since_redetect = 0
        self._since_mirror = 0
        self._low_frames = 0
        #: The last frame's gains of B, G, R (``Foreground.gains``), reused for ``gain_every`` frames.
        self._gain: NDArray[np.float64] | None = None
        self._frames_since_gain = 0
        #: The hand tip last found in the image but gated out as too far from the prediction.
        self._gated_tip: FloatArray | None = None
        #: The rest of the body (foreground less the arm) where the arm's pose was last known,
        #: and, per pyramid level, the part of it each limb's colour model accepts.
        self._body_pixels: NDArray[np.uint8] | None = None
        self._body: list[_BodyLevel] | None = None
        #: The hand's own colours where the forearm is sleeved (``hand_colours_below``), and,
        #: per pyramid level, the rest of the body that has them.
        self._hand: LimbColours | None = None
        self._hand_body: list[_BodyLevel] | None = None
        #: A pose to start from at the next frame (:meth:`start_at`).
        self._pending_start: ArmPose | None = None
        #: The share of the arm the shadow test took for shadow at the first pose tracked from
        #: (None: not measured); above ``shadow_arm_share``, the test is off from then on.
        self.shadow_share: float | None = None
        #: What the tracker chose by itself about the video, in order (the background's chroma
        #: taken for a compressed stream's, the shadow test turned off by a start or by a search
        #: that found the arm); each is also said once, in the next frame's reason.
        self.notes: list[str] = []
        self._notes_said = 0
        #: The arm's size in the image against the default camera's, and the blur pyramid made
        #: for it, coarse to fine.
        self.image_scale = image_scale(self.camera, self.setup.arm.shoulder_world)
        scale = self.image_scale if self.options.scale_to_image else 1.0
        self.pyramid = scaled_pyramid(self.options.levels, scale)
        width_std = self.options.station_width_std_px
        self._width_var = 0.0 if width_std is None else (width_std * scale) ** 2
        compile_kernels(self.setup, self.options)

    # ------------------------------------------------------------------ background
    def learn_background(self, frame_bgr: NDArray[np.uint8]) -> None:
        self._learner.add(frame_bgr)

    def finish_background(self) -> None:
        self.background = self._learner.model(self.options.background)
        bg = self.background.options
        if self.background.chroma_compressed and bg.compressed == "auto":  # told, not asked for
            self.notes.append(
                f"the video looks compressed (the empty scene's colours do not flicker): the colour "
                f"test allows {bg.compressed_min_sigma_chroma:g} grey levels of noise (--compressed)"
            )
        moved = self.background.moved
        if moved is not None and moved.mean() >= _MOVED_NOTE_SHARE:
            self.notes.append(moved_note(moved))

    @property
    def camera(self) -> Camera:
        return self.setup.camera

    # ------------------------------------------------------------------ told from outside
    def request_search(self) -> None:
        """Drop the estimate and search the whole frame for the arm from the next frame on, as
        after a loss; the colour models and the body's place stay as learned.

        For whoever sees the track on a wrong pose (a key in the live window, a button in the
        browser page): most wrong frames look right to the filter's own tests, since a limb
        tilted the wrong way in depth has the same outline. Where the tracker is searching
        already (no pose yet, or lost), the next frame's search comes at once rather than at its
        turn (every ``search_every`` frames). A pending :meth:`start_at` is cancelled. Without a
        global search (``options.acquire`` None) there is nothing to search with, and nothing
        changes. Call it between frames, from the thread that calls :meth:`process`.
        """
        if self.options.acquire is None:
            return
        if self._track is not None:
            self._track.bad_frames = max(self._track.bad_frames, self.options.lose_frames)
        self._searches = 0
        self._pending_start = None

    def start_at(self, elbow_world: FloatArray, hand_world: FloatArray) -> None:
        """Track from this pose (elbow and hand tip in the world frame, metres) from the next
        frame on, as from the setup's start pose (its uncertainty, no edge bias); for a program
        that knows the pose from elsewhere. The colour models and the body's place stay as
        learned; where no colour models are learned yet, they (and the body's place) are learned
        at this pose. Call it between frames, from the thread that calls :meth:`process`.

        Raises
        ------
        ValueError
            If the positions are not finite (3,) vectors, or the elbow is at the shoulder or
            the hand at the model's elbow.
        """
        elbow, hand = (np.asarray(p, dtype=float).reshape(-1) for p in (elbow_world, hand_world))
        if any(p.shape != (3,) or not np.isfinite(p).all() for p in (elbow, hand)):
            raise ValueError("start_at needs the elbow's and the hand's positions as finite (3,) vectors")
        self._pending_start = pose_from_positions(self.setup.arm, elbow, hand)

    # ------------------------------------------------------------------ per frame
    def process(self, frame_bgr: NDArray[np.uint8], time_s: float, frame: int) -> FrameResult:
        """Track one frame and say what is known of the arm."""
        result = self._process(frame_bgr, time_s, frame)
        if len(self.notes) == self._notes_said:
            return result
        new = "; ".join(self.notes[self._notes_said :])
        self._notes_said = len(self.notes)
        return replace(result, reason=f"{result.reason}; {new}" if result.reason else new)

    def _process(self, frame_bgr: NDArray[np.uint8], time_s: float, frame: int) -> FrameResult:
        if self.background is None:
            if frame < self.setup.background_frames:
                self.learn_background(frame_bgr)
                return FrameResult(frame, time_s, "init", "learning the background")
            if self._learner.count == 0:
                return FrameResult(frame, time_s, "init", "no background frames")
            self.finish_background()
        if self._pending_start is not None:
            self._track = self._start_track(frame_bgr, time_s, self._pending_start)
            self._pending_start = None
            return self._step(frame_bgr, time_s, frame, first=True)
        start = self.setup.start
        if self._track is None:
            if start is not None and frame < start.frame:
                return FrameResult(frame, time_s, "init", "waiting for the person")
            if start is not None and start.has_pose:
                self._track = self._initial_track(frame_bgr, time_s)
                return self._step(frame_bgr, time_s, frame, first=True)
            return self._search(frame_bgr, time_s, frame, status="init")
        if self._track.bad_frames >= self.options.lose_frames:
            return self._search(frame_bgr, time_s, frame, status="lost")
        return self._step(frame_bgr, time_s, frame, first=False)

    # ------------------------------------------------------------------ global search
    def _search(self, frame_bgr: NDArray[np.uint8], time_s: float, frame: int, *, status: str) -> FrameResult:
        """Look for the arm anywhere in the frame; start tracking again where it is found."""
        opts = self.options
        assert self.background is not None
        old = self._track
        self._searches += 1
        reason = "searching for the arm" if status == "lost" else "looking for the arm"
        if opts.acquire is None or (self._searches - 1) % opts.search_every != 0:
            return FrameResult(frame, time_s, status, reason)
        t0 = time.perf_counter()
        colours = old.colours if old is not None else None
        bias = old.state.mean[BIASES] if old is not None else np.zeros(2)
        found = self._find(frame_bgr, time_s, colours, bias)
        if found is None:
            return FrameResult(frame, time_s, status, "no foreground in view")
        ms = {"search": (time.perf_counter() - t0) * 1e3}
        best = _best_found(found, opts.reacquire_points, opts.tie_points, self.camera)
        if best is None:
            return FrameResult(frame, time_s, status, reason, stage_ms=ms)
        _, _, track, meas = best
        support, _ = _support(meas)
        if track.colours is None and opts.colour is not None:
            pose, _, _ = pose_from_angles(track.chart, track.state.mean[:N_ANGLES])
            track.colours = self._learn_colours(frame_bgr, pose)
        self._track = track
        self._restart_counters()
        return self._result(
            frame,
            time_s,
            "tracking",
            f"found the arm ({support:.0%} agrees)",
            track.chart,
            track.state,
            meas,
            ms,
        )

    def _find(
        self,
        frame_bgr: NDArray[np.uint8],
        time_s: float,
        colours: tuple[LimbColours, LimbColours] | None,
        bias: FloatArray,
    ) -> list[_Found] | None:
        """Poses found anywhere in the frame and refined: (contour points explained, hand's x,
        track, measurements) each; None where the frame has no foreground."""
        opts = self.options
        assert self.background is not None
        full = (0, 0, self.camera.width, self.camera.height)
        fg = classify(self.background, frame_bgr, roi=full)
        if int(fg.mask.sum()) < 50:
            return None
        if colours is not None:
            with_hand = list(colours) if self._hand is None else [*colours, self._hand]
            masks = limb_masks(fg.ycc, fg.mask, with_hand)
        elif opts.colour is not None:
            # nothing learned yet: look for a bare forearm and hand by the colour of skin (by
            # chrominance unless chromaticity is asked for: nothing is known of the scene yet)
            masks = [fg.mask, limb_mask(fg.ycc, fg.mask, skin_colours(opts.colour.chromaticity is True))]
        else:
            masks = [fg.mask, fg.mask]
        found_masks = tuple(masks)
        levels = _Levels(lambda roi: found_masks, self.pyramid, full, full)
        coarse_u, coarse_f = levels.get(0)
        proposals = propose_poses(
            self.camera,
            self.setup.arm,
            coarse_u,
            coarse_f,
            limits=opts.body,
            options=opts.acquire,
            max_flexion=opts.max_elbow_flexion,
            fore_both_sides=masks[1] is not masks[0],
        )
        candidates = [
            m
            for _score, pose in proposals[: opts.refine_proposals]
            for m in mirror_poses(self.camera, self.setup.arm, pose)
        ]
        found: list[_Found] = []
        for pose in candidates:
            refined = self._refine(pose, time_s, bias, colours, levels)
            if refined is None:
                continue
            cand_chart, post, meas, support, judged = refined
            if judged < 6 or support < opts.reacquire_support:
                continue
            joints = joint_positions(self.setup.arm, pose_from_angles(cand_chart, post.mean[:N_ANGLES])[0])
            chart, state = _recentred(cand_chart, post)
            # the pose that explains the most of its contour: a limb hidden in a flat region
            # (inside the torso) explains nothing, however well the rest agrees
            agree = support * judged
            found.append((agree, joints, _Track(chart, state, time_s, 0, colours), meas))
        return found

    def _fresh_track(
        self,
        pose: ArmPose,
        time_s: float,
        bias: FloatArray,
        colours: tuple[LimbColours, LimbColours] | None,
        *,
        angle_std: float,
        velocity: FloatArray | None = None,
    ) -> _Track:
        opts = self.options
        cov = np.diag(
            [angle_std**2] * N_ANGLES
            + [opts.initial_velocity_std**2] * N_ANGLES
            + [opts.initial_bias_std_px**2] * 2
        )
        mean = np.zeros(N_STATE)
        mean[BIASES] = bias
        if velocity is not None:
            mean[VELOCITIES] = velocity
        return _Track(ArmChart.at(pose), Gaussian(mean, cov), time_s, 0, colours)

    def _initial_track(self, frame_bgr: NDArray[np.uint8], time_s: float) -> _Track:
        start = self.setup.start
        assert start is not None and start.elbow is not None and start.hand is not None
        pose = pose_from_positions(self.setup.arm, np.array(start.elbow), np.array(start.hand))
        return self._start_track(frame_bgr, time_s, pose)

    def _start_track(self, frame_bgr: NDArray[np.uint8], time_s: float, pose: ArmPose) -> _Track:
        """A track starting at ``pose`` with the start pose's uncertainty (the setup's start pose,
        :meth:`start_at`), with the colour models already learned, or learned at ``pose``."""
        colours = self._track.colours if self._track is not None else None
        if colours is None:
            colours = self._learn_colours(frame_bgr, pose)
        self._restart_counters()
        return self._fresh_track(pose, time_s, np.zeros(2), colours, angle_std=self.options.initial_angle_std)

    def _restart_counters(self) -> None:
        """A new track begins: the search's turn and the redetection's counts start again."""
        self._searches = 0
        self._low_frames = 0
        self._since_redetect = 0
        self._since_mirror = 0

    def _learn_colours(
        self, frame_bgr: NDArray[np.uint8], pose: ArmPose
    ) -> tuple[LimbColours, LimbColours] | None:
        """Colour models of both limbs from a frame where the arm is at ``pose`` (first, with
        ``shadow_arm_share``, the check of what the shadow test takes of the arm there)."""
        if self.background is None:
            return None
        joints = joint_positions(self.setup.arm, pose)
        polygons = [
            p if p is not None and np.isfinite(p).all() else None
            for p in limb_polygons(self.camera, self.setup.arm, joints)
        ]
        size = (self.camera.height, self.camera.width)
        filled = [np.zeros(size, np.uint8) if p is None else _filled(p, size) for p in polygons]
        # each limb's pixels clear of its outline
        masks = [_shrunk(m) for m in filled]
        self._check_shadow_test(frame_bgr, masks)
        if self.options.colour is None:
            return None
        fg_full = classify(self.background, frame_bgr)
        fg = fg_full.mask
        arm = filled[0] | filled[1]
        colour = self.options.colour
        upper, fore = learn_limb_colours(fg_full.ycc, fg, masks, colour)
        if colour.chromaticity is None and upper.chromaticity:
            self.notes.append(
                "the colour masks are over chromaticity: they tell the arm from the rest of the body "
                "better than over chrominance here"
            )
        # the hand's colours are looked up with the limbs', in their space
        self._learn_hand(fg_full, joints, replace(colour, chromaticity=upper.chromaticity))
        # without both limbs' outlines, the rest of the foreground is not known to be body
        if self.options.body_mask and all(p is not None for p in polygons):
            k = 2 * max(self.options.body_margin_px, 0) + 1
            near_arm = cv2.dilate(arm, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
            body = fg & (1 - np.asarray(near_arm, dtype=np.uint8))
            # specks of noise are no body
            body = np.asarray(cv2.morphologyEx(body, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)), np.uint8)
            # the body stays where it is (the shoulder is fixed), and so do its colours
            ambiguous = (limb_mask(fg_full.ycc, body, upper), limb_mask(fg_full.ycc, body, fore))
            self._body_pixels = body
            self._body = [_BodyLevel(ambiguous, level) for level in self.pyramid]
            if self._hand is not None:
                hand_amb = (limb_mask(fg_full.ycc, body, self._hand),)
                self._hand_body = [_BodyLevel(hand_amb, level) for level in self.pyramid]
        return upper, fore

    def _check_shadow_test(self, frame_bgr: NDArray[np.uint8], limbs: list[NDArray[np.uint8]]) -> None:
        """Turn the shadow test off where it takes more than ``shadow_arm_share`` of the arm,
        within the limbs' masks (``limbs``, 0/1 of the frame's size, clear of the edges), for shadow."""
        share_max = self.options.shadow_arm_share
        model = self.background
        if share_max is None or model is None or not model.options.shadow_suppression:
            return
        self.shadow_share = _shadow_share(model, frame_bgr, limbs)
        if self.shadow_share is not None and self.shadow_share > share_max:
            self.background = replace(model, options=replace(model.options, shadow_suppression=False))
            self.notes.append(
                f"the shadow test is off: it took {self.shadow_share:.0%} of the arm for shadow"
            )

    def _learn_hand(self, fg: Foreground, joints: JointPositions, colour: ColourOptions) -> None:
        """The hand's own colours, where the forearm at ``joints`` is sleeved: kept only where
        fewer than ``hand_colours_below`` of the forearm's pixels (short of the wrist) have them.
        ``colour``: the colour options with the limbs' colour space, as the hand's table is looked
        up with theirs."""
        self._hand = None
        self._hand_body = None
        below = self.options.hand_colours_below
        if below is None:
            return
        shape = self.setup.arm
        r_w = shape.forearm_diameter[1] / 2.0
        parts = []
        for start, end, r0 in (
            (joints.elbow, joints.wrist, shape.forearm_diameter[0] / 2.0),
            (joints.wrist, joints.hand, r_w),
        ):
            outline = cone_outline(self.camera, start, end, r0, r_w, edge_points=12, cap_points=12)
            poly = outline.polygon() if outline.ok else None
            if poly is None or not np.isfinite(poly).all():
                return
            parts.append(_shrunk(_filled(poly, fg.mask.shape)) & fg.mask)
        fore_only, hand = parts
        fore_only = fore_only & (1 - hand)
        if int(fore_only.sum()) < 20 or int(hand.sum()) < 20:
            return
        # the hand against the rest of the foreground, the sleeve included
        (colours,) = learn_limb_colours(fg.ycc, fg.mask, [hand], colour)
        kept = limb_mask(fg.ycc, fore_only, colours)
        if colours.removes_anything and float(kept.sum()) < below * float(fore_only.sum()):
            self._hand = colours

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
        end_on = _end_on(geom, self.camera, self.setup.arm, opts)
        wide = _roi(geom, self.camera, self.pyramid, opts, end_on)
        if wide is None:
            return self._lose(frame, time_s, track, prior, "the predicted arm left the image", {})
        # the fine level alone needs only a narrow margin; the pyramid, when it is needed, a wide one
        fine = _roi(geom, self.camera, self.pyramid[-1:], opts, end_on) or wide
        # auto exposure drifts slowly: the gain is re-estimated every few frames
        reuse = self._gain is not None and self._frames_since_gain < opts.gain_every
        gain = self._gain if reuse else None
        self._frames_since_gain = self._frames_since_gain + 1 if reuse else 1

        def make_masks(roi: tuple[int, int, int, int]) -> tuple[NDArray[np.uint8], ...]:
            nonlocal gain
            fg = classify(self.background, frame_bgr, roi=roi, gain=gain)  # type: ignore[arg-type]
            # a second rectangle of this frame (the pyramid's wide one) takes the gains just read
            gain = self._gain = fg.gains
            if track.colours is None:
                return fg.mask, fg.mask
            with_hand = track.colours if self._hand is None else (*track.colours, self._hand)
            return tuple(limb_masks(fg.ycc, fg.mask, with_hand))

        levels = _Levels(make_masks, self.pyramid, fine, wide)
        t2 = time.perf_counter()
        self._gated_tip = None
        post, meas, geom_last, t_meas = self._iterate(track.chart, prior, geom, levels, end_on)
        chart = track.chart
        if opts.reanchor and self._gated_tip is not None and post is not None and meas is not None:
            found = self._reanchor(chart, post, meas, self._gated_tip, levels, time_s, track)
            if found is not None:
                chart, post, meas = found
        t3 = time.perf_counter()
        stage_ms = {
            "preprocess": (t2 - t1 + levels.elapsed_s) * 1e3,
            "measure": (t_meas - levels.elapsed_s + (t1 - t0)) * 1e3,
            "filter": (t3 - t2 - t_meas) * 1e3,
        }
        if post is None or meas is None:
            return self._lose(frame, time_s, track, prior, "the update was singular", stage_ms)
        (support, judged), (up_support, up_judged), (fo_support, fo_judged) = _limb_support(
            meas, opts.measurement.points_per_edge
        )
        # a track that keeps failing part of its contour is caught early: a fast move has
        # taken the arm beyond the pyramid's reach, or the estimate sits on something else
        self._since_redetect += 1
        worst = min([support] + [s for s, n in ((up_support, up_judged), (fo_support, fo_judged)) if n >= 3])
        low = opts.redetect_support is not None and worst < opts.redetect_support
        self._low_frames = self._low_frames + 1 if low else 0
        redetected = None
        if (
            low
            and opts.acquire is not None
            and not first
            and self._low_frames >= opts.redetect_after
            and self._since_redetect >= opts.redetect_every
        ):
            self._since_redetect = 0
            t4 = time.perf_counter()
            found = self._find(frame_bgr, time_s, track.colours, post.mean[BIASES])
            stage_ms["search"] = (time.perf_counter() - t4) * 1e3
            # a replacement must explain clearly more than the estimate, mirror-image ties included
            floor = max(support * judged + opts.tie_points, opts.reacquire_points)
            redetected = _best_found(
                [f for f in found or [] if f[0] >= floor],
                floor,
                opts.tie_points,
                self.camera,
                keep=geom.joints if opts.redetect_keeps_branch else None,
            )
        self._since_mirror += 1
        mirrored = None
        jumped = None
        if redetected is None and opts.jump_check_m is not None and not first:
            updated = joint_positions(self.setup.arm, pose_from_angles(chart, post.mean[:N_ANGLES])[0])
            jumped = _jumped_limbs(self.camera, geom.joints, updated, opts.jump_check_m)
        if redetected is None and jumped:
            t5 = time.perf_counter()
            mirrored = self._mirror_check(chart, post, levels, time_s, track, keep_branch=jumped)
            stage_ms["mirror"] = (time.perf_counter() - t5) * 1e3
        elif redetected is None and opts.mirror_every is not None and self._since_mirror >= opts.mirror_every:
            self._since_mirror = 0
            t5 = time.perf_counter()
            mirrored = self._mirror_check(chart, post, levels, time_s, track)
            stage_ms["mirror"] = (time.perf_counter() - t5) * 1e3
        if redetected is not None:
            chart, post, meas = redetected[2].chart, redetected[2].state, redetected[3]
            (support, judged), (up_support, up_judged), (fo_support, fo_judged) = _limb_support(
                meas, opts.measurement.points_per_edge
            )
            self._low_frames = 0
            reason = f"found the arm again ({support:.0%} agrees)"
        elif mirrored is not None:
            chart, post, meas, gain_points = mirrored
            (support, judged), (up_support, up_judged), (fo_support, fo_judged) = _limb_support(
                meas, opts.measurement.points_per_edge
            )
            reason = f"took the mirror image ({gain_points:.0f} more contour points agree)"
        else:
            reason = ""
        if judged < 4:
            problem = "no edge of the arm in view (the region is all foreground or all background)"
        elif support < opts.lose_support:
            problem = f"only {support:.0%} of the contour agrees with the image"
        elif fo_judged >= 3 and fo_support < opts.lose_support:
            problem = f"only {fo_support:.0%} of the forearm agrees with the image"
        elif up_judged >= 3 and up_support < opts.lose_support:
            problem = f"only {up_support:.0%} of the upper arm agrees with the image"
        else:
            problem = ""
        if problem:
            track.bad_frames += 1
            # the problem first (it decides the status), then what replaced the estimate, if anything
            reason = f"{problem}; {reason}" if reason else problem
        else:
            track.bad_frames = 0
        post = _apply_joint_limits(chart, post, opts.max_elbow_flexion)
        chart, post = _recentred(chart, post)
        doubt = redetected[2].doubt if redetected is not None else track.doubt
        self._track = _Track(chart, post, time_s, track.bad_frames, track.colours, doubt)
        status = "lost" if track.bad_frames >= opts.lose_frames else "tracking"
        return self._result(frame, time_s, status, reason, chart, post, meas, stage_ms)

    def _mirror_check(
        self,
        chart: ArmChart,
        post: Gaussian,
        levels: _Levels,
        time_s: float,
        track: _Track,
        keep_branch: dict[int, float] | None = None,
    ) -> tuple[ArmChart, Gaussian, Measurements, float] | None:
        """The estimate's mirror image that explains clearly more of the image than the estimate,
        both refined from the same loose prior (the estimate's own fit is held by the filter's
        tighter prior, so comparing with it would favour it); None where none does.

        ``keep_branch`` (limb index to the sign of its far end's depth, as :func:`branch_depths`
        gives it) keeps only the mirror images on those branches, whatever their hand's distance,
        and takes one that explains more than ``jump_margin`` points more."""
        opts = self.options
        arm = self.setup.arm
        pose, _, _ = pose_from_angles(chart, post.mean[:N_ANGLES])
        hand = joint_positions(arm, pose).hand
        margin = opts.mirror_margin if keep_branch is None else opts.jump_margin

        def wanted(joints: JointPositions) -> bool:
            if keep_branch is None:
                return float(np.linalg.norm(joints.hand - hand)) >= opts.mirror_min_m
            depths = branch_depths(self.camera, joints)
            return all(math.copysign(1.0, depths[limb]) == sign for limb, sign in keep_branch.items())

        others = [
            p
            for p in mirror_poses(self.camera, arm, pose)
            if p.flexion_within(opts.max_elbow_flexion) and wanted(joint_positions(arm, p))
        ]
        if not others:
            return None
        bias = post.mean[BIASES]
        own = self._refine(pose, time_s, bias, track.colours, levels)
        result = None
        if own is not None:
            own_points = own[3] * own[4]
            floor = own_points + margin
            # the pose a moment ahead and its mirror images, for the velocities carried over
            dt = 0.02
            ahead, _, _ = pose_from_angles(chart, post.mean[:N_ANGLES] + dt * post.mean[VELOCITIES])
            ahead_mirrors = mirror_poses(self.camera, arm, ahead) if opts.mirror_velocity else []
            for p in others:
                velocity = _mirrored_velocity(arm, ahead_mirrors, p, dt) if ahead_mirrors else None
                refined = self._refine(p, time_s, bias, track.colours, levels, velocity)
                if refined is None:
                    continue
                c_chart, c_post, c_meas, c_support, c_judged = refined
                # more points, and no smaller a share of them: a limb moved off the flat torso
                # onto the background is judged at more points without explaining them better
                if c_support * c_judged > floor and c_support >= max(own[3], opts.accept_support):
                    floor = c_support * c_judged
                    result = (c_chart, c_post, c_meas, floor - own_points)
        return result

    def _reanchor(
        self,
        chart: ArmChart,
        post: Gaussian,
        meas: Measurements,
        tip_uv_px: FloatArray,
        levels: _Levels,
        time_s: float,
        track: _Track,
    ) -> tuple[ArmChart, Gaussian, Measurements] | None:
        """The forearms that reach a hand tip found beyond the gate, if one explains more of the
        image than the estimate does: the way back from a drift in depth (the tip out of view
        for a while) or from the mirrored forearm."""
        opts = self.options
        pose, _, _ = pose_from_angles(chart, post.mean[:N_ANGLES])
        support, judged = _support(meas)
        best = support * judged
        result = None
        for cand_pose in tip_poses(self.camera, self.setup.arm, pose.upper_dir, tip_uv_px):
            if not cand_pose.flexion_within(opts.max_elbow_flexion):
                continue
            refined = self._refine(cand_pose, time_s, post.mean[BIASES], track.colours, levels)
            if refined is None:
                continue
            c_chart, c_post, c_meas, c_support, c_judged = refined
            agree = c_support * c_judged
            if c_support >= opts.accept_support and agree > best + opts.tie_points:
                best = agree
                result = (c_chart, c_post, c_meas)
        return result

    def _refine(
        self,
        pose: ArmPose,
        time_s: float,
        bias: FloatArray,
        colours: tuple[LimbColours, LimbColours] | None,
        levels: _Levels,
        velocity: FloatArray | None = None,
    ) -> tuple[ArmChart, Gaussian, Measurements, float, int] | None:
        """A candidate pose refined against the image from a loose prior around it (moving at
        ``velocity`` in its own chart, else at rest): its chart, posterior, last measurements and
        their support (share agreeing, points judged); None where the update fails."""
        cand = self._fresh_track(
            pose, time_s, bias, colours, angle_std=self.options.search_angle_std, velocity=velocity
        )
        post, meas, _, _ = self._iterate(cand.chart, cand.state, None, levels)
        if post is None or meas is None:
            return None
        support, judged = _support(meas)
        return cand.chart, post, meas, support, judged

    def _iterate(
        self,
        chart: ArmChart,
        prior: Gaussian,
        geom: ContourGeometry | None,
        levels: _Levels,
        end_on: _EndOn | None = None,
    ) -> tuple[Gaussian | None, Measurements | None, ContourGeometry, float]:
        """Iterated EKF updates; returns the posterior and the last measurements.

        ``geom`` is the prior's contour and ``end_on`` what :func:`_end_on` says of it, where the
        caller has them; where ``geom`` is None, both are made here.

        The paper's single fine level first: where the prediction is close, its samples see the
        edges and two Gauss-Newton steps finish the job. Where too little of the contour agrees
        (a fast move, a poor prediction), the blur pyramid is walked coarse to fine from the prior,
        each level re-linearising at the previous level's estimate, then the fine level again.
        """
        opts = self.options
        fine = len(self.pyramid) - 1
        t_meas = 0.0
        if geom is None:
            geom = contour_geometry(
                self.camera, self.setup.arm, chart, prior.mean[:N_ANGLES], opts.measurement
            )
            end_on = _end_on(geom, self.camera, self.setup.arm, opts)
        upd, meas, geom, dt = self._level_update(
            chart, prior, prior.mean, geom, levels, fine, search=True, end_on=end_on
        )
        t_meas += dt
        if upd is None:
            return None, None, geom, t_meas
        support, judged = _support(meas)
        if support >= opts.accept_support and judged >= 4:
            # a second Gauss-Newton step only where the first moved the contour noticeably
            step = upd.state.mean[:N_ANGLES] - prior.mean[:N_ANGLES]
            moved_px = float(np.abs(np.einsum("nip,p->ni", geom.d_uv_d_angles, step)).max())
            schedule = [fine] if moved_px > opts.converged_px else []
        else:
            schedule = list(range(fine + 1)) + [fine] if fine > 0 else [fine]
            upd = None
            levels.widen()
        x_i = prior.mean if upd is None else upd.state.mean
        for k, level in enumerate(schedule):
            # the first level of the walk searches for the tip again, from the prior's contour
            search = k == 0 and upd is None
            upd, meas, geom, dt = self._level_update(
                chart,
                prior,
                x_i,
                geom if search else None,
                levels,
                level,
                search=search,
                end_on=end_on if search else None,
            )
            t_meas += dt
            if upd is None:
                return None, None, geom, t_meas
            x_i = upd.state.mean
        if upd is None:  # not reached: either the first update or the schedule's last stands
            return None, None, geom, t_meas
        return upd.state, meas, geom, t_meas

    def _level_update(
        self,
        chart: ArmChart,
        prior: Gaussian,
        x_i: FloatArray,
        geom: ContourGeometry | None,
        levels: _Levels,
        level: int,
        *,
        search: bool,
        end_on: _EndOn | None = None,
    ) -> tuple[Update | None, Measurements, ContourGeometry, float]:
        """One update with the samples of one pyramid level, linearised at ``x_i``; with
        ``search``, the hand tip is also sought in the mask (around the elbow where ``end_on``,
        what :func:`_end_on` says of ``geom``, is given)."""
        opts = self.options
        ts = time.perf_counter()
        if geom is None:
            geom = contour_geometry(self.camera, self.setup.arm, chart, x_i[:N_ANGLES], opts.measurement)
        upper_points = np.zeros(len(geom.uv_px), dtype=bool)
        upper_points[: 2 * opts.measurement.points_per_edge] = True
        bias = np.where(upper_points, x_i[BIAS_UPPER], x_i[BIAS_FORE])
        level_u, level_f = levels.get(level)
        other = None if level_f is level_u else (level_f, ~upper_points)
        meas = measure(geom, level_u, opts.measurement, bias_px=bias, other=other)
        amb = self._body[level] if self._body is not None else None
        if amb is not None:
            meas = _leave_out_ambiguous(meas, amb, upper_points)
        # the rest of the body where it has the forearm's colours: no tip can be told there
        body = amb.blurred(1) if amb is not None else None
        dt = time.perf_counter() - ts
        sigma_v = opts.measurement.value_sigma
        # the samples across one contour point share its errors (the blur correlates them, and
        # the limb's true shape departs from a cone along whole stretches): each point counts as
        # about one measurement, the hand tip (whose shape the model ignores) as less; and a limb
        # is no exact cone: the two facing edge points at each place along it share an unknown
        # widening (``station_width_std_px``), marginalised out
        h, weights, residual = _sample_rows(
            meas.jacobian,
            meas.d_expected_d_bias,
            meas.residual,
            meas.informative,
            meas.contour_index,
            upper_points,
            opts.correlation_factor / len(opts.measurement.offsets),
            opts.hand_tip_weight,
            opts.robust_scale * sigma_v,
            sigma_v**2,
            self._width_var,
            N_STATE,
            BIAS_UPPER,
            BIAS_FORE,
        )
        if search and opts.tip_search:
            # where the forearm is predicted end-on, around the elbow; otherwise along the
            # predicted forearm, the rays running as far as the hand can reach in the image, not
            # only as far as the prediction's (perhaps foreshortened) hand does
            around = None
            if end_on is not None:
                around = search_tip_around(
                    level_f,
                    end_on.elbow_uv_px,
                    end_on.toward_shoulder,
                    start_px=end_on.start_px,
                    reach_px=end_on.reach_px,
                    body=body,
                )
                # an end that a hand bent at the predicted wrist reaches is no sign of the forearm
                # lying elsewhere: a forearm pointing at the camera with its hand raised
                if around is not None and float(np.hypot(*(around - end_on.elbow_uv_px))) <= end_on.beyond_px:
                    around = None
            if around is not None and not geom.valid[-1]:
                # the predicted tip is hidden (the forearm points at the camera): nothing to
                # measure the end against, only the forearms that reach it to try (``reanchor``)
                found = None
                self._gated_tip = around
            elif around is not None:
                found = around  # gated below like any tip: beyond it, the forearms are tried
            else:
                # nothing found around the elbow beyond a bent hand's reach: along the axis
                z_wrist = float(self.camera.world_to_camera(geom.joints.wrist[None, :])[0, 2])
                full = self.camera.fx * self.setup.arm.hand_length / z_wrist if z_wrist > 0.05 else None
                level_h = levels.hand(level)
                if level_h is not None and self._hand_body is not None:
                    h_body = self._hand_body[level].blurred(0)
                    found = search_tip(geom, level_h, full_length_px=full, body=h_body)
                else:
                    found = search_tip(geom, level_f, full_length_px=full, body=body)
            tip_var = opts.search_sigma_px**2
            if found is not None and np.isfinite(found).all():
                # gate: a found tip the prediction cannot explain is something else's end
                j_tip = geom.d_uv_d_angles[-1]
                s_cov = j_tip @ prior.cov[:N_ANGLES, :N_ANGLES] @ j_tip.T + np.eye(2) * tip_var
                innov = found - geom.uv_px[-1]
                if float(innov @ np.linalg.solve(s_cov, innov)) > opts.tip_gate:
                    self._gated_tip = found
                    found = None
                else:
                    self._gated_tip = None  # a later pass found the tip the prediction explains
            if found is None:
                beyond = tip_beyond_view(
                    geom,
                    level_f,
                    self.camera.width,
                    self.camera.height,
                    body=body if opts.tip_into_body else None,
                )
                if beyond is not None:
                    # the hand runs out of the image: its tip lies at least as far as the border
                    h_b = np.zeros((1, N_STATE))
                    h_b[0, :N_ANGLES] = geom.normal_px[-1] @ geom.d_uv_d_angles[-1]
                    h = np.vstack([h, h_b])
                    residual = np.concatenate([residual, [beyond]])
                    weights = np.concatenate([weights, [1.0 / tip_var]])
            if found is not None:
                h_s = np.zeros((2, N_STATE))
                h_s[:, :N_ANGLES] = geom.d_uv_d_angles[-1]
                h = np.vstack([h, h_s])
                residual = np.concatenate([residual, found - geom.uv_px[-1]])
                weights = np.concatenate([weights, np.full(2, 1.0 / tip_var)])
        if opts.body is not None:
            c_res, c_jac, c_sigma = constraint_rows(self.setup.arm, chart, x_i[:N_ANGLES], opts.body)
            if len(c_res):
                h_c = np.zeros((len(c_res), N_STATE))
                h_c[:, :N_ANGLES] = c_jac
                h = np.vstack([h, h_c])
                residual = np.concatenate([residual, c_res])
                weights = np.concatenate([weights, 1.0 / c_sigma**2])
        upd = information_update(prior, residual, h, weights, linearised_at=x_i)
        if not upd.ok or not np.all(np.isfinite(upd.state.mean)):
            return None, meas, geom, dt
        return upd, meas, geom, dt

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
        self._track = _Track(chart, state, time_s, track.bad_frames, track.colours, track.doubt)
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
        if status == "lost":
            # what the filter holds now is not to be trusted: leave the positions unknown
            return FrameResult(frame, time_s, status, reason, stage_ms=stage_ms)
        arm = self.setup.arm
        joints, d_joints = joint_positions_with_jacobian(arm, chart, state.mean[:N_ANGLES])
        pose = ArmPose(
            (joints.elbow - joints.shoulder) / arm.upper_arm_length,
            (joints.hand - joints.elbow) / arm.hand_reach,
        )
        # the limbs' doubts move on with the track's state; the report weighs the mirror images
        track = self._track
        assert track is not None
        hand_cov, track.doubt = report(
            self.camera,
            arm,
            joints,
            d_joints,
            state.cov[:N_ANGLES, :N_ANGLES],
            track.doubt,
            self.options.uncertainty,
        )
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
            velocities=state.mean[VELOCITIES].copy(),
            hand_std_world=np.sqrt(np.maximum(np.diag(hand_cov), 0.0)),
            nis=nis,
            outline_uv_px=outline_polylines(self.camera, arm, joints) if self.options.want_outline else [],
            samples_uv_px=samples,
            stage_ms=stage_ms,
        )


def compile_kernels(setup: Setup, options: TrackerOptions) -> None:
    """Run the per-frame path's compiled kernels once on small inputs of the types they get.

    The first run after installing compiles them (about 40 s on this project's 2-core machine),
    later runs load them from the cache (a fraction of a second); either way it happens here,
    when the tracker is made, rather than at the first tracked frame of a live stream
    (``tests/tracking/test_tracker_kernels.py`` checks that no kernel gains a signature while
    tracking).
    """
    shape = setup.arm
    down = np.array([0.0, 0.0, -1.0])
    chart = ArmChart.at(ArmPose(down, down))
    geom = contour_geometry(setup.camera, shape, chart, np.zeros(N_ANGLES), options.measurement)
    level = blur_level(np.ones((4, 4), np.uint8))
    sample(level, np.array([[1.0, 1.0]]))
    # the samples across the contour, from one limb's level and from two
    for other in (None, (level, np.zeros(len(geom.uv_px), dtype=bool))):
        meas = measure(geom, level, options.measurement, bias_px=np.zeros(len(geom.uv_px)), other=other)
    _point_agreement(meas)
    _bounds(geom.uv_px, geom.valid, np.zeros((0, 2)))
    upper_points = np.zeros(len(geom.uv_px), dtype=bool)
    rows = (meas.jacobian, meas.d_expected_d_bias, meas.residual, meas.informative, meas.contour_index)
    for width_var in (0.0, 1.0):  # the kernel's two paths, exact cones and widenings marginalised
        _sample_rows(*rows, upper_points, 1.0, 1.0, 1.0, 1.0, width_var, N_STATE, BIAS_UPPER, BIAS_FORE)
    # the exponential map and the joints away from a chart's centre, and the report of the hand
    # tip's uncertainty with and without doubt
    joints, d_joints = joint_positions_with_jacobian(shape, chart, np.full(N_ANGLES, 0.01))
    for doubt in ((0.0, 0.0), (0.5, 0.5)):
        report(setup.camera, shape, joints, d_joints, np.eye(N_ANGLES), doubt, options.uncertainty)
    _leave_out_ambiguous(meas, _BodyLevel((np.ones((4, 4), np.uint8),) * 2, PyramidLevel(1)), upper_points)
    # the hand tip's rays, with and without the rest of the body to keep clear of
    blob = blur_level(np.ones((8, 8), np.uint8))
    for body in (None, blob):
        blob_end(blob, np.array([4.0, 4.0]), np.array([[1.0, 0.0]]), 0.0, 6.0, body=body)
    # the shadow test, over a whole frame and over a rectangle of one (slices of other layouts),
    # with a clean camera's chroma and a noisy one's (the same path where the options average
    # everywhere, the default; per pixel and averaged where they average only where it is noisy)
    scene = np.full((8, 8, 3), 120, np.uint8)
    shaded = scene.copy()
    shaded[2:6, 2:6] = 60
    mean = np.full(scene.shape, 120.0)
    for chroma_var in (0.0, 25.0):
        var = np.zeros(scene.shape)
        var[..., 1:] = chroma_var
        model = build_model(mean, var, 40, options.background)
        for roi in (None, (1, 1, 7, 7)):
            fg = classify(model, shaded, roi=roi, gain=1.0)
    # the channels' gains, over a frame large enough for the grid they are read off
    wall = np.full((48, 48, 3), 120.0)
    estimate_gains(build_model(wall, np.zeros(wall.shape), 40, options.background), wall.astype(np.uint8))
    # the colour models' lookup, for one limb to three (upper arm, forearm, hand)
    removing = LimbColours(np.zeros((BINS, BINS), np.float32))
    for k in (1, 2, 3):
        limb_masks(fg.ycc, fg.mask, [removing] * k)


def _jumped_limbs(
    camera: Camera, predicted: JointPositions, updated: JointPositions, min_m: float
) -> dict[int, float]:
    """The limbs that the update took across to the other branch in depth, at least ``min_m``
    from the branch point on either side, each with the sign of its depth as predicted."""
    before, after = branch_depths(camera, predicted), branch_depths(camera, updated)
    return {
        limb: math.copysign(1.0, b)
        for limb, (b, a) in enumerate(zip(before, after, strict=True))
        if abs(b) >= min_m and abs(a) >= min_m and (a > 0) != (b > 0)
    }


def _mirrored_velocity(
    shape: ArmShape, ahead_mirrors: list[ArmPose], mirror: ArmPose, dt: float
) -> FloatArray:
    """The estimate's joint velocities carried over to its mirror image ``mirror``, in the chart
    at ``mirror``: of the mirror images of the pose ``dt`` seconds ahead, the one nearest
    ``mirror``, differenced."""
    target = joint_positions(shape, mirror)

    def distance(p: ArmPose) -> float:
        j = joint_positions(shape, p)
        return float(np.linalg.norm(j.elbow - target.elbow) + np.linalg.norm(j.hand - target.hand))

    velocity: FloatArray = angles_from_pose(ArmChart.at(mirror), min(ahead_mirrors, key=distance)) / dt
    return velocity


def _shadow_share(
    model: BackgroundModel, frame_bgr: NDArray[np.uint8], limbs: list[NDArray[np.uint8]]
) -> float | None:
    """The share of the pixels within the limbs' masks (``limbs``, 0/1 of the frame's size)
    departing from the empty scene that the shadow test takes for shadow (None: fewer than 50
    such pixels)."""
    inside = limbs[0] | limbs[1]
    ys, xs = np.nonzero(inside)
    if len(ys) == 0:
        return None
    roi = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    x0, y0, x1, y1 = roi
    within = inside[y0:y1, x0:x1] == 1
    kept = classify(model, frame_bgr, roi=roi).mask.astype(bool) & within
    plain = replace(model, options=replace(model.options, shadow_suppression=False))
    departing = classify(plain, frame_bgr, roi=roi).mask.astype(bool) & within
    n = int(departing.sum())
    return None if n < 50 else float((departing & ~kept).sum()) / n


def _filled(polygon: FloatArray, shape: tuple[int, ...]) -> NDArray[np.uint8]:
    """A 0/1 mask of ``shape`` with the image polygon (K, 2) filled at quarter-pixel precision."""
    m: NDArray[np.uint8] = np.zeros(shape[:2], np.uint8)
    cv2.fillPoly(m, [np.round(polygon * 4).astype(np.int32)], 1, shift=2)
    return m


def _shrunk(mask: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """A limb's mask eroded by 2 px, so that its colours are learned clear of its outline."""
    return np.asarray(cv2.erode(mask, np.ones((5, 5), np.uint8)), dtype=np.uint8)


class _Levels:
    """The blur pyramid of both limb masks, each level made when first asked for.

    The masks are classified over the narrow rectangle the fine level needs, and over the wide
    one of the whole pyramid only once a coarse level is asked for (then every level uses it).
    """

    def __init__(
        self,
        make_masks: Callable[[tuple[int, int, int, int]], tuple[NDArray[np.uint8], ...]],
        pyramid: tuple[PyramidLevel, ...],
        fine_roi: tuple[int, int, int, int],
        wide_roi: tuple[int, int, int, int],
    ):
        self._make = make_masks
        self._pyramid = pyramid
        self._rois = (fine_roi, wide_roi)
        self._wide = fine_roi == wide_roi
        self._masks: dict[bool, tuple[NDArray[np.uint8], ...]] = {}
        self._made: dict[tuple[bool, int], tuple[BlurLevel, BlurLevel]] = {}
        self._made_hand: dict[tuple[bool, int], BlurLevel | None] = {}
        #: Seconds spent classifying and blurring (the pre-processing stage).
        self.elapsed_s = 0.0

    def widen(self) -> None:
        """From now on, every level covers the wide rectangle."""
        self._wide = True

    def get(self, level: int) -> tuple[BlurLevel, BlurLevel]:
        spec = self._pyramid[level]
        if level < len(self._pyramid) - 1:
            self._wide = True
        wide = self._wide
        key = (wide, level)
        if key not in self._made:
            t0 = time.perf_counter()
            roi = self._rois[1] if wide else self._rois[0]
            if wide not in self._masks:
                self._masks[wide] = self._make(roi)
            upper, fore = self._masks[wide][:2]
            origin = (roi[0], roi[1])
            up = blur_level(upper, spec, origin_px=origin)
            fo = up if fore is upper else blur_level(fore, spec, origin_px=origin)
            self._made[key] = (up, fo)
            self.elapsed_s += time.perf_counter() - t0
        return self._made[key]

    def hand(self, level: int) -> BlurLevel | None:
        """The hand's own mask at ``level``, over the rectangle of the limbs' last level made;
        None where the masks have no hand of its own (a bare forearm)."""
        self.get(level)
        wide = self._wide
        key = (wide, level)
        if key not in self._made_hand:
            masks = self._masks[wide]
            if len(masks) < 3:
                self._made_hand[key] = None
            else:
                t0 = time.perf_counter()
                roi = self._rois[1] if wide else self._rois[0]
                self._made_hand[key] = blur_level(masks[2], self._pyramid[level], origin_px=(roi[0], roi[1]))
                self.elapsed_s += time.perf_counter() - t0
        return self._made_hand[key]


class _BodyLevel:
    """Per limb, the pixels of the rest of the body that its colour model accepts, blurred at
    one pyramid level over the whole frame, with their bounding box (None: there are none)."""

    def __init__(self, masks: tuple[NDArray[np.uint8], ...], level: PyramidLevel):
        self.limbs: list[tuple[BlurLevel, tuple[float, float, float, float]] | None] = []
        margin = 3.0 * level.effective_sigma_px + level.factor
        for m in masks:
            if not m.any():
                self.limbs.append(None)
                continue
            x, y, w, h = cv2.boundingRect(m)
            box = (x - margin, y - margin, x + w + margin, y + h + margin)
            self.limbs.append((blur_level(m, level), box))

    def blurred(self, limb: int) -> BlurLevel | None:
        """The blurred body pixels that the ``limb``-th colour model accepts (0 and 1: upper arm
        and forearm in ``Tracker._body``; 0: the hand in ``Tracker._hand_body``)."""
        entry = self.limbs[limb]
        return None if entry is None else entry[0]


def _leave_out_ambiguous(
    meas: Measurements, body: _BodyLevel, upper_points: NDArray[np.bool_]
) -> Measurements:
    """The samples that lie on (or, blurred, near) the rest of the body where it could pass for
    their limb become not valid: they say nothing of where the limb is."""
    bad = np.zeros(len(meas.residual), dtype=bool)
    for upper, limb in zip((True, False), body.limbs, strict=True):
        if limb is None:
            continue
        level, box = limb
        mark_on_level(bad, meas.uv_px, meas.contour_index, upper_points, upper, *level.kernel_args, *box)
    if not bad.any():
        return meas
    keep = ~bad
    return replace(
        meas,
        residual=np.where(keep, meas.residual, 0.0),
        jacobian=np.where(keep[:, None], meas.jacobian, 0.0),
        d_expected_d_bias=np.where(keep, meas.d_expected_d_bias, 0.0),
        informative=meas.informative & keep,
        valid=meas.valid & keep,
    )


def _best_found(
    found: list[_Found],
    floor: float,
    tie_points: float,
    camera: Camera,
    keep: JointPositions | None = None,
) -> _Found | None:
    """The found pose that explains the most contour points, if at least ``floor``.

    Mirror images explain the image alike: among the poses within ``tie_points`` of the best,
    the one whose hand is farthest in front, where people use their hands; given ``keep``, the
    one whose limbs lie on the most of ``keep``'s sides of their branch points first. Its track
    starts doubting the limbs that lie the other way in depth in another of those ties.
    """
    if not found:
        return None
    top = max(f[0] for f in found)
    if top < floor:
        return None
    ties = [f for f in found if f[0] >= top - tie_points]
    sides = None if keep is None else [d > 0 for d in branch_depths(camera, keep)]

    def kept(f: _Found) -> int:
        if sides is None:
            return 0
        return sum((d > 0) == s for d, s in zip(branch_depths(camera, f[1]), sides, strict=True))

    best = max(ties, key=lambda f: (kept(f), float(f[1].hand[0])))
    best[2].doubt = search_doubt(camera, best[1], [f[1] for f in ties if f is not best])
    return best


@dataclass(frozen=True, eq=False)
class _EndOn:
    """What the hand-tip search around the elbow needs, where the predicted forearm is seen
    nearly end-on (pixels): the elbow's image point, the unit image direction toward the
    shoulder, how far from the elbow the rays start and end, and how far the blob must reach
    to be more than the predicted forearm with its hand bent any way at the wrist."""

    elbow_uv_px: FloatArray
    toward_shoulder: FloatArray
    start_px: float
    reach_px: float
    beyond_px: float


def _end_on(geom: ContourGeometry, camera: Camera, shape: ArmShape, opts: TrackerOptions) -> _EndOn | None:
    """The search around the elbow where the predicted forearm and hand image shorter than
    ``end_on_ratio`` of their length square to the line of sight; otherwise None."""
    if opts.end_on_ratio is None or not opts.tip_search:
        return None
    joints = geom.joints
    joints_world = np.array([joints.shoulder, joints.elbow, joints.wrist, joints.hand])
    z_cam = camera.world_to_camera(joints_world)[:, 2]
    if z_cam.min() <= 0.05:
        return None
    # the joints projected, not the contour's tip point: that is hidden (not valid) where the
    # forearm points at the camera
    uv, _ = camera.project(joints_world)
    if not np.isfinite(uv).all():
        return None
    elbow = uv[1]
    square = camera.fx * shape.hand_reach / float(z_cam[1])
    if float(np.hypot(*(uv[3] - elbow))) >= opts.end_on_ratio * square:
        return None
    toward_shoulder = uv[0] - elbow
    norm = float(np.hypot(*toward_shoulder))
    if norm < 1e-6:
        return None
    return _EndOn(
        elbow_uv_px=elbow,
        toward_shoulder=toward_shoulder / norm,
        start_px=camera.fx * shape.forearm_diameter[0] / 2.0 / float(z_cam[1]),
        reach_px=1.2 * square,
        beyond_px=float(np.hypot(*(uv[2] - elbow))) + camera.fx * shape.hand_length / float(z_cam[2]),
    )


def _roi(
    geom: ContourGeometry,
    camera: Camera,
    levels: tuple[PyramidLevel, ...],
    opts: TrackerOptions,
    end_on: _EndOn | None = None,
) -> tuple[int, int, int, int] | None:
    """Pixel rectangle (x0, y0, x1, y1) holding every sample of ``levels`` (coarse to fine) and
    the reach of the search around the elbow (``end_on``), sides multiples of every level's
    factor; None when the predicted arm is not in the image."""

    if not geom.valid.any():
        return None
    extra = []
    if end_on is not None:
        extra += [end_on.elbow_uv_px - end_on.reach_px, end_on.elbow_uv_px + end_on.reach_px]
    if geom.valid[-1] and opts.tip_search:
        # the hand-tip search looks beyond the predicted tip
        reach = geom.wrist_uv_px + 1.6 * (geom.uv_px[-1] - geom.wrist_uv_px)
        if np.isfinite(reach).all():
            extra.append(reach)
    lo_x, lo_y, hi_x, hi_y = _bounds(geom.uv_px, geom.valid, np.array(extra, dtype=float).reshape(-1, 2))
    sigma = levels[0].effective_sigma_px
    multiple = math.lcm(*(level.factor for level in levels))
    margin = max(abs(o) for o in opts.measurement.offsets) * sigma + 3.0 * sigma + 4.0
    x0 = int(max(0, math.floor(lo_x - margin)))
    y0 = int(max(0, math.floor(lo_y - margin)))
    x1 = int(min(camera.width, math.ceil(hi_x + margin)))
    y1 = int(min(camera.height, math.ceil(hi_y + margin)))
    if x1 - x0 < 2 * multiple or y1 - y0 < 2 * multiple:
        return None
    x1 = x0 + (x1 - x0) // multiple * multiple
    y1 = y0 + (y1 - y0) // multiple * multiple
    return x0, y0, x1, y1


@njit(cache=True, nogil=True)
def _sample_rows(
    jacobian: FloatArray,
    d_expected_d_bias: FloatArray,
    residual: FloatArray,
    informative: NDArray[np.bool_],
    index: NDArray[np.intp],
    upper_points: NDArray[np.bool_],
    point_weight: float,
    hand_tip_weight: float,
    robust_sigma: float,
    value_var: float,
    width_var: float,
    n_state: int,
    bias_upper: int,
    bias_fore: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The samples' rows of the measurement Jacobian over the whole state (the angles', and the
    edge bias of the sample's limb), their weights and residuals: Cauchy-robust inverse variances
    where informative, scaled per contour point by ``point_weight`` (the last point, the hand tip,
    by ``hand_tip_weight`` more); the array formulation's arithmetic, compiled. The state's
    layout comes in as arguments, not as globals: numba freezes a global into the cached kernel,
    and a change to ``estimation/dynamics.py`` would not invalidate the cache of this file.

    With ``width_var`` > 0 (px^2), the two facing points at each place along a limb (a station)
    share an unknown widening of that variance, independent between stations (the contour's
    ``4 k + 1`` points are each limb's two edges of ``k`` points, then the hand tip): a limb's true
    profile departs from the cone's by muscles, clothes and the hand, and a limb nearer the camera
    images wider, so a departure read as the cone's width would move the limb in depth. The
    widening is marginalised out exactly: with ``d`` a station's samples' derivatives of the
    expected value by the widening, ``W`` their weights and ``D = d' W d``, the rows and residuals
    lose ``a d (d' W .)`` with ``a = (1 - sqrt(s / (D + s))) / D``, ``s = 1 / width_var``, whose
    normal equations are those of the joint problem with the widening eliminated. The weights
    stay diagonal; the Cauchy weights are the residuals' before.
    """
    m = residual.shape[0]
    n_points = upper_points.shape[0]
    h = np.zeros((m, n_state))
    weights = np.zeros(m)
    tip_weight = point_weight * hand_tip_weight
    for k in range(m):
        for q in range(jacobian.shape[1]):
            h[k, q] = jacobian[k, q]
        p = index[k]
        if upper_points[p]:
            h[k, bias_upper] = -d_expected_d_bias[k]
        else:
            h[k, bias_fore] = -d_expected_d_bias[k]
        scaled = residual[k] / robust_sigma
        w = 1.0 / (value_var * (1.0 + scaled * scaled)) if informative[k] else 0.0
        weights[k] = w * (tip_weight if p == n_points - 1 else point_weight)
    out = residual.copy()
    if width_var <= 0.0:
        return h, weights, out
    k_pts = (n_points - 1) // 4
    n_st = 2 * k_pts
    station = np.full(m, -1)
    d_sum = np.zeros(n_st)
    dr = np.zeros(n_st)
    dh = np.zeros((n_st, n_state))
    for k in range(m):
        p = index[k]
        if p >= 4 * k_pts:
            continue  # the hand tip stands alone
        st = (p // (2 * k_pts)) * k_pts + p % k_pts
        station[k] = st
        wd = weights[k] * d_expected_d_bias[k]
        d_sum[st] += wd * d_expected_d_bias[k]
        dr[st] += wd * residual[k]
        for q in range(n_state):
            dh[st, q] += wd * h[k, q]
    s = 1.0 / width_var
    alpha = np.zeros(n_st)
    for st in range(n_st):
        if d_sum[st] > 0.0:
            alpha[st] = (1.0 - math.sqrt(s / (d_sum[st] + s))) / d_sum[st]
    for k in range(m):
        st = station[k]
        if st < 0 or alpha[st] == 0.0:
            continue
        c = alpha[st] * d_expected_d_bias[k]
        out[k] -= c * dr[st]
        for q in range(n_state):
            h[k, q] -= c * dh[st, q]
    return h, weights, out


@njit(cache=True, nogil=True)
def _bounds(uv: FloatArray, valid: NDArray[np.bool_], extra: FloatArray) -> tuple[float, float, float, float]:
    """(min x, min y, max x, max y) over the valid points of ``uv`` and the ``extra`` points (at
    least one point in all); NaN where any coordinate is, as ``np.min`` and ``np.max`` give."""
    lo_x = lo_y = np.inf
    hi_x = hi_y = -np.inf
    nan = False
    for pts, use in ((uv, True), (extra, False)):
        for k in range(pts.shape[0]):
            if use and not valid[k]:
                continue
            x, y = pts[k, 0], pts[k, 1]
            nan = nan or np.isnan(x) or np.isnan(y)
            lo_x, hi_x = min(lo_x, x), max(hi_x, x)
            lo_y, hi_y = min(lo_y, y), max(hi_y, y)
    if nan:
        return np.nan, np.nan, np.nan, np.nan
    return lo_x, lo_y, hi_x, hi_y


def _point_agreement(meas: Measurements) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Per contour point: is it judged (some of its samples see something other than a flat
    region of foreground, such as the torso behind the arm, and the other limb does not hide
    it), and does it agree with the model?"""
    n = int(meas.contour_index.max()) + 1 if len(meas.contour_index) else 0
    judged, agree = _agreement(
        meas.contour_index, meas.valid, meas.residual, meas.measured, meas.informative, n
    )
    seen = ~meas.hidden[:n]
    return judged & seen, agree & seen


@njit(cache=True, nogil=True)
def _agreement(
    index: NDArray[np.intp],
    valid: NDArray[np.bool_],
    residual: FloatArray,
    measured: FloatArray,
    informative: NDArray[np.bool_],
    n: int,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """:func:`_point_agreement`'s per-point counts and mean residual, compiled (per point, the
    sums run over its samples in order, as ``np.bincount``'s)."""
    valid_count = np.zeros(n)
    abs_res = np.zeros(n)
    flat_fg = np.zeros(n)
    inf_count = np.zeros(n)
    for k in range(index.shape[0]):
        p = index[k]
        if valid[k]:
            valid_count[p] += 1.0
            abs_res[p] += abs(residual[k])
            if measured[k] > 0.85:
                flat_fg[p] += 1.0
        if informative[k]:
            inf_count[p] += 1.0
    judged = np.zeros(n, dtype=np.bool_)
    agree = np.zeros(n, dtype=np.bool_)
    for p in range(n):
        judged[p] = valid_count[p] > 0 and flat_fg[p] < valid_count[p]
        # agreeing takes an edge where the model has one, not just small residuals
        mean_res = abs_res[p] / max(valid_count[p], 1.0) if valid_count[p] > 0 else np.inf
        agree[p] = judged[p] and mean_res < 0.25 and inf_count[p] >= 2
    return judged, agree


def _support(meas: Measurements) -> tuple[float, int]:
    """Share of the judged contour points that agree with the model, and how many were judged."""
    if len(meas.contour_index) == 0:
        return 0.0, 0
    return _share(*_point_agreement(meas), default=0.0)


def _share(judged: NDArray[np.bool_], agree: NDArray[np.bool_], *, default: float) -> tuple[float, int]:
    count = int(judged.sum())
    return (float(agree.sum()) / count if count else default), count


def _limb_support(meas: Measurements, points_per_edge: int) -> list[tuple[float, int]]:
    """Support (share agreeing, points judged) of the whole contour, of the upper arm's points
    and of the forearm's (with the hand tip)."""
    judged, agree = _point_agreement(meas)
    split = 2 * points_per_edge
    return [
        _share(judged, agree, default=0.0),
        _share(judged[:split], agree[:split], default=1.0),
        _share(judged[split:], agree[split:], default=1.0),
    ]


def _apply_joint_limits(chart: ArmChart, state: Gaussian, max_flexion: float) -> Gaussian:
    """Keep the elbow within its range by pulling the forearm toward the limit if it passed it."""
    pose, _, _ = pose_from_angles(chart, state.mean[:N_ANGLES])
    if pose.flexion_within(max_flexion):
        return state
    cos_flex = float(pose.upper_dir @ pose.fore_dir)
    # rotate the forearm direction in the plane of both segments to the limit
    up = pose.upper_dir
    perp = pose.fore_dir - cos_flex * up
    norm = float(np.linalg.norm(perp))
    # folded exactly back: any direction across the upper arm will do
    perp = perp / norm if norm > 1e-9 else tangent_basis(up)[0]
    fore = math.cos(max_flexion) * up + math.sin(max_flexion) * perp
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
