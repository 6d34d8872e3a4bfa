"""The renderer: the arm appears where the camera projects the truth, shadows, determinism, the folder."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from armtrack.io.setup import load_setup
from armtrack.io.track_csv import read_table
from armtrack.synth.primitives import Ellipsoid, RoundCone, Sphere
from armtrack.synth.scene import SKIN, Look, drawn_look
from armtrack.synth.sequence import SynthOptions, make_sequence, rendered_in_parallel, write_sequence

SMALL = dict(width=160, height=120, background_frames=3, hold_s=0.2, seconds=1.0)


def test_round_cone_intersection_and_normal_match_brute_force() -> None:
    cone = RoundCone(np.array([0.0, 0, 0]), np.array([0.3, 0.1, 0]), 0.05, 0.03, 0)
    rng = np.random.default_rng(0)
    origin = np.array([0.1, 0.05, 1.0])
    dirs = np.array([0.05, 0.0, 0.0]) + rng.normal(0, 0.1, (400, 3)) * [1, 0.5, 0] - origin
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    t = cone.intersect(origin, dirs)
    hit = np.isfinite(t)
    assert 50 < hit.sum() < 400
    # signed distance of the round cone, brute force over the spheres along its axis
    s = np.linspace(0, 1, 2001)
    centres = cone.a + s[:, None] * (cone.b - cone.a)
    radii = cone.ra + s * (cone.rb - cone.ra)
    pts = origin + dirs[hit] * t[hit, None]
    sdf = (np.linalg.norm(pts[:, None] - centres[None], axis=2) - radii).min(axis=1)
    assert np.abs(sdf).max() < 2e-5
    normals = cone.normal_at(pts)
    outside = pts + 1e-3 * normals
    sdf_out = (np.linalg.norm(outside[:, None] - centres[None], axis=2) - radii).min(axis=1)
    np.testing.assert_allclose(sdf_out, 1e-3, atol=2e-5)
    for prim in (
        Sphere(np.zeros(3), 0.1, 0),
        Ellipsoid(np.zeros(3), np.eye(3), np.array([0.2, 0.1, 0.05]), 0),
    ):
        t = prim.intersect(np.array([0.0, 0.0, 1.0]), np.array([[0.0, 0.0, -1.0], [0.0, 0.6, -0.8]]))
        assert t[0] == pytest.approx(1.0 - {Sphere: 0.1, Ellipsoid: 0.05}[type(prim)], abs=1e-12)
        assert t[1] == np.inf


def test_arm_is_rendered_where_the_camera_projects_the_truth() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seed=0, noise=0.0, flicker=0.0, **SMALL))
    rd = seq.renderer
    cam = seq.setup.camera
    empty0 = seq.render(0)
    assert np.array_equal(empty0, seq.render(1))  # nothing moves in the empty room
    no_person = np.clip(rd.finish(rd.empty, np.random.default_rng(0)), 0, 255)
    assert np.array_equal(empty0, no_person)
    without_arm = rd.finish(rd.person, np.random.default_rng(0)).astype(int)
    checked = 0
    for i in (seq.motion_start_frame - 1, len(seq) - 1):
        img = seq.render(i).astype(int)
        tr = seq.truth
        fore_mid = 0.5 * (tr.elbow[i] + tr.wrist[i])
        upper_mid = 0.5 * tr.elbow[i]
        hand_mid = 0.5 * (tr.wrist[i] + tr.hand[i])
        uv, front = cam.project(np.stack([fore_mid, upper_mid, hand_mid]))
        assert front.all()
        for (x, y), skin in zip(np.round(uv).astype(int), (True, False, True), strict=True):
            if not (0 <= x < 160 and 0 <= y < 120):
                continue
            b, _, r = img[y, x]
            # the arm covers the body and room there; skin is red-dominant, the sleeve blue
            if skin:
                assert np.abs(img[y, x] - without_arm[y, x]).sum() > 40
            assert (r > b + 20) if skin else (b > r + 20)
            checked += 1
    assert checked >= 5
    # the person is absent in the empty frames and present later: many pixels change
    assert (np.abs(seq.render(seq.motion_start_frame).astype(int) - empty0).sum(axis=2) > 30).mean() > 0.1


def test_shadows_darken_the_room_and_never_brighten_it() -> None:
    opts = dict(motion="reach", seed=0, noise=0.0, flicker=0.0, **SMALL)
    on = make_sequence(SynthOptions(shadows=True, **opts))
    off = make_sequence(SynthOptions(shadows=False, **opts))
    i = on.motion_start_frame
    diff = on.render(i).astype(int) - off.render(i).astype(int)
    assert diff.max() <= 1
    assert (diff.sum(axis=2) < -60).sum() > 100  # a cast shadow of the person: over 100 px darker
    # the arm's own shadow moves with the arm
    a, b = on.renderer.radiance(on.poses(i)), on.renderer.radiance(on.poses(len(on) - 1))
    mask = np.abs(a - b).sum(axis=2) > 30
    assert mask.sum() > 50


def test_same_seed_same_pixels_and_noise_has_the_requested_size() -> None:
    a = make_sequence(SynthOptions(seed=7, **SMALL))
    b = make_sequence(SynthOptions(seed=7, **SMALL))
    c = make_sequence(SynthOptions(seed=8, **SMALL))
    i = a.motion_start_frame + 10
    assert np.array_equal(a.render(i), b.render(i))
    assert not np.array_equal(a.render(i), c.render(i))
    # empty frames differ by the noise only: std of the difference is sqrt(2) * 2 grey levels
    # (gain flicker adds a little on the bright wall)
    quiet = make_sequence(SynthOptions(seed=7, flicker=0.0, **SMALL))
    d = quiet.render(0).astype(float) - quiet.render(1).astype(float)
    assert 2.5 < d.std() < 3.2


def test_frames_rendered_in_parallel_are_those_rendered_in_order() -> None:
    # two worker processes, at most 3 frames ahead: every frame, in order, the same pixels
    opts = SynthOptions(seconds=0.2, width=160, height=120, background_frames=2)
    seq = make_sequence(opts)
    frames = list(rendered_in_parallel(seq, 2, ahead=3))
    assert len(frames) == len(seq) > 3
    for i, frame in enumerate(frames):
        assert np.array_equal(frame, seq.render(i)), i


def test_motion_blur_and_jpeg_options_change_the_frames() -> None:
    # two seconds, so that the reach is well under way at its fastest frame
    opts = {**SMALL, "seconds": 2.0}
    plain = make_sequence(SynthOptions(seed=0, noise=0.0, flicker=0.0, **opts))
    blur = make_sequence(SynthOptions(seed=0, noise=0.0, flicker=0.0, motion_blur=4, **opts))
    jpeg = make_sequence(SynthOptions(seed=0, noise=0.0, flicker=0.0, jpeg_quality=30, **opts))
    speeds = np.linalg.norm(np.diff(plain.truth.hand, axis=0), axis=1)
    i = int(np.argmax(speeds)) + 1
    assert len(blur.poses(i) or []) == 4
    assert np.abs(plain.render(i).astype(int) - blur.render(i).astype(int)).max() > 30
    d = np.abs(plain.render(i).astype(int) - jpeg.render(i).astype(int))
    assert 0.5 < d.mean() < 10


def test_written_folder_follows_formats(tmp_path: Path) -> None:
    seq = make_sequence(SynthOptions(motion="repeat", seed=0, **SMALL))
    out = write_sequence(seq, tmp_path / "seq", progress=False)
    n = len(seq)
    assert n == 3 + 6 + 30
    assert (out / "video.mp4").stat().st_size > 1000
    pngs = sorted((out / "frames").glob("*.png"))
    assert len(pngs) == n and pngs[0].name == "000000.png"
    assert np.array_equal(cv2.imread(str(pngs[5])), seq.render(5))
    cap = cv2.VideoCapture(str(out / "video.mp4"))
    count = 0
    while cap.read()[0]:
        count += 1
    cap.release()
    assert count == n
    setup = load_setup(out / "setup.toml")
    assert setup.start is not None and setup.start.frame == 3
    np.testing.assert_allclose(setup.start.hand, seq.truth.hand[3], atol=1e-9)
    assert setup.camera.width == 160 and setup.camera.fps == 30.0
    table = read_table(out / "truth.csv")
    assert len(table) == n
    np.testing.assert_array_equal(table.columns["frame"], np.arange(n))
    np.testing.assert_allclose(table.joint("hand"), seq.truth.hand, atol=1e-6)
    np.testing.assert_array_equal(table.columns["mark"], seq.truth.mark)


def test_the_other_arm_hangs_still_by_default_and_moves_when_asked() -> None:
    opts = dict(motion="reach", seed=0, noise=0.0, flicker=0.0, **{**SMALL, "seconds": 3.0})
    still = make_sequence(SynthOptions(**opts))
    moving = make_sequence(SynthOptions(other_arm="moving", **opts))
    assert all(p.other is None for p in still.poses(still.motion_start_frame) or [])
    cam = moving.setup.camera
    hands = []
    for i in (moving.motion_start_frame, len(moving) - 1):
        other = (moving.poses(i) or [])[0].other
        assert other is not None
        hand_mid = other.wrist + 0.085 * other.hand_dir
        uv, front = cam.project(hand_mid[None, :])
        x, y = np.round(uv[0]).astype(int)
        assert front[0] and 0 <= x < 160 and 0 <= y < 120
        b, _, r = moving.render(i).astype(int)[y, x]
        assert r > b + 20  # the other hand's skin is drawn where it is
        hands.append(hand_mid)
    # it has moved: the elbow bends and the arm sways (sines of 0.15-0.35 Hz over 3 s)
    assert np.linalg.norm(hands[1] - hands[0]) > 0.05
    # and it stays on its own side, clear of the torso (the other shoulder is 0.36 m to the left)
    t = np.linspace(0.0, 20.0, 400)
    assert moving.other_motion is not None
    states = moving.other_motion.states(t)
    assert (states.upper_dir[:, 1] > 0.1).all()
    assert (np.einsum("ij,ij->i", states.upper_dir, states.fore_dir) > np.cos(np.radians(85))).all()


def test_a_mocap_clip_moves_its_own_other_arm() -> None:
    bvh = (
        Path(__file__).resolve().parents[2]
        / ".."
        / "shared"
        / "data"
        / "mocap"
        / "cmu_13_29_jumping_jacks_twists.bvh"
    )
    seq = make_sequence(
        SynthOptions(
            motion="mocap",
            bvh=str(bvh),
            other_arm="moving",
            seconds=3.0,
            **{k: v for k, v in SMALL.items() if k != "seconds"},
        )
    )
    assert seq.other_motion is not None
    states = seq.other_motion.states(np.linspace(0.0, 3.0, 91))
    # jumping jacks: the other arm swings from the side to overhead too
    assert states.upper_dir[:, 2].min() < -0.7 and states.upper_dir[:, 2].max() > 0.3
    # on the body's left, as the tracked right arm's other
    assert np.median(states.upper_dir[:, 1]) > 0.2


def test_long_sleeves_cover_the_forearm_but_not_the_hand() -> None:
    opts = dict(motion="reach", seed=0, noise=0.0, flicker=0.0, **SMALL)
    bare = make_sequence(SynthOptions(**opts))
    long = make_sequence(SynthOptions(sleeves="long", **opts))
    i = len(long) - 1
    tr = long.truth
    uv, _ = long.setup.camera.project(
        np.stack([0.5 * (tr.elbow[i] + tr.wrist[i]), 0.5 * (tr.wrist[i] + tr.hand[i])])
    )
    (xf, yf), (xh, yh) = np.round(uv).astype(int)
    assert 0 <= xf < 160 and 0 <= yf < 120 and 0 <= xh < 160 and 0 <= yh < 120
    for seq, sleeve in ((bare, False), (long, True)):
        img = seq.render(i).astype(int)
        b, _, r = img[yf, xf]
        assert (b > r + 20) if sleeve else (r > b + 20)  # the sleeve is the shirt's blue
        b, _, r = img[yh, xh]
        assert r > b + 20  # the hand stays bare


def test_a_drawn_look_recolours_the_person_and_the_room_and_the_default_is_the_old_scene() -> None:
    assert drawn_look(0) == Look()
    assert drawn_look(3) == drawn_look(3) and drawn_look(3) != drawn_look(4)
    for seed in range(1, 30):
        look = drawn_look(seed)
        colours = np.array([*look.albedo_bgr, look.back_wall, look.side_wall, look.floor])
        assert colours.shape == (9, 3) and colours.min() >= 0.0 and colours.max() <= 1.0
        assert 0.0 < look.lighting.ambient < 1.0 and look.lighting.diffuse > 0.3
    opts = dict(motion="reach", seed=0, noise=0.0, flicker=0.0, **SMALL)
    default, again, other = (make_sequence(SynthOptions(look=k, **opts)) for k in (0, 0, 5))
    assert np.array_equal(default.render(0), again.render(0))
    # the empty room is another colour
    assert np.abs(default.render(0).astype(int) - other.render(0).astype(int)).mean() > 10
    # the hand, where the camera projects it, has the look's skin colour (white light keeps the ratios)
    i = len(other) - 1
    uv, _ = other.setup.camera.project(0.5 * (other.truth.wrist[i] + other.truth.hand[i])[None])
    x, y = np.round(uv[0]).astype(int)
    for seq, look in ((default, Look()), (other, drawn_look(5))):
        b, g, r = seq.render(i)[y, x].astype(float)
        skin_b, skin_g, skin_r = look.albedo_bgr[SKIN]
        assert abs(b / r - skin_b / skin_r) < 0.1 and abs(g / r - skin_g / skin_r) < 0.1
    assert abs(drawn_look(5).albedo_bgr[SKIN][0] / drawn_look(5).albedo_bgr[SKIN][2] - 0.42 / 0.82) > 0.02


def test_a_drawn_looks_ambient_light_has_its_own_colour_so_shadows_shift_in_chroma() -> None:
    """A shadow is lit by the ambient light alone: where that is bluer than the lamp (look 1),
    the cast shadows' blue-to-red ratio rises over the lit wall's; in the default look it stays."""
    tints = np.array([drawn_look(seed).lighting.ambient_bgr for seed in range(1, 30)])
    assert np.abs(tints - 1.0).max() <= 0.08 and np.abs(tints - 1.0).max(axis=1).min() > 0.0
    assert drawn_look(1).lighting.ambient_bgr[0] > 1.05 > 1.0 > 0.95 > drawn_look(1).lighting.ambient_bgr[2]
    opts = dict(motion="reach", seed=0, noise=0.0, flicker=0.0, width=320, height=240, background_frames=3)
    opts.update(hold_s=0.2, seconds=1.0)
    for look, shift in ((0, False), (1, True)):
        on, off = (make_sequence(SynthOptions(look=look, shadows=s, **opts)) for s in (True, False))
        i = on.motion_start_frame
        a, b = on.render(i).astype(float), off.render(i).astype(float)
        shadow = (b.sum(axis=2) - a.sum(axis=2) > 60) & (a.min(axis=2) > 20)
        assert shadow.sum() > 100
        ratio = np.median((a[shadow, 0] / a[shadow, 2]) / (b[shadow, 0] / b[shadow, 2]))
        assert ratio > 1.03 if shift else abs(ratio - 1.0) < 0.01


def test_exposure_and_white_balance_drift_once_the_person_is_in_view() -> None:
    small = dict(SMALL, seconds=3.0)
    opts = SynthOptions(seed=7, flicker=0.0, noise=0.0, exposure_drift=0.2, white_balance_drift=0.06, **small)
    seq = make_sequence(opts)
    plain = make_sequence(replace(opts, exposure_drift=0.0, white_balance_drift=0.0))
    n_bg = seq.n_background
    assert seq.camera_gains(0) == seq.camera_gains(n_bg) == (1.0, 1.0, 1.0)
    assert np.array_equal(seq.render(0), plain.render(0))
    late = n_bg + int(2 * opts.fps)
    b, g, r = seq.camera_gains(late)  # type: ignore[misc]
    assert 1.14 < g <= 1.2 and r / g - 1 == pytest.approx(1 - b / g) and 0.04 < r / g - 1 <= 0.06
    # a corner of the room, the same pixels as in the plain sequence but for the gains
    ratio = seq.render(late)[:20, :20].astype(float).mean(axis=(0, 1)) / plain.render(late)[:20, :20].mean(
        axis=(0, 1)
    )
    np.testing.assert_allclose(ratio, (b, g, r), rtol=0.01)
