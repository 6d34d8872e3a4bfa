"""The measurement Jacobian and the silhouette Jacobian against central finite differences.

The measurement Jacobian is checked on a rendered frame of a synthetic sequence (its real
foreground mask, blurred at the paper's level and at the tracker's coarser levels), at a pose
a little off the chart centre so that the charts' second-order terms take part.
"""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.estimation.measurements import (
    MeasurementOptions,
    Measurements,
    contour_geometry,
    expected_profile,
    measure,
)
from armtrack.geometry.arm import ArmChart, pose_from_positions
from armtrack.geometry.outline import cone_silhouette, silhouette_jacobian
from armtrack.io.setup import paper_camera
from armtrack.synth.sequence import Sequence, SynthOptions, make_sequence
from armtrack.vision.background import BackgroundLearner, foreground_mask
from armtrack.vision.sampling import BlurLevel, PyramidLevel, blur_level

#: Chart angles of the linearisation point (rad): near, not at, the truth pose.
ANGLES = np.array([0.01, -0.01, 0.01, 0.01])
#: Finite-difference step (rad): small enough that few samples cross a bilinear cell.
STEP = 1e-6


@pytest.fixture(scope="module")
def scene() -> tuple[Sequence, np.ndarray, int]:
    """A sequence, the foreground mask of one of its frames with the arm in view, and that frame."""
    seq = make_sequence(SynthOptions(motion="reach", seconds=1.0, seed=1))
    learner = BackgroundLearner()
    for i in range(seq.setup.background_frames):
        learner.add(seq.render(i))
    model = learner.model()
    frame = seq.setup.background_frames + 5
    mask, _ = foreground_mask(model, seq.render(frame))
    return seq, mask, frame


def _measure(
    seq: Sequence, chart: ArmChart, angles: np.ndarray, level: BlurLevel, opts: MeasurementOptions
) -> Measurements:
    geom = contour_geometry(seq.setup.camera, seq.setup.arm, chart, angles, opts)
    return measure(geom, level, opts, bias_px=0.3)


def _finite_differences(
    seq: Sequence, chart: ArmChart, level: BlurLevel, opts: MeasurementOptions
) -> tuple[Measurements, np.ndarray]:
    base = _measure(seq, chart, ANGLES, level, opts)
    cols = []
    for e in np.eye(4):
        plus = _measure(seq, chart, ANGLES + STEP * e, level, opts).measured
        minus = _measure(seq, chart, ANGLES - STEP * e, level, opts).measured
        cols.append((plus - minus) / (2.0 * STEP))
    return base, np.stack(cols, axis=1)


@pytest.mark.parametrize("factor", [1, 2, 4])
def test_measurement_jacobian_matches_finite_differences(
    scene: tuple[Sequence, np.ndarray, int], factor: int
) -> None:
    seq, mask, frame = scene
    pose = pose_from_positions(seq.setup.arm, seq.truth.elbow[frame], seq.truth.hand[frame])
    chart = ArmChart.at(pose)
    level = blur_level(mask, PyramidLevel(factor))
    opts = MeasurementOptions()
    base, fd = _finite_differences(seq, chart, level, opts)
    inf = base.informative
    # most of the samples see an edge of the arm on this frame
    assert inf.sum() >= 0.5 * len(inf)
    rel = np.linalg.norm(base.jacobian[inf] - fd[inf]) / np.linalg.norm(fd[inf])
    # measured: 0.3 %, 0.5 %, 0.8 % for factors 1, 2, 4 (the rotation of the normal, which moves
    # the off-contour samples, is left out of the analytic Jacobian)
    assert rel < 0.02
    assert np.linalg.norm(fd[inf]) > 1.0  # the comparison is not between two zeros


def test_measurement_jacobian_is_exact_on_the_contour(scene: tuple[Sequence, np.ndarray, int]) -> None:
    """With samples on the contour points themselves, the analytic Jacobian is exact."""
    seq, mask, frame = scene
    pose = pose_from_positions(seq.setup.arm, seq.truth.elbow[frame], seq.truth.hand[frame])
    chart = ArmChart.at(pose)
    opts = MeasurementOptions(offsets=(0.0,))
    level = blur_level(mask, PyramidLevel(1))
    base, fd = _finite_differences(seq, chart, level, opts)
    inf = base.informative
    assert inf.sum() >= 12
    rel = np.linalg.norm(base.jacobian[inf] - fd[inf]) / np.linalg.norm(fd[inf])
    assert rel < 1e-5  # measured 3e-9


