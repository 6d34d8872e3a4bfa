"""The hand-tip search of ``estimation/measurements.py`` on masks drawn by hand."""

from __future__ import annotations

import cv2
import numpy as np

from armtrack.estimation.measurements import ContourGeometry, search_tip, tip_beyond_view
from armtrack.geometry.arm import JointPositions
from armtrack.vision.sampling import PyramidLevel, blur_level

H, W = 200, 160
WRIST = np.array([80.0, 100.0])
PREDICTED_TIP = np.array([80.0, 150.0])  # straight down the image from the wrist


def _geometry(tip: np.ndarray = PREDICTED_TIP) -> ContourGeometry:
    """Only the hand tip's entries matter to the search: its point, the forearm's image axis
    (its normal) and the wrist."""
    n = 25
    uv = np.zeros((n, 2))
    uv[-1] = tip
    normal = np.tile([1.0, 0.0], (n, 1))
    normal[-1] = (tip - WRIST) / np.linalg.norm(tip - WRIST)
    z = np.zeros(3)
    return ContourGeometry(
        uv_px=uv,
        normal_px=normal,
        width_px=np.full(n, 20.0),
        d_uv_d_angles=np.zeros((n, 2, 4)),
        valid=np.ones(n, dtype=bool),
        joints=JointPositions(z, z, z, z),
        d_joints_d_angles=np.zeros((3, 3, 4)),
        wrist_uv_px=WRIST.copy(),
        covered=np.zeros(n, dtype=bool),
    )


def _mask(hand_end_row: int, *, thumb: bool) -> np.ndarray:
    """A forearm and hand 16 px wide from above the wrist down to ``hand_end_row`` (beyond the
    bottom: out of view), and perhaps a thumb sticking out to the side and ending in view."""
    m = np.zeros((H, W), np.uint8)
    cv2.rectangle(m, (72, 40), (87, min(hand_end_row, H - 1)), 1, thickness=-1)
    if thumb:
        cv2.line(m, (84, 110), (106, 135), 1, thickness=6)
    return m


def test_the_tip_is_the_end_of_the_blob() -> None:
    found = search_tip(_geometry(), blur_level(_mask(160, thumb=False)))
    assert found is not None
    # the blurred mask falls through 0.5 at the rectangle's last row plus half a pixel
    np.testing.assert_allclose(found, [80.0, 160.5], atol=1.5)


def test_a_hand_running_out_of_the_image_has_no_tip_in_view() -> None:
    # the hand leaves the image at the bottom; the thumb's end, in view to the side, is the
    # blob's farthest fall on some ray but it is not the tip
    geom = _geometry()
    assert search_tip(geom, blur_level(_mask(H + 20, thumb=True))) is None
    # with the hand ending in view, the same thumb does not hide the tip
    found = search_tip(geom, blur_level(_mask(170, thumb=True)))
    assert found is not None and abs(found[1] - 170.5) < 2.0


def test_a_hand_running_out_of_the_image_puts_the_tip_beyond_the_border() -> None:
    geom = _geometry()
    # the predicted tip at row 150, the image's last row 199: the blob runs on to the border
    beyond = tip_beyond_view(geom, blur_level(_mask(H + 20, thumb=False)), W, H)
    assert beyond is not None and abs(beyond - (H - 1 - PREDICTED_TIP[1])) < 1e-9
    # a hand that ends in view says nothing of the kind
    assert tip_beyond_view(geom, blur_level(_mask(170, thumb=False)), W, H) is None
    # nor does a border farther than the search looks
    assert tip_beyond_view(geom, blur_level(_mask(H + 20, thumb=False)), W, H, within_px=30.0) is None


def test_a_hand_running_into_the_body_puts_the_tip_at_least_there() -> None:
    geom = _geometry()
    # the hand runs on from the predicted tip (row 150) over the other hand, which starts at row
    # 172 and has the forearm's colours: the tip lies at least where the body begins
    other_hand = np.zeros((H, W), np.uint8)
    cv2.rectangle(other_hand, (60, 172), (110, 185), 1, thickness=-1)
    mask = _mask(190, thumb=False) | other_hand
    beyond = tip_beyond_view(geom, blur_level(mask), W, H, body=blur_level(other_hand))
    # the blurred body passes 0.25 a little before its first row (sigma 1.66 px)
    assert beyond is not None and 172 - 150 - 3 <= beyond <= 172 - 150
    # without the body there is no such bound (the blob ends in view), nor with the predicted
    # tip already on the body, nor with the body beyond the search's reach
    assert tip_beyond_view(geom, blur_level(mask), W, H) is None
    on_body = _geometry(np.array([80.0, 180.0]))
    assert tip_beyond_view(on_body, blur_level(mask), W, H, body=blur_level(other_hand)) is None
    assert tip_beyond_view(geom, blur_level(mask), W, H, within_px=15.0, body=blur_level(other_hand)) is None
    # a hand that ends before the body says nothing either
    short = _mask(160, thumb=False) | other_hand
    assert tip_beyond_view(geom, blur_level(short), W, H, body=blur_level(other_hand)) is None


def test_a_tip_too_short_for_a_coarse_level_finds_none() -> None:
    # a hand seen nearly end-on (5 px from wrist to tip) at factor 8 (sigma 13 px): the
    # search's step is longer than its whole range, so there is no profile and no tip (this
    # raised on an empty argmax once)
    level = blur_level(_mask(160, thumb=False), PyramidLevel(8))
    assert search_tip(_geometry(WRIST + np.array([0.0, 5.0])), level) is None


def test_a_foreshortened_prediction_still_finds_a_tip_within_the_hands_full_length() -> None:
    # the prediction tilts the hand in depth: its tip 20 px from the wrist, the blob's end 60 px
    geom = _geometry(WRIST + np.array([0.0, 20.0]))
    level = blur_level(_mask(160, thumb=False))
    # within 1.6 times the predicted length the rays run inside the hand to their end
    assert search_tip(geom, level) is None
    # the hand imaged square to the line of sight would be 55 px long: the rays reach 66 px
    found = search_tip(geom, level, full_length_px=55.0)
    assert found is not None
    np.testing.assert_allclose(found, [80.0, 160.5], atol=1.5)


def test_a_hand_running_into_the_body_of_its_colour_has_no_tip_in_view() -> None:
    # the hand ends at row 160, but from row 140 on it lies over the body where the body has
    # the forearm's colours (the other hand, the face): the hand cannot be told from it there
    level = blur_level(_mask(160, thumb=False))
    assert search_tip(_geometry(), level) is not None
    body = np.zeros((H, W), np.uint8)
    cv2.rectangle(body, (60, 140), (100, 175), 1, thickness=-1)
    assert search_tip(_geometry(), level, body=blur_level(body)) is None
    # body elsewhere does not matter
    far: np.ndarray = np.zeros((H, W), np.uint8)
    cv2.rectangle(far, (120, 20), (150, 60), 1, thickness=-1)
    found = search_tip(_geometry(), level, body=blur_level(far))
    assert found is not None and abs(found[1] - 160.5) < 1.5
