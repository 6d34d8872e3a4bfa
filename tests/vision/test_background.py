"""The background model against known statistics, and the foreground it gives."""

from dataclasses import replace

import numpy as np
import pytest

from armtrack.vision.background import BackgroundLearner, BackgroundOptions, foreground_mask
from armtrack.vision.sampling import PyramidLevel, blur_level, effective_sigma, sample


def _frames(rng, n=40, shape=(60, 80), level=120, noise=3.0):
    base = np.full(shape + (3,), level, dtype=float)
    base[:, :, 2] += np.linspace(0, 60, shape[1])  # a colour ramp across the scene
    return base, [np.clip(base + rng.normal(0, noise, base.shape), 0, 255).astype(np.uint8) for _ in range(n)]


def test_learned_statistics_match_the_frames():
    import cv2

    rng = np.random.default_rng(0)
    _, frames = _frames(rng)
    learner = BackgroundLearner()
    for f in frames:
        learner.add(f)
    model = learner.model(BackgroundOptions(min_sigma_luma=0.0, min_sigma_chroma=0.0))
    ycc = np.stack([cv2.cvtColor(f, cv2.COLOR_BGR2YCrCb).astype(float) for f in frames])
    np.testing.assert_allclose(model.mean, ycc.mean(axis=0), atol=1e-3)
    np.testing.assert_allclose(model.sigma, ycc.std(axis=0, ddof=1), atol=1e-3)
    assert model.frames == 40


def test_zero_variance_is_floored():
    frame = np.full((20, 30, 3), 100, np.uint8)
    learner = BackgroundLearner()
    for _ in range(5):
        learner.add(frame)
    model = learner.model(BackgroundOptions(min_sigma_luma=2.5, min_sigma_chroma=1.5))
    assert model.sigma[..., 0].min() == pytest.approx(2.5)
    assert model.sigma[..., 1:].min() == pytest.approx(1.5)
    # a flicker of 3 grey levels is not foreground
    mask, _ = foreground_mask(model, frame + 3)
    assert mask.sum() == 0


def test_thresholds_in_standard_deviations():
    rng = np.random.default_rng(1)
    base, frames = _frames(rng, noise=4.0)
    learner = BackgroundLearner()
    for f in frames:
        learner.add(f)
    opts = BackgroundOptions(t_luma=3.0, t_chroma=3.0, gain_compensation=False, shadow_suppression=False)
    model = learner.model(opts)
    # a square brighter by 40 grey levels (10 sigma) is foreground; noise alone is almost never
    test = np.clip(base + rng.normal(0, 4.0, base.shape), 0, 255)
    test[20:40, 30:50] += 40
    mask, _ = foreground_mask(model, test.astype(np.uint8))
    assert mask[20:40, 30:50].mean() > 0.99
    outside = np.ones(mask.shape, bool)
    outside[20:40, 30:50] = False
    assert mask[outside].mean() < 0.02


def test_gain_change_is_compensated_and_shadow_suppressed():
    rng = np.random.default_rng(2)
    base, frames = _frames(rng, noise=2.0)
    learner = BackgroundLearner()
    for f in frames:
        learner.add(f)
    model = learner.model(BackgroundOptions())
    brighter = np.clip(base * 1.15, 0, 255).astype(np.uint8)  # auto exposure: +15 %
    mask, gain = foreground_mask(model, brighter)
    assert gain == pytest.approx(1.15, abs=0.02)
    assert mask.mean() < 0.01
    shadowed = base.copy()
    shadowed[10:30, 10:40] *= 0.6  # a shadow: darker, same chromaticity
    shadowed[40:55, 50:70] = (30, 160, 40)  # a green object: foreground
    mask, _ = foreground_mask(model, shadowed.astype(np.uint8))
    assert mask[10:30, 10:40].mean() < 0.05
    assert mask[40:55, 50:70].mean() > 0.95
    no_shadow = learner.model(BackgroundOptions(shadow_suppression=False))
    mask2, _ = foreground_mask(no_shadow, shadowed.astype(np.uint8))
    assert mask2[10:30, 10:40].mean() > 0.95


