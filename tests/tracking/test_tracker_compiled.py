"""The tracker's compiled per-point tests against their array formulations, to the bit."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from armtrack.estimation.dynamics import BIAS_FORE, BIAS_UPPER, N_ANGLES, N_STATE
from armtrack.estimation.measurements import Measurements
from armtrack.tracking.tracker import (
    _BodyLevel,
    _bounds,
    _leave_out_ambiguous,
    _point_agreement,
    _sample_rows,
)
from armtrack.vision.sampling import PyramidLevel, sample


def _random_measurements(rng: np.random.Generator, n: int = 25, s: int = 4) -> Measurements:
    m = n * s
    valid = rng.random(m) < 0.8
    return Measurements(
        uv_px=rng.uniform(0, 120, (m, 2)),
        residual=np.where(valid, rng.normal(0, 0.3, m), 0.0),
        jacobian=rng.normal(size=(m, 4)),
        d_expected_d_bias=rng.normal(size=m),
        expected=rng.random(m),
        measured=np.where(rng.random(m) < 0.3, 0.9 + 0.1 * rng.random(m), rng.random(m)),
        informative=valid & (rng.random(m) < 0.7),
        valid=valid,
        contour_index=np.repeat(np.arange(n), s),
        hidden=rng.random(n) < 0.2,
    )


def _agreement_reference(meas: Measurements) -> tuple[np.ndarray, np.ndarray]:
    n = int(meas.contour_index.max()) + 1
    idx = meas.contour_index
    valid_count = np.bincount(idx, weights=meas.valid.astype(float), minlength=n)
    abs_res = np.bincount(idx, weights=np.abs(meas.residual) * meas.valid, minlength=n)
    flat_fg = np.bincount(idx, weights=((meas.measured > 0.85) & meas.valid).astype(float), minlength=n)
    informative = np.bincount(idx, weights=meas.informative.astype(float), minlength=n)
    has = valid_count > 0
    mean_res = np.where(has, abs_res / np.maximum(valid_count, 1.0), np.inf)
    judged = has & (flat_fg < valid_count) & ~meas.hidden[:n]  # a hidden point is not judged
    return judged, judged & (mean_res < 0.25) & (informative >= 2)


def _leave_out_reference(meas: Measurements, body: _BodyLevel, upper_points: np.ndarray) -> Measurements:
    bad = np.zeros(len(meas.residual), dtype=bool)
    upper_sample = upper_points[meas.contour_index]
    u, v = meas.uv_px[:, 0], meas.uv_px[:, 1]
    for limb, mine in zip(body.limbs, (upper_sample, ~upper_sample), strict=True):
        if limb is None:
            continue
        level, (x0, y0, x1, y1) = limb
        near = mine & (u >= x0) & (u <= x1) & (v >= y0) & (v <= y1)
        if near.any():
            value, _, _ = sample(level, meas.uv_px[near])
            bad[near] = value > 0.25
    keep = ~bad
    return replace(
        meas,
        residual=np.where(keep, meas.residual, 0.0),
        jacobian=np.where(keep[:, None], meas.jacobian, 0.0),
        d_expected_d_bias=np.where(keep, meas.d_expected_d_bias, 0.0),
        informative=meas.informative & keep,
        valid=meas.valid & keep,
    )


def test_point_agreement_is_the_array_formulation() -> None:
    rng = np.random.default_rng(11)
    agreeing = 0
    for _ in range(50):
        meas = _random_measurements(rng)
        want, got = _agreement_reference(meas), _point_agreement(meas)
        assert all(a.tobytes() == b.tobytes() and a.dtype == b.dtype for a, b in zip(want, got, strict=True))
        agreeing += int(got[1].sum())
    assert agreeing > 50


def test_leave_out_ambiguous_is_the_array_formulation() -> None:
    rng = np.random.default_rng(12)
    left_out = 0
    for factor in (1, 2):
        for trial in range(30):
            masks = []
            for _ in range(2):
                m = np.zeros((120, 120), np.uint8)
                cv2.circle(m, (int(rng.integers(20, 100)), int(rng.integers(20, 100))), 25, 1, -1)
                masks.append(m if trial % 5 else np.zeros_like(m))
            body = _BodyLevel(tuple(masks), PyramidLevel(factor))
            meas = _random_measurements(rng)
            upper_points = np.arange(25) < 12
            want = _leave_out_reference(meas, body, upper_points)
            got = _leave_out_ambiguous(meas, body, upper_points)
            for name in Measurements.__dataclass_fields__:
                assert getattr(want, name).tobytes() == getattr(got, name).tobytes(), name
            left_out += int((meas.valid & ~got.valid).sum())
    assert left_out > 100


def test_sample_rows_are_the_array_formulation() -> None:
    rng = np.random.default_rng(13)
    for _ in range(20):
        meas = _random_measurements(rng)
        n = 25
        upper_points = np.arange(n) < 12
        cf, htw, rs, sv = 2.0 / 4, 0.3, 2.5, 0.15
        # as _level_update wrote it before the kernel
        h = np.zeros((len(meas.residual), N_STATE))
        h[:, :N_ANGLES] = meas.jacobian
        upper_sample = upper_points[meas.contour_index]
        h[:, BIAS_UPPER] = np.where(upper_sample, -meas.d_expected_d_bias, 0.0)
        h[:, BIAS_FORE] = np.where(upper_sample, 0.0, -meas.d_expected_d_bias)
        point_weight = np.full(n, cf)
        point_weight[-1] *= htw
        scaled = meas.residual / (rs * sv)
        weights = np.where(meas.informative, 1.0 / (sv**2 * (1.0 + scaled * scaled)), 0.0)
        weights = weights * point_weight[meas.contour_index]
        got_h, got_w, got_r = _sample_rows(
            meas.jacobian,
            meas.d_expected_d_bias,
            meas.residual,
            meas.informative,
            meas.contour_index,
            upper_points,
            cf,
            htw,
            rs * sv,
            sv**2,
            0.0,
            N_STATE,
            BIAS_UPPER,
            BIAS_FORE,
        )
        assert got_h.tobytes() == h.tobytes() and got_w.tobytes() == weights.tobytes()
        assert (weights > 0).any() and (weights == 0).any()
        assert got_r.tobytes() == meas.residual.tobytes()


def test_sample_rows_marginalise_each_stations_widening_exactly() -> None:
    # the rows with each station's widening eliminated give the posterior of the joint problem
    # with one more state per station (the widening, prior variance width_var, entering each
    # sample of the station's two facing points as the limb bias does)
    rng = np.random.default_rng(15)
    k = 6
    n_points = 4 * k + 1
    index = np.repeat(np.arange(n_points), 4)
    m = len(index)
    jac, d_bias = rng.normal(size=(m, N_ANGLES)), rng.uniform(0.05, 1.0, m)
    residual, informative = rng.normal(0.0, 0.1, m), rng.random(m) > 0.2
    upper_points = np.arange(n_points) < 2 * k
    width_var = 1.7
    args = (jac, d_bias, residual, informative, index, upper_points, 0.5, 0.3, 0.4, 0.02)
    h0, w0, r0 = _sample_rows(*args, 0.0, N_STATE, BIAS_UPPER, BIAS_FORE)
    h1, w1, r1 = _sample_rows(*args, width_var, N_STATE, BIAS_UPPER, BIAS_FORE)
    station = np.where(index < 4 * k, (index // (2 * k)) * k + index % k, -1)
    h_joint = np.hstack([h0, np.zeros((m, 2 * k))])
    edge = station >= 0
    h_joint[np.nonzero(edge)[0], N_STATE + station[edge]] = d_bias[edge]
    prior = np.diag(rng.uniform(0.5, 2.0, N_STATE))
    prior_joint = np.zeros((N_STATE + 2 * k,) * 2)
    prior_joint[:N_STATE, :N_STATE] = prior
    prior_joint[N_STATE:, N_STATE:] = np.eye(2 * k) * width_var
    info_joint = np.linalg.inv(prior_joint) + h_joint.T @ (w0[:, None] * h_joint)
    info = np.linalg.inv(prior) + h1.T @ (w1[:, None] * h1)
    np.testing.assert_allclose(np.linalg.inv(info), np.linalg.inv(info_joint)[:N_STATE, :N_STATE], atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.solve(info, h1.T @ (w1 * r1)),
        np.linalg.solve(info_joint, h_joint.T @ (w0 * r0))[:N_STATE],
        atol=1e-12,
    )
    # the hand tip stands alone, and the update moves otherwise than without the widening
    tip = index == n_points - 1
    assert np.array_equal(h1[tip], h0[tip]) and np.array_equal(r1[tip], r0[tip])
    assert np.abs(h1 - h0).max() > 0.01


def test_bounds_are_numpys_min_and_max() -> None:
    rng = np.random.default_rng(14)
    for _ in range(50):
        uv = rng.normal(100, 50, (25, 2))
        valid = rng.random(25) < 0.7
        valid[0] = True
        extra = rng.normal(100, 80, (int(rng.integers(0, 3)), 2))
        pts = np.vstack([uv[valid], extra])
        want = (pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max())
        assert _bounds(uv, valid, extra) == want
    uv[3, 1] = np.nan
    valid[3] = True
    assert np.isnan(_bounds(uv, valid, np.zeros((0, 2)))).all()
    # an invalid point's NaN does not count
    valid[3] = False
    assert not np.isnan(_bounds(uv, valid, np.zeros((0, 2)))).any()
