"""A forearm folded up in front of the upper arm hides the upper arm's edge: not a disagreement
(``MeasurementOptions.hidden_points``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.tracker import Tracker, TrackerOptions


def _track(options: TrackerOptions) -> tuple[list[float], list[str]]:
    """Reach seed 0 at natural speed, frames 236-251 tracked from the true pose: the upper arm
    hangs, the forearm rises in front of it toward the camera and covers its outer edge, which
    the upper arm's (sleeve) colour mask then does not hold. Hand errors and reasons."""
    seq = make_sequence(SynthOptions(motion="reach", seconds=8.0, speed=1.0, seed=0, cut_at=3.0))
    tracker = Tracker(seq.setup, options)
    for i in range(seq.setup.background_frames + 1):
        tracker.process(seq.render(i), i / 30.0, i)
    row = {int(f): i for i, f in enumerate(seq.truth.frame)}
    start = 236
    tracker.start_at(seq.truth.elbow[row[start]], seq.truth.hand[row[start]])
    errors, reasons = [], []
    for i in range(start, start + 16):
        r = tracker.process(seq.render(i), i / 30.0, i)
        assert r.status == "tracking" and r.hand_world is not None
        errors.append(float(np.linalg.norm(r.hand_world - seq.truth.hand[row[i]])))
        reasons.append(r.reason)
    return errors, reasons


def test_an_upper_arm_the_forearm_hides_is_not_taken_for_a_wrong_pose() -> None:
    """Counted as the upper arm disagreeing, the covered edge makes the right estimate look wrong
    (a third of the upper arm agreeing) and the search replaces it with its mirror image in depth
    (16 to 19 cm off); with hidden points not judged the track holds, with no search."""
    base = TrackerOptions()
    assert not base.measurement.hidden_points  # off by default
    hiding = replace(base, measurement=replace(base.measurement, hidden_points=True))
    errors, reasons = _track(hiding)
    assert not any("upper arm" in why or "found the arm" in why for why in reasons), reasons
    assert max(errors) < 0.08, np.round(errors, 3)
    errors, reasons = _track(replace(base, measurement=replace(base.measurement, hidden_points=False)))
    assert any("found the arm" in why for why in reasons), reasons
    assert max(errors) > 0.15, np.round(errors, 3)