def test_roi_mask_equals_full_mask_cropped():
    rng = np.random.default_rng(3)
    base, frames = _frames(rng)
    learner = BackgroundLearner()
    for f in frames:
        learner.add(f)
    model = learner.model()
    test = base.copy()
    test[15:35, 20:45] = (200, 40, 40)
    img = test.astype(np.uint8)
    full, _ = foreground_mask(model, img)
    part, _ = foreground_mask(model, img, roi=(10, 5, 60, 50))
    np.testing.assert_array_equal(part, full[5:50, 10:60])


def test_blurred_edge_profile_and_gradient():
    """A vertical step blurred at sigma 1.66 px: value 0.5 and slope 1/(sigma sqrt(2 pi)) on the edge."""
    mask = np.zeros((40, 80), np.uint8)
    mask[:, 40:] = 1  # edge between pixel centres 39 and 40, at x = 39.5
    for factor in (1, 2):
        level = blur_level(mask, PyramidLevel(factor))
        uv = np.array([[39.5, 20.0], [39.5 + 3 * level.sigma_px, 20.0]])
        value, grad, inside = sample(level, uv)
        assert inside.all()
        assert value[0] == pytest.approx(0.5, abs=0.01)
        slope = 1.0 / (effective_sigma(factor) * np.sqrt(2 * np.pi))
        assert grad[0, 0] == pytest.approx(slope, rel=0.06)
        assert abs(grad[0, 1]) < 1e-6
        assert value[1] > 0.99


