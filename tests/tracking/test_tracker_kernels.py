"""Making a tracker compiles every kernel the per-frame path needs: none compiles mid-stream."""

from __future__ import annotations

from dataclasses import replace

import pytest

from armtrack.estimation import measurements
from armtrack.estimation.contour_kernel import contour_kernel
from armtrack.geometry import arm
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking import tracker as tracker_module
from armtrack.tracking.tracker import Tracker, TrackerOptions
from armtrack.vision import background, colour, sampling


@pytest.mark.parametrize("window", [5, 1])
def test_no_kernel_is_compiled_while_tracking(window: int) -> None:
    """With the shadow test averaged over 5x5 pixels (the default) and per pixel."""
    seq = make_sequence(SynthOptions(motion="reach", seed=0, seconds=0.5, hold_s=0.3, width=320, height=240))
    options = TrackerOptions()
    options = replace(options, background=replace(options.background, shadow_window_px=window))
    tracker = Tracker(seq.setup, options)
    averaged = [background._shadow_candidates, background._clear_similar]
    shadow_test = averaged if window > 1 else [background._clear_shadows]
    kernels = [
        contour_kernel,
        sampling._bilinear,
        *shadow_test,
        colour._keep_lookup,
        sampling.blob_end_kernel,
        sampling.sample_across,
        measurements._compare,
        tracker_module._agreement,
        sampling.mark_on_level,
        arm._exp_map,
        arm._joints_kernel,
        tracker_module._bounds,
        tracker_module._sample_rows,
    ]
    compiled = [len(k.signatures) for k in kernels]
    assert all(n >= 1 for n in compiled)
    statuses = [tracker.process(f, float(seq.truth.time_s[i]), i).status for i, f in enumerate(seq.frames())]
    assert statuses.count("tracking") >= 10
    assert [len(k.signatures) for k in kernels] == compiled
