"""The evaluation figures on a synthetic sequence with known errors."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from eval_seq import FPS, HOLD, MARKS_WORLD, ROUNDS, START, Seq

from armtrack.errors import UserError
from armtrack.eval.metrics import EvalOptions, align, evaluate, score
from armtrack.eval.report import format_table, to_json
from armtrack.io.setup import load_setup
from armtrack.io.track_csv import read_table


def _evaluate(seq: Seq, track_path, options: EvalOptions | None = None):
    setup = load_setup(seq.dir / "setup.toml")
    return evaluate(read_table(seq.dir / "truth.csv"), read_table(track_path), setup, options=options)


def _hold_index(seq: Seq) -> np.ndarray:
    """Index of each frame within its hold (-1 while moving)."""
    out = np.full(len(seq.frame), -1)
    k = 0
    for i in range(len(seq.frame)):
        k = k + 1 if i > 0 and seq.mark[i] >= 0 and seq.mark[i] == seq.mark[i - 1] else 0
        out[i] = k if seq.mark[i] >= 0 else -1
    return out


def test_truth_against_itself_is_zero_error(seq: Seq, tmp_path):
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", seq.hand))
    n = len(seq.frame) - START
    assert ev.n_frames == n
    assert ev.fps == FPS
    assert ev.duration_s == pytest.approx(n / FPS)
    for v in (ev.hand_rms_m, ev.hand_max_m, ev.elbow_rms_m, ev.elbow_max_m, ev.los_max_pct, ev.los_p95_pct):
        assert v == 0.0
    assert ev.tracked_share == 1.0
    assert ev.status_tracking_share == 1.0 and ev.status_lost_share == 0.0
    assert ev.time_to_first_loss_s is None and ev.loss_episodes == 0 and ev.longest_recovery_s is None
    assert not ev.lost_at_end
    assert [m.mark for m in ev.marks] == [0, 1, 2, 3]
    assert all(m.rounds == ROUNDS for m in ev.marks)
    assert ev.repeatability_std_m == pytest.approx(0.0, abs=1e-12)
    assert ev.jitter_std_m == pytest.approx(0.0, abs=1e-12)
    for m in ev.marks:
        np.testing.assert_allclose(m.points_world, np.tile(MARKS_WORLD[m.mark], (ROUNDS, 1)), atol=1e-9)


def test_truth_file_as_track_has_no_status(seq: Seq):
    ev = _evaluate(seq, seq.dir / "truth.csv")
    assert ev.hand_rms_m == 0.0 and ev.tracked_share == 1.0
    assert ev.status_tracking_share is None and ev.status_lost_share is None


def test_known_offset_gives_that_error_and_line_of_sight(seq: Seq, tmp_path):
    offset = np.array([0.02, 0.0, 0.0])
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", seq.hand + offset))
    assert ev.hand_rms_m == pytest.approx(0.02, abs=1e-9)
    assert ev.hand_median_m == pytest.approx(0.02, abs=1e-9)
    assert ev.hand_max_m == pytest.approx(0.02, abs=1e-9)
    assert ev.elbow_rms_m == 0.0
    # Independently: the paper camera sits 1.3 m from the shoulder; the line-of-sight error is
    # the x offset times the x cosine of the ray from the camera to the truth hand.
    cam = seq.setup.camera.position
    assert ev.camera_to_shoulder_m == pytest.approx(1.3, abs=1e-12)
    pct = []
    for hand in seq.hand[START:]:
        ray = hand - cam
        pct.append(100.0 * 0.02 * ray[0] / math.sqrt(ray @ ray) / 1.3)
    pct_a = np.array(pct)
    assert np.all(pct_a < 0)  # moving toward the camera (+x) makes the track too near
    assert ev.los_max_pct == pytest.approx(np.max(np.abs(pct_a)), abs=1e-9)
    assert ev.los_p95_pct == pytest.approx(np.percentile(np.abs(pct_a), 95), abs=1e-9)
    assert ev.los_mean_pct == pytest.approx(np.mean(pct_a), abs=1e-9)
    assert 1.0 < ev.los_max_pct < 1.54  # 2 cm of 1.3 m, foreshortened by the ray's slant
    assert ev.tracked_share == 1.0


def test_loss_stretch_and_empty_values(seq: Seq, tmp_path):
    hand = seq.hand.copy()
    hand[200:260] += [0.0, 0.15, 0.0]  # 15 cm off for 2 s
    hand[400:405] = np.nan  # empty values: not tracked
    status = ["tracking"] * len(seq.frame)
    status[400:405] = ["lost"] * 5
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", hand, status=status))
    n = len(seq.frame) - START
    assert ev.n_frames == n
    assert ev.tracked_share == pytest.approx(1.0 - 65 / n, abs=1e-12)
    assert ev.status_lost_share == pytest.approx(5 / n, abs=1e-12)
    assert ev.status_tracking_share == pytest.approx(1.0 - 5 / n, abs=1e-12)
    assert ev.time_to_first_loss_s == pytest.approx((200 - START) / FPS, abs=1e-5)
    assert ev.loss_episodes == 2
    assert ev.longest_recovery_s == pytest.approx(60 / FPS, abs=1e-5)
    assert not ev.lost_at_end
    # Error statistics over the frames with a value: 60 of n - 5 are 15 cm off.
    assert ev.hand_rms_m == pytest.approx(0.15 * math.sqrt(60 / (n - 5)), abs=1e-9)
    assert ev.hand_max_m == pytest.approx(0.15, abs=1e-9)
    assert ev.hand_median_m == pytest.approx(0.0, abs=1e-9)


def test_recovery_in_view_leaves_out_the_time_the_hand_is_out_of_view(seq: Seq):
    setup = load_setup(seq.dir / "setup.toml")
    truth = read_table(seq.dir / "truth.csv")
    aligned = align(truth, truth, setup)
    hand = aligned.truth_hand_world.copy()
    camera = setup.camera
    behind = camera.position + (camera.position - setup.arm.shoulder)  # behind the camera
    beside = camera.position + 1.0 * camera.optical_axis_world + [0.0, 0.0, 5.0]  # far off the image
    assert not camera.in_image(np.array([behind, beside])).any()
    assert camera.in_image(hand).all()  # the test sequence's hand is always in view
    hand[110:125] = behind  # out of view twice in the first episode...
    hand[125:130] = beside
    hand[140:150] = beside
    hand[300:310] = behind  # ... and throughout the second
    track = aligned.truth_hand_world.copy()
    track[100:160] += [0.0, 0.15, 0.0]  # episode 1: frames 100-159, 30 of them out of view
    track[300:310] += [0.0, 0.15, 0.0]  # episode 2: 300-309, out of view throughout
    track[400:405] += [0.0, 0.15, 0.0]  # episode 3: 400-404, in view throughout
    moved = dataclasses.replace(aligned, truth_hand_world=hand, track_hand_world=track)
    ev = score(moved, setup)
    assert ev.loss_episodes == 3 and not ev.lost_at_end
    assert ev.longest_recovery_s == pytest.approx(60 / FPS, abs=1e-5)
    assert ev.longest_recovery_in_view_s == pytest.approx(30 / FPS, abs=1e-5)
    # 40 frames out of view, 30 of them in the first episode and 10 in the second: of the
    # frames in view, the episodes' other 30 and 5 are not tracked
    n = ev.n_frames
    assert ev.hand_in_view_share == pytest.approx(1.0 - 40 / n, abs=1e-12)
    assert ev.tracked_in_view_share == pytest.approx(1.0 - 35 / (n - 40), abs=1e-12)
    assert ev.tracked_share == pytest.approx(1.0 - 75 / n, abs=1e-12)
    # without the first episode, the longest is the third's 5 frames: the second, tracked on
    # its first frame back in view, recovered in 0 s
    track[100:160] = hand[100:160]
    ev = score(dataclasses.replace(moved, track_hand_world=track), setup)
    assert ev.loss_episodes == 2
    assert ev.longest_recovery_in_view_s == pytest.approx(5 / FPS, abs=1e-5)
    hand[300:310] = aligned.truth_hand_world[300:310]
    track[400:405] = hand[400:405]
    ev = score(dataclasses.replace(moved, truth_hand_world=hand, track_hand_world=track), setup)
    assert ev.loss_episodes == 1 and ev.longest_recovery_in_view_s == pytest.approx(10 / FPS, abs=1e-5)
    # never in view: nothing to score the frames in view by
    hand[:] = behind
    ev = score(dataclasses.replace(moved, truth_hand_world=hand, track_hand_world=hand), setup)
    assert ev.hand_in_view_share == 0.0 and ev.tracked_in_view_share is None and ev.tracked_share == 1.0


def test_the_frames_with_the_hand_in_view_are_scored_apart(seq: Seq):
    setup = load_setup(seq.dir / "setup.toml")
    aligned = align(read_table(seq.dir / "truth.csv"), read_table(seq.dir / "truth.csv"), setup)
    camera = setup.camera
    behind = camera.position + (camera.position - setup.arm.shoulder)  # behind the camera
    hand = aligned.truth_hand_world.copy()
    track = hand.copy()
    hand[0:20] = behind  # out of view, and tracked there (the track is on the truth)
    track[0:20] = behind
    hand[300:310] = behind  # out of view and not tracked
    track[100:110] += [0.0, 0.15, 0.0]  # in view and not tracked
    ev = score(dataclasses.replace(aligned, truth_hand_world=hand, track_hand_world=track), setup)
    n = ev.n_frames
    assert ev.hand_in_view_share == pytest.approx(1.0 - 30 / n, abs=1e-12)
    # of the n - 30 frames in view, 10 are not tracked (not the tracked share over the share in
    # view, which counts the 20 frames tracked out of view)
    assert ev.tracked_in_view_share == pytest.approx(1.0 - 10 / (n - 30), abs=1e-12)
    assert ev.tracked_share == pytest.approx(1.0 - 20 / n, abs=1e-12)


def test_lost_at_end_has_no_recovery(seq: Seq, tmp_path):
    hand = seq.hand.copy()
    hand[-20:] += [0.0, 0.0, 0.12]
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", hand))
    assert ev.loss_episodes == 1 and ev.lost_at_end
    assert ev.longest_recovery_s is None and ev.longest_recovery_in_view_s is None
    assert ev.time_to_first_loss_s == pytest.approx((len(seq.frame) - 20 - START) / FPS, abs=1e-5)
    # A threshold above the offset sees no loss.
    ev2 = _evaluate(seq, tmp_path / "t.csv", EvalOptions(loss_threshold_m=0.13))
    assert ev2.loss_episodes == 0 and ev2.tracked_share == 1.0


def test_all_empty_and_missing_rows_count_as_not_tracked(seq: Seq, tmp_path):
    empty = np.full_like(seq.hand, np.nan)
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", empty))
    assert ev.tracked_share == 0.0
    assert math.isnan(ev.hand_rms_m) and math.isnan(ev.los_max_pct)
    assert ev.time_to_first_loss_s == 0.0 and ev.loss_episodes == 1 and ev.lost_at_end
    assert ev.marks == () and math.isnan(ev.repeatability_std_m)
    d = ev.to_dict()
    assert d["hand_rms_m"] is None and d["los_max_pct"] is None
    json.dumps(d, allow_nan=False)
    # A track that starts 30 frames late: those frames are not tracked.
    ev = _evaluate(seq, seq.write_track(tmp_path / "late.csv", seq.hand, first=START + 30))
    assert ev.tracked_share == pytest.approx(1.0 - 30 / (len(seq.frame) - START), abs=1e-12)
    assert ev.time_to_first_loss_s == 0.0
    assert ev.longest_recovery_s == pytest.approx(30 / FPS, abs=1e-5)
    assert ev.hand_rms_m == 0.0


def test_skip_seconds_drops_the_settling_period(seq: Seq, tmp_path):
    hand = seq.hand.copy()
    hand[START : START + 30] += [0.3, 0.0, 0.0]
    path = seq.write_track(tmp_path / "t.csv", hand)
    assert _evaluate(seq, path).loss_episodes == 1
    ev = _evaluate(seq, path, EvalOptions(skip_seconds=1.0))
    assert ev.n_frames == len(seq.frame) - START - 30
    assert ev.tracked_share == 1.0 and ev.hand_max_m == 0.0


def test_repeatability_of_known_per_round_scatter(seq: Seq, tmp_path):
    # Per-round offsets: x +-1 cm, y 0, +2, 0, -2 cm, z 0 (sample stds 1.1547 and 1.633 cm).
    d_round = np.array([[0.01, 0.0, 0.0], [-0.01, 0.02, 0.0], [0.01, 0.0, 0.0], [-0.01, -0.02, 0.0]])
    hold_i = _hold_index(seq)
    settle = round(0.3 * FPS)
    jit = 0.003
    hand = seq.hand.copy()
    in_round = seq.round_of >= 0
    hand[in_round] += d_round[seq.round_of[in_round]]
    # A settling transient that differs per round (must be dropped) ...
    transient = (hold_i >= 0) & (hold_i < settle)
    hand[transient, 2] += 0.05 * (seq.round_of[transient] + 1)
    # ... and jitter alternating +-3 mm in z within each hold after settling.
    kept = hold_i >= settle
    hand[kept, 2] += np.where((hold_i[kept] - settle) % 2 == 0, jit, -jit)
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", hand))

    std_x = 0.01 * math.sqrt(4 / 3)
    std_y = math.sqrt(2 * 0.02**2 / 3)
    assert len(ev.marks) == 4
    for m in ev.marks:
        assert m.rounds == ROUNDS
        np.testing.assert_allclose(m.std_axes_m, [std_x, std_y, 0.0], atol=1e-9)
        assert m.std_3d_m == pytest.approx(math.sqrt((std_x**2 + std_y**2) / 3), abs=1e-9)
        assert m.offset_m == pytest.approx(jit / (HOLD - settle), abs=1e-9)  # 11 of +j, 10 of -j
    assert ev.repeatability_std_m == pytest.approx(math.sqrt((std_x**2 + std_y**2) / 3), abs=1e-9)
    n_kept = HOLD - settle
    var_z = (n_kept * jit**2 - n_kept * (jit / n_kept) ** 2) / (n_kept - 1)
    np.testing.assert_allclose(ev.jitter_std_axes_m, [0.0, 0.0, math.sqrt(var_z)], atol=1e-9)
    assert ev.jitter_std_m == pytest.approx(math.sqrt(var_z / 3), abs=1e-9)
    # Without dropping the settling frames the transient spreads z across rounds.
    ev0 = _evaluate(seq, tmp_path / "t.csv", EvalOptions(hold_settle_s=0.0))
    assert all(m.std_axes_m[2] > 0.01 for m in ev0.marks)


def test_truth_without_marks_has_no_repeatability(seq: Seq, tmp_path):
    lines = (seq.dir / "truth.csv").read_text().splitlines()
    stripped = "\n".join(line.rsplit(",", 1)[0] for line in lines) + "\n"
    (seq.dir / "truth.csv").write_text(stripped)
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", seq.hand))
    assert ev.marks == () and math.isnan(ev.repeatability_std_m) and math.isnan(ev.jitter_std_m)
    assert ev.to_dict()["repeatability_std_m"] is None


def test_bad_tables_raise_user_errors(seq: Seq, tmp_path):
    setup = load_setup(seq.dir / "setup.toml")
    truth = read_table(seq.dir / "truth.csv")
    path = seq.write_track(tmp_path / "t.csv", seq.hand)
    text = path.read_text().splitlines()
    (tmp_path / "dup.csv").write_text("\n".join([*text, text[-1]]) + "\n")
    with pytest.raises(UserError, match="appears more than once"):
        align(truth, read_table(tmp_path / "dup.csv"), setup)
    (tmp_path / "bad.csv").write_text("\n".join([*text, "x" + text[-1]]) + "\n")
    with pytest.raises(UserError, match="frame"):
        align(truth, read_table(tmp_path / "bad.csv"), setup)
    with pytest.raises(UserError, match="no frame to score"):
        align(truth, read_table(path), setup, options=EvalOptions(skip_seconds=1000.0))
    with pytest.raises(UserError, match="--loss-threshold must be positive"):
        EvalOptions(loss_threshold_m=0.0)


def test_reported_std_of_honest_gaussian_errors_scores_as_honest(seq: Seq, tmp_path):
    rng = np.random.default_rng(3)
    n = len(seq.frame)
    std = rng.uniform(0.005, 0.02, size=(n, 3))
    hand = seq.hand + std * rng.standard_normal((n, 3))
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", hand, hand_std=std))
    m = 3 * (n - START)  # axes scored
    # a binomial share of m draws, and the median of |z| for a standard normal
    assert abs(ev.hand_std_within_2_share - 0.9545) < 3 * math.sqrt(0.9545 * 0.0455 / m)
    assert ev.hand_std_z_median == pytest.approx(0.6745, abs=0.04)
    assert ev.hand_std_auc is None  # every frame within 10 cm: no wrong frame to tell apart
    assert "hand errors within 2 reported std" in format_table(ev)
    assert json.loads(to_json(ev))["hand_std_z_median"] == pytest.approx(ev.hand_std_z_median)


def test_reported_std_scores_overconfidence_and_telling_wrong_frames_apart(seq: Seq, tmp_path):
    n = len(seq.frame)
    hand = seq.hand.copy()
    hand[:, 0] += 0.03  # every frame 3 cm off along x
    hand[300:400, 1] += 0.2  # a stretch 20 cm off
    std = np.full((n, 3), 0.01)
    # 3 standard deviations off along x: none within 2 on that axis; y and z exactly right
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", hand, hand_std=std))
    assert ev.hand_std_within_2_share == pytest.approx(2 / 3 - 100 / (3 * (n - START)), abs=1e-9)
    assert ev.hand_std_z_median == 0.0
    assert ev.hand_std_auc == 0.5  # all alike: ties count half
    std[300:400] = 0.2  # the wrong frames say so
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", hand, hand_std=std))
    assert ev.hand_std_auc == 1.0
    std[300:400] = 0.001  # ... or say the opposite
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", hand, hand_std=std))
    assert ev.hand_std_auc == 0.0


def test_a_track_without_reported_std_has_no_uncertainty_figures(seq: Seq, tmp_path):
    ev = _evaluate(seq, seq.write_track(tmp_path / "t.csv", seq.hand))
    assert ev.hand_std_within_2_share is None and ev.hand_std_z_median is None and ev.hand_std_auc is None
    assert "reported std" not in format_table(ev)
