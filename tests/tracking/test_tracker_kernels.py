"""Making a tracker compiles every kernel the per-frame path needs: none compiles mid-stream."""

from __future__ import annotations

from armtrack.estimation import measurements
from armtrack.estimation.contour_kernel import contour_kernel
from armtrack.geometry import arm
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking import tracker as tracker_module
from armtrack.tracking.tracker import Tracker
from armtrack.vision import background, colour, sampling


def test_no_kernel_is_compiled_while_tracking() -> None:
    seq = make_sequence(SynthOptions(motion="reach", seed=0, seconds=0.5, hold_s=0.3, width=320, height=240))
    tracker = Tracker(seq.setup)
    kernels = [
        contour_kernel,
        sampling._bilinear,
        background._shadow_departure,
        background._shadow_test,
        background._clear_shadows,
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