def _ycc_frame(ycc: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    import cv2

    noisy = np.clip(ycc + rng.normal(0, noise, ycc.shape), 0, 255).astype(np.uint8)
    return np.asarray(cv2.cvtColor(noisy, cv2.COLOR_YCrCb2BGR))


@pytest.mark.parametrize("window, arm_kept", [(1, False), (5, True)])
def test_noisy_camera_shadow_test_averages_over_a_window(window: int, arm_kept: bool) -> None:
    """With chroma noise of 6 grey levels, a patch whose chroma departs from the shaded
    background by 16 levels passes the per-pixel shadow test (tolerance 4 sigma plus 4 % of its
    luminance, 28 levels) and is eaten; averaged over 5x5 pixels (4 sigma / 5 plus 4 %, 9 levels)
    it stays foreground. A real shadow is suppressed either way."""
    rng = np.random.default_rng(5)
    scene = np.zeros((60, 120, 3))
    scene[...] = (160.0, 140.0, 120.0)  # Y, Cr, Cb: chroma offsets +12, -8 from neutral
    learner = BackgroundLearner()
    for _ in range(40):
        learner.add(_ycc_frame(scene, rng, 6.0))
    model = learner.model(BackgroundOptions(gain_compensation=False, shadow_window_px=window))
    frame = scene.copy()
    ratio = 0.6
    frame[10:50, 10:50] = (160.0 * ratio, 128 + 12 * ratio, 128 - 8 * ratio)  # a shadow
    frame[10:50, 70:110] = (160.0 * ratio, 128 + 12 * ratio + 16.0, 128 - 8 * ratio)  # an arm
    mask, _ = foreground_mask(model, _ycc_frame(frame, rng, 6.0))
    inner_shadow = mask[14:46, 14:46].mean()
    inner_arm = mask[14:46, 74:106].mean()
    assert inner_shadow < 0.05
    if arm_kept:
        assert inner_arm > 0.95
        # the mean is over shadow candidates only: the patch's edge beside the plain
        # background is not diluted (a plain mean left 0.1 of the first column)
        assert mask[14:46, 70].mean() > 0.9 and mask[14:46, 109].mean() > 0.9
    else:
        assert inner_arm < 0.5


def test_shadow_window_must_be_odd() -> None:
    for bad in (0, 4):
        with pytest.raises(ValueError, match="odd"):
            BackgroundOptions(shadow_window_px=bad)


#: The shadow test until the nineteenth session: averaged only where the camera is noisy, with a
#: fixed tolerance of 6 levels on top of the noise's.
NOISY_ONLY = dict(shadow_average="noisy", shadow_chroma_tol=6.0, shadow_chroma_rel=0.0)


def test_clean_camera_shadow_test_is_per_pixel_where_only_noisy_pixels_are_averaged() -> None:
    """At the chroma's noise floor nothing is averaged: the window changes no pixel."""
    rng = np.random.default_rng(6)
    base, frames = _frames(rng, noise=1.0)
    test = base.copy()
    test[10:40, 10:40] *= 0.6  # a shadow
    test[30:50, 40:70] = (60.0, 200.0, 90.0)  # something else
    frame = np.clip(test + rng.normal(0, 1.0, test.shape), 0, 255).astype(np.uint8)
    masks = []
    for window in (1, 5):
        learner = BackgroundLearner()
        for f in frames:
            learner.add(f)
        model = learner.model(BackgroundOptions(shadow_window_px=window, **NOISY_ONLY))
        assert model._shadow_averaged is None
        masks.append(foreground_mask(model, frame)[0])
    assert masks[0][30:50, 40:70].mean() > 0.95 and masks[0][12:28, 12:38].mean() < 0.05
    np.testing.assert_array_equal(masks[0], masks[1])


def test_a_stray_noisy_pixel_does_not_switch_averaging_on() -> None:
    rng = np.random.default_rng(7)
    base, frames = _frames(rng, noise=1.0)
    learner = BackgroundLearner()
    for f in frames:
        g = f.copy()
        g[30, 40] = rng.integers(0, 255, 3)  # one flickering pixel
        learner.add(g)
    assert learner.model(BackgroundOptions(shadow_window_px=5, **NOISY_ONLY))._shadow_averaged is None
    # a noisy region does
    learner = BackgroundLearner()
    for f in frames:
        g = f.copy()
        g[10:30, 10:30] = np.clip(g[10:30, 10:30] + rng.normal(0, 8.0, (20, 20, 3)), 0, 255)
        learner.add(g)
    averaged = learner.model(BackgroundOptions(shadow_window_px=5, **NOISY_ONLY))._shadow_averaged
    assert averaged is not None and averaged[12:28, 12:28].all() and not averaged[40:, 50:].any()


def test_a_dark_sleeve_is_kept_by_the_averaged_relative_test_and_a_tinted_shadow_is_not() -> None:
    """A warm grey wall (Y 170) with a shadow (ratio 0.55) whose chroma the ambient light's tint
    shifts by 2 % of its luminance, and a dark sleeve (Y 70, ratio 0.41) whose chroma departs
    from the shaded wall's by 7 levels. A fixed tolerance of 6 + 4 sigma per pixel takes the
    sleeve for shadow; averaged over 5x5 pixels with a tolerance of 4 % of the pixel's
    luminance (4 sigma / 5 for the noise; the defaults) it stays foreground, and the shadow is
    still one."""
    rng = np.random.default_rng(8)
    scene = np.zeros((60, 120, 3))
    scene[...] = (170.0, 134.0, 124.0)  # Y, Cr, Cb: chroma offsets +6, -4
    frames = [_ycc_frame(scene, rng, 1.5) for _ in range(40)]
    frame = scene.copy()
    q = 0.55
    frame[10:50, 10:50] = (170.0 * q, 128 + 6 * q, 128 - 4 * q + 0.02 * 170.0 * q)  # the shadow
    q = 70.0 / 170.0
    frame[10:50, 70:110] = (70.0, 128 + 6 * q, 128 - 4 * q + 7.0)  # the sleeve
    image = _ycc_frame(frame, rng, 1.5)
    fixed = BackgroundOptions(gain_compensation=False, **NOISY_ONLY)
    relative = BackgroundOptions(gain_compensation=False)
    defaults = (relative.shadow_chroma_tol, relative.shadow_chroma_rel, relative.shadow_average)
    assert defaults == (0.0, 0.04, "always")
    masks = {}
    for name, options in (("fixed", fixed), ("relative", relative)):
        learner = BackgroundLearner()
        for f in frames:
            learner.add(f)
        masks[name] = foreground_mask(learner.model(options), image)[0]
    for mask in masks.values():
        assert mask[14:46, 14:46].mean() < 0.05  # the shadow is background either way
    assert masks["fixed"][14:46, 74:106].mean() < 0.2
    assert masks["relative"][14:46, 74:106].mean() > 0.95
    # the mean is over the shadow candidates only: the sleeve's edge keeps its full departure
    assert masks["relative"][14:46, 70].mean() > 0.9


def _learned(frames, options=None):
    learner = BackgroundLearner()
    for f in frames:
        learner.add(f)
    return learner.model(options or BackgroundOptions())


def _frozen_chroma_frames(rng, n=40, shape=(60, 80)):
    """Frames whose luminance flickers while their chroma stays put, as a codec leaves them:
    the noise added along the grey axis (equal in B, G and R) moves Y alone."""
    base = np.full(shape + (3,), 110.0)
    base[:, :, 2] += 50.0  # a reddish wall
    out = []
    for _ in range(n):
        grey = np.round(rng.normal(0, 2.0, shape))[..., None]
        out.append(np.clip(base + grey, 0, 255).astype(np.uint8))
    return out


def test_frozen_chroma_share_tells_a_compressed_stream_from_a_camera():
    from armtrack.vision.background import frozen_chroma_share

    rng = np.random.default_rng(3)
    _, noisy = _frames(rng)
    frozen = _frozen_chroma_frames(rng)
    for frames, low, high in ((noisy, 0.0, 0.01), (frozen, 0.9, 1.0)):
        learner = BackgroundLearner()
        for f in frames:
            learner.add(f)
        share = frozen_chroma_share(learner._mean, learner._m2 / (learner.count - 1))
        assert low <= share <= high
    # a still picture (nothing varies) says nothing
    still = np.full((20, 30, 3), 100.0)
    assert frozen_chroma_share(still, np.zeros_like(still)) == 0.0


def test_compressed_chroma_raises_the_chroma_floor_and_nothing_else():
    rng = np.random.default_rng(4)
    _, noisy = _frames(rng)
    frozen = _frozen_chroma_frames(rng)
    camera = _learned(noisy)
    assert not camera.chroma_compressed
    assert camera.sigma[..., 1:].min() < 3.0  # the camera's own spread, below the compressed floor
    stream = _learned(frozen)
    assert stream.chroma_compressed
    assert stream.sigma[..., 1:].min() == pytest.approx(3.0)
    # the luminance's floor and spread are as without the detection
    plain = _learned(frozen, BackgroundOptions(compressed="no"))
    assert not plain.chroma_compressed
    assert plain.sigma[..., 1:].min() == pytest.approx(1.5)
    np.testing.assert_array_equal(stream.sigma[..., 0], plain.sigma[..., 0])
    # too few learning frames say nothing of it, unless the user says so
    assert not _learned(frozen[:5]).chroma_compressed
    assert _learned(frozen[:5], BackgroundOptions(compressed="yes")).chroma_compressed
    assert _learned(noisy, BackgroundOptions(compressed="yes")).sigma[..., 1:].min() == pytest.approx(3.0)
    for bad in ({"compressed": "maybe"}, {"compressed_min_sigma_chroma": 0.0}, {"chroma_frozen_share": 1.0}):
        with pytest.raises(ValueError, match="compressed|frozen"):
            BackgroundOptions(**bad)


def test_compressed_floor_clears_a_codecs_chroma_shift_but_not_a_colour():
    rng = np.random.default_rng(5)
    frozen = _frozen_chroma_frames(rng)
    opts = BackgroundOptions(gain_compensation=False, shadow_suppression=False)
    test = frozen[0].astype(float)
    # a block's chroma shifted as a codec's re-coding shifts it (B up, R down: Cb and Cr about 8
    # levels), and a square of another colour of the same brightness
    test[10:20, 10:20, 0] += 16
    test[10:20, 10:20, 2] -= 10
    test[30:50, 40:60, 0] += 60
    test[30:50, 40:60, 2] -= 35
    frame = np.clip(test, 0, 255).astype(np.uint8)
    # the shifted block is background with the compressed floor, foreground without it
    for options, kept in ((opts, 0.0), (replace(opts, compressed="no"), 1.0)):
        mask, _ = foreground_mask(_learned(frozen, options), frame)
        assert mask[10:20, 10:20].mean() == pytest.approx(kept)
        assert mask[30:50, 40:60].mean() == 1.0


def test_white_balance_and_exposure_are_undone_per_channel():
    """Auto white balance warms the frame (red up, blue down) and auto exposure brightens it once
    the person is in view: each channel's gain is estimated off the background around the person
    and undone, where one gain, the luminance's, leaves much of the empty scene foreground."""
    import cv2

    from armtrack.vision.background import classify, estimate_gain

    rng = np.random.default_rng(4)
    base, frames = _frames(rng, noise=2.0)
    base[:, :, 0] += np.linspace(50, 0, base.shape[0])[:, None]  # and a blue ramp down the scene
    frames = [np.clip(base + rng.normal(0, 2.0, base.shape), 0, 255).astype(np.uint8) for _ in range(40)]
    model = _learned(frames)
    # the background's colours as the frames had them (its mean is of Y, Cr, Cb)
    grid = model._grid
    np.testing.assert_allclose(
        model._grid_bgr, np.mean([f[grid[:, 0], grid[:, 1]] for f in frames], axis=0), atol=0.6
    )
    # auto exposure alone: the three alike, to a few tenths of a per cent
    brighter = np.clip(base * 1.1 + rng.normal(0, 2.0, base.shape), 0, 255).astype(np.uint8)
    np.testing.assert_allclose(classify(model, brighter).gains, 1.1, atol=0.003)
    # a flicker of 2 %: one gain, the luminance's, undone on it alone (the chroma would move by
    # less than the rounding of its 8 bits)
    flicker = np.clip(base * 1.02 + rng.normal(0, 2.0, base.shape), 0, 255).astype(np.uint8)
    quiet = classify(model, flicker)
    assert quiet.gains.tolist() == [estimate_gain(model, flicker)] * 3
    assert quiet.gain == pytest.approx(1.02, abs=0.003)
    assert np.array_equal(quiet.ycc[..., 1:], cv2.cvtColor(flicker, cv2.COLOR_BGR2YCrCb)[..., 1:])
    gains = np.array([1.1 * 0.93, 1.1, 1.1 * 1.07])  # B, G, R
    shifted = base * gains + rng.normal(0, 2.0, base.shape)
    shifted[15:35, 20:50] = (40, 70, 190)  # the person, in front of an eighth of the scene
    frame = np.clip(shifted, 0, 255).astype(np.uint8)
    person = np.zeros(base.shape[:2], bool)
    person[15:35, 20:50] = True

    fg = classify(model, frame)
    np.testing.assert_allclose(fg.gains, gains, atol=0.005)
    assert fg.gain == pytest.approx(float(gains @ [0.114, 0.587, 0.299]), abs=0.01)
    assert fg.mask[~person].mean() < 0.01
    assert fg.mask[person].mean() > 0.95

    one = classify(_learned(frames, BackgroundOptions(white_balance=False)), frame)
    assert one.gains == pytest.approx([one.gain] * 3)
    assert one.mask[~person].mean() > 0.2


def test_moved_while_learning_finds_a_moving_arm_not_noise_flicker_or_a_codec():
    from armtrack.synth.sequence import SynthOptions, make_sequence

    def moved(frames):
        return _learned(frames).moved  # moved_while_learning, as the model is built

    small = {"width": 320, "height": 240, "hfov_deg": 65.0, "seconds": 3.0, "motion": "reach"}
    # the empty scene under a gain flicker of 5 % a frame with sensor noise of 6 grey levels, and
    # under JPEG at quality 40: nothing moved (a still scene's spread stays below about 12)
    for kw in ({"flicker": 0.05, "noise": 6.0}, {"jpeg_quality": 40}):
        seq = make_sequence(SynthOptions(**small, **kw))
        assert moved([seq.render(i) for i in range(seq.setup.background_frames)]) is None
    # the person in view, the arm moving at natural speed: a few per cent of the picture, where
    # the arm passed
    seq = make_sequence(SynthOptions(**small))
    start = seq.setup.background_frames + 20
    where = moved([seq.render(i) for i in range(start, start + 40)])
    assert where is not None and 0.01 < where.mean() < 0.1
    hand_uv = seq.setup.camera.project(seq.truth.hand[start : start + 40])[0]
    near = [where[max(int(v) - 6, 0) : int(v) + 7, max(int(u) - 6, 0) : int(u) + 7] for u, v in hand_uv]
    inside = [n.any() for n in near]
    assert np.mean(inside) > 0.8
    # the camera's exposure settling, 30 % darker at first: the brighter third of the picture or
    # more (38 %; a dark pixel's change stays below the luminance's threshold)
    empty = [seq.render(i) for i in range(20)]
    ramp = [np.clip(f * (0.7 + 0.3 * min(i / 10, 1.0)), 0, 255).astype(np.uint8) for i, f in enumerate(empty)]
    where = moved(ramp)
    assert where is not None and where.mean() > 0.3
