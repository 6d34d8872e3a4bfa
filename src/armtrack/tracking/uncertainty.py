"""The hand tip's reported uncertainty (``FrameResult.hand_std_world``): honest about depth.

The filter's covariance is the spread of the estimate around the branch it is on, as if its
hundred samples were independent and the arm two exact cones: over the development set at one
third of natural speed (``docs/uncertainty.py``), on the frames within 10 cm of the truth, the
errors were 1.8 times its standard deviations (median over the axes) and 54 % of them within 2,
against 95 % for an honest figure. Worse, it knows nothing of what one camera cannot see: each
limb may be tilted the other way in depth with the same image (its *mirror image*,
:func:`armtrack.tracking.acquire.mirror_poses`). The two branches meet where the limb lies square
to its camera ray, and a track that passes near there may leave on either: on the same set, 46 %
of the frames after the estimate's forearm came within 5 cm of its branch point were 10 cm or
more off, against 18 % of those before (34 % and 15 % for the upper arm).

So the report takes, about the estimate,

- the filter's covariance of the hand tip, times ``spread_scale ** 2``, and
- each mirror image of the estimate, weighted by the chance that it is the true pose: for each
  limb its *doubt*, the largest chance so far on the track that the limb lay on the other side
  of its branch point, ``Phi(-|b| / (spread_scale * sigma_b))``, with ``b`` the limb's branch
  depth (:func:`branch_depths`) and ``sigma_b`` its standard deviation in the filter; the
  limbs' doubts taken as independent,

as the mean square error about the estimate: ``k^2 C + sum_m w_m d_m d_m^T``, with ``k`` the
scale, ``C`` the filter's covariance, ``w_m`` the mirror image's weight and ``d_m`` its hand tip
less the estimate's. A doubt lasts as long as its track (the image
cannot tell a mirror image apart); a new track starts with none, but one found by a search
starts doubting the limbs whose mirror image the search could not tell from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from armtrack.errors import UserError
from armtrack.geometry.arm import ArmShape, JointPositions
from armtrack.geometry.camera import Camera

FloatArray = NDArray[np.float64]

#: Doubts below this are taken as none (no mirror image is weighed).
_NO_DOUBT = 1e-4


@dataclass(frozen=True)
class UncertaintyOptions:
    """How the hand tip's reported uncertainty is made from the filter's.

    Attributes
    ----------
    spread_scale : float
        The filter's standard deviations of the hand tip and of the limbs' branch depths are
        multiplied by this for the report (the module docstring gives the measurement).
    mirror_images : bool
        Weigh the estimate's mirror images by the limbs' doubts (False: the scaled filter's
        spread alone).
    """

    spread_scale: float = 2.5
    mirror_images: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.spread_scale) and self.spread_scale > 0):
            raise UserError(f"uncertainty.spread_scale must be a positive number, got {self.spread_scale}")


def branch_depths(camera: Camera, joints: JointPositions) -> tuple[float, float]:
    """Each limb's far end's depth along its camera ray, metres, from the ray's point nearest the
    limb's near end (the upper arm's elbow from the shoulder, the hand tip from the elbow):
    negative toward the camera, 0 where the limb lies square to its ray, where its two mirror
    images in depth meet."""
    out = []
    for near, far in ((joints.shoulder, joints.elbow), (joints.elbow, joints.hand)):
        ray = far - camera.position
        out.append(float(ray @ (far - near)) / math.sqrt(float(ray @ ray)))
    return out[0], out[1]


def report(
    camera: Camera,
    shape: ArmShape,
    joints: JointPositions,
    d_joints: FloatArray,
    angle_cov: FloatArray,
    doubt: tuple[float, float],
    options: UncertaintyOptions,
) -> tuple[FloatArray, tuple[float, float]]:
    """The hand tip's mean square error about the estimate ``joints`` (3 x 3, metres squared),
    and the limbs' doubts after this frame, from the filter's covariance ``angle_cov`` of the
    four angles whose joint Jacobian (3 joints x 3 x 4: elbow, wrist, hand) is ``d_joints``, and
    the doubts before it."""
    cov, after = _report(
        camera.position,
        joints.shoulder,
        joints.elbow,
        joints.hand,
        np.ascontiguousarray(d_joints, dtype=np.float64),
        np.ascontiguousarray(angle_cov, dtype=np.float64),
        np.array(doubt, dtype=np.float64),
        float(options.spread_scale),
        float(shape.hand_reach),
        bool(options.mirror_images),
    )
    return cov, (float(after[0]), float(after[1]))


def search_doubt(camera: Camera, chosen: JointPositions, rivals: list[JointPositions]) -> tuple[float, float]:
    """The doubts a track found by a search starts with: one half for each limb that lies on the
    other side of its branch point in a rival the search could not tell from the pose chosen."""
    signs = [d > 0 for d in branch_depths(camera, chosen)]
    out = [0.0, 0.0]
    for rival in rivals:
        for limb, depth in enumerate(branch_depths(camera, rival)):
            if (depth > 0) != signs[limb]:
                out[limb] = 0.5
    return out[0], out[1]


@njit(cache=True, nogil=True)
def _depths_and_gradients(
    c: FloatArray, shoulder: FloatArray, elbow: FloatArray, hand: FloatArray, d_joints: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """:func:`branch_depths` (2,) and their derivatives (2, 4) with respect to the angles whose
    joint Jacobian is ``d_joints``: with ``r`` the far end less the camera centre and ``v`` the
    limb, ``b = r.v / |r|``, and ``dr`` the far end's change, ``dv`` the far end's less the near
    end's."""
    depths = np.empty(2)
    grads = np.zeros((2, 4))
    for limb in range(2):
        near = shoulder if limb == 0 else elbow
        far = elbow if limb == 0 else hand
        r = far - c
        v = far - near
        n = math.sqrt(r @ r)
        rv = r @ v
        depths[limb] = rv / n
        for i in range(3):
            d_far = (v[i] + r[i]) / n - rv * r[i] / n**3
            for a in range(4):
                grads[limb, a] += d_far * d_joints[2 * limb, i, a]
                if limb == 1:
                    grads[limb, a] -= r[i] / n * d_joints[0, i, a]
    return depths, grads