def test_expected_profile_bias_derivative() -> None:
    rng = np.random.default_rng(7)
    offsets = rng.uniform(-6.0, 6.0, 200)
    widths = np.where(rng.random(200) < 0.2, np.inf, rng.uniform(3.0, 40.0, 200))
    bias = rng.uniform(-2.0, 2.0, 200)
    for sigma in (1.66, 3.5, 6.9):
        _, d_bias = expected_profile(offsets, widths, sigma, bias)
        h = 1e-6
        plus, _ = expected_profile(offsets, widths, sigma, bias + h)
        minus, _ = expected_profile(offsets, widths, sigma, bias - h)
        fd = (plus - minus) / (2.0 * h)
        np.testing.assert_allclose(d_bias, fd, rtol=1e-5, atol=1e-8)
        assert np.abs(fd).max() > 0.1 / sigma


def test_expected_profile_values() -> None:
    """The blurred band: 0.5 at the model's edge of a wide band, the band's centre value for a narrow one."""
    from scipy.special import ndtr

    sigma = 2.0
    e, _ = expected_profile(np.array([0.0, -5.0, 5.0]), np.array([np.inf, 10.0, np.inf]), sigma)
    assert e[0] == pytest.approx(0.5)
    assert e[1] == pytest.approx(ndtr(2.5) - ndtr(-2.5))
    assert e[2] == pytest.approx(ndtr(-2.5))


def _perpendicular(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    u = axis / np.linalg.norm(axis)
    result: np.ndarray = v - np.outer(u, u @ v)
    return result


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_silhouette_jacobian_matches_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    camera = paper_camera()
    centre = camera.position
    for _ in range(5):
        start = rng.uniform(-0.2, 0.2, 3)
        axis = rng.normal(size=3)
        axis *= rng.uniform(0.22, 0.32) / np.linalg.norm(axis)
        end = start + axis
        r0, r1 = rng.uniform(0.03, 0.055), rng.uniform(0.02, 0.045)
        sil = cone_silhouette(centre, start, end, r0, r1)
        assert sil.ok
        p = 6
        d_start = rng.normal(size=(3, p))
        # the limb's length is fixed: the end moves like the start plus a swing about it
        d_end = d_start + _perpendicular(rng.normal(size=(3, p)), axis)
        jac = silhouette_jacobian(sil, d_start, d_end)
        h = 1e-6
        for k in range(p):
            plus = cone_silhouette(centre, start + h * d_start[:, k], end + h * d_end[:, k], r0, r1)
            minus = cone_silhouette(centre, start - h * d_start[:, k], end - h * d_end[:, k], r0, r1)
            fd = (plus.w - minus.w) / (2.0 * h)
            np.testing.assert_allclose(jac[:, :, k], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
            assert np.abs(fd).max() > 0.01


def test_silhouette_jacobian_of_a_cylinder_under_any_motion() -> None:
    """With equal radii the slope is 0 whatever the length, so the end points may move freely."""
    rng = np.random.default_rng(3)
    camera = paper_camera()
    start, end = np.array([0.0, -0.05, 0.0]), np.array([0.05, -0.1, -0.28])
    sil = cone_silhouette(camera.position, start, end, 0.04, 0.04)
    d_start, d_end = rng.normal(size=(3, 4)), rng.normal(size=(3, 4))
    jac = silhouette_jacobian(sil, d_start, d_end)
    h = 1e-6
    for k in range(4):
        plus = cone_silhouette(camera.position, start + h * d_start[:, k], end + h * d_end[:, k], 0.04, 0.04)
        minus = cone_silhouette(camera.position, start - h * d_start[:, k], end - h * d_end[:, k], 0.04, 0.04)
        np.testing.assert_allclose(jac[:, :, k], (plus.w - minus.w) / (2.0 * h), rtol=1e-5, atol=1e-7)
