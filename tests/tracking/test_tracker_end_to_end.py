"""A short synthetic sequence tracked end to end, scored against the issue's figures.

The paper's pace (one third of natural speed), shadows and sensor noise on, 640x480, default
tracker options, tracked from the setup's start pose; scored by ``armtrack.eval.metrics.evaluate``
through the track and truth CSV files, exactly as ``armtrack eval`` scores.
"""

from __future__ import annotations

import math

from armtrack.eval.bench import score_track, track_sequence
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.tracker import TrackerOptions


def test_reach_at_the_papers_pace_within_the_issue_figures() -> None:
    opts = SynthOptions(motion="reach", seconds=3.0, speed=1.0 / 3.0, seed=1)
    assert opts.shadows and opts.noise > 0
    seq = make_sequence(opts)
    run = track_sequence(seq, TrackerOptions())
    ev = score_track(seq, run.results)
    first = seq.setup.background_frames
    assert ev.n_frames == len(seq) - first
    # every frame from the start frame on has a known hand tip (no NaN reaches the track)
    results = run.results[first:]
    assert all(r.hand_world is not None and all(math.isfinite(v) for v in r.hand_world) for r in results)
    # measured on seed 1 while the tracker was being tuned: 1.5 to 2.5 cm, 1.3 to 1.8 %, 0.9 to 1.7 %
    assert ev.hand_rms_m <= 0.03
    assert ev.los_max_pct <= 8.0
    assert ev.los_p95_pct <= 3.0
    assert ev.tracked_share == 1.0
    assert ev.time_to_first_loss_s is None
    assert ev.status_lost_share == 0.0
    # the reported hand-tip standard deviations are honest about these errors: measured 87 % of
    # the axes' errors within 2 of them and a median error of 0.50 of them (an honest Gaussian:
    # 95 % and 0.67); the filter's own spread, unscaled, gave 63 % and 1.26
    assert ev.hand_std_within_2_share is not None and ev.hand_std_within_2_share >= 0.8
    assert ev.hand_std_z_median is not None and 0.3 <= ev.hand_std_z_median <= 0.8


def test_reach_while_the_camera_adjusts_its_exposure_and_white_balance() -> None:
    # once the person is in view the frames grow up to 20 % brighter and 6 % warmer (red up, blue
    # down) than the empty scene's: measured 100 % tracked at 2.0 cm on seeds 0 and 1 over 6 s,
    # where one gain, the luminance's (``white_balance=False``), tracked 66 % and 42 %, at 16 and 19 cm
    opts = SynthOptions(
        motion="reach", seconds=3.0, speed=1.0 / 3.0, seed=1, exposure_drift=0.2, white_balance_drift=0.06
    )
    seq = make_sequence(opts)
    ev = score_track(seq, track_sequence(seq, TrackerOptions()).results)
    assert ev.tracked_share == 1.0
    assert ev.hand_rms_m <= 0.03
    assert ev.status_lost_share == 0.0