@njit(cache=True, nogil=True)
def _mirror_hands(
    c: FloatArray, shoulder: FloatArray, elbow: FloatArray, hand: FloatArray, hand_reach: float
) -> tuple[NDArray[np.bool_], FloatArray]:
    """(M, 2) whether each mirror image's upper arm and forearm are flipped, and (M, 3) its hand
    tip (M <= 3). The elbow lies at either point where its camera ray meets the sphere of the
    upper arm's length around the shoulder (the other one mirrored about the ray's point nearest
    the shoulder), the hand tip at either point where its ray meets the sphere of the hand's reach
    around that elbow; a forearm's branch depth is its hand's distance along the ray from the
    ray's point nearest the elbow, so the nearer point has the negative one."""
    to_elbow = elbow - c
    t_elbow = math.sqrt(to_elbow @ to_elbow)
    u_elbow = to_elbow / t_elbow
    t_other = 2.0 * (u_elbow @ (shoulder - c)) - t_elbow
    to_hand = hand - c
    u_hand = to_hand / math.sqrt(to_hand @ to_hand)
    fore_far = u_hand @ (hand - elbow) > 0
    flipped = np.zeros((3, 2), dtype=np.bool_)
    hands = np.zeros((3, 3))
    m = 0
    for upper_flipped in (False, True):
        if upper_flipped and t_other <= 0:
            continue
        e = c + t_other * u_elbow if upper_flipped else elbow
        t_mid = u_hand @ (e - c)
        nearest = c + t_mid * u_hand - e
        disc = hand_reach**2 - nearest @ nearest
        if disc < 0:
            continue
        for sign in (-1.0, 1.0):
            t = t_mid + sign * math.sqrt(disc)
            fore_flipped = (sign > 0) != fore_far
            if t > 0 and (upper_flipped or fore_flipped):
                flipped[m, 0] = upper_flipped
                flipped[m, 1] = fore_flipped
                hands[m] = c + t * u_hand
                m += 1
    return flipped[:m], hands[:m]


@njit(cache=True, nogil=True)
def _report(
    c: FloatArray,
    shoulder: FloatArray,
    elbow: FloatArray,
    hand: FloatArray,
    d_joints: FloatArray,
    angle_cov: FloatArray,
    doubt: FloatArray,
    k: float,
    hand_reach: float,
    mirrors: bool,
) -> tuple[FloatArray, FloatArray]:
    """:func:`report` on arrays."""
    depths, grads = _depths_and_gradients(c, shoulder, elbow, hand, d_joints)
    after = doubt.copy()
    for limb in range(2):
        g = grads[limb]
        std = k * math.sqrt(max(g @ angle_cov @ g, 0.0))
        if std > 0:
            # the chance that the limb lies on the other side of its branch point
            after[limb] = max(after[limb], 0.5 * math.erfc(abs(depths[limb]) / (std * math.sqrt(2.0))))
    j_hand = np.ascontiguousarray(d_joints[2])
    cov = k * k * (j_hand @ angle_cov @ j_hand.T)
    if mirrors and max(after[0], after[1]) >= _NO_DOUBT:
        flipped, hands = _mirror_hands(c, shoulder, elbow, hand, hand_reach)
        for m in range(len(hands)):
            w_upper = after[0] if flipped[m, 0] else 1.0 - after[0]
            w_fore = after[1] if flipped[m, 1] else 1.0 - after[1]
            d = hands[m] - hand
            cov += w_upper * w_fore * np.outer(d, d)
    return cov, after
