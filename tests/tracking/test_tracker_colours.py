"""A sleeve's shaded rim is not the bare forearm's colour (``ColourOptions.dark_floor``); a
shirt's shaded side keeps its chromaticity (``ColourOptions.chromaticity``)."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pytest

from armtrack.cli.tracker_options import add_tracker_arguments, tracker_options_from_args
from armtrack.errors import UserError
from armtrack.synth.sequence import Sequence, SynthOptions, make_sequence
from armtrack.tracking.tracker import Tracker, TrackerOptions
from armtrack.vision.colour import ColourOptions


def _worst_hand_error(seq: Sequence, frames: list[np.ndarray], colour: ColourOptions) -> float:
    """The largest hand-tip error (metres) over the tracked frames of ``frames``, from the start."""
    row = {int(f): i for i, f in enumerate(seq.truth.frame)}
    tracker = Tracker(seq.setup, replace(TrackerOptions(), colour=colour))
    errors = []
    for i, frame in enumerate(frames):
        r = tracker.process(frame, i / 30.0, i)
        if i >= seq.setup.background_frames:
            assert r.hand_world is not None
            errors.append(float(np.linalg.norm(r.hand_world - seq.truth.hand[row[i]])))
    return max(errors)


def test_a_sleeves_shaded_rim_does_not_pass_for_the_forearm() -> None:
    """Reach seed 16 in a drawn look (a purple shirt before a grey-blue wall, the light to the
    person's left), at the paper's pace: from frame 100 the forearm points at the camera, its
    hand before the shirt. The sleeve's shaded outer side and the shirt's shaded folds are so
    dark that their chrominance is near grey, which the shirt never showed where lit: a rare
    colour, which the forearm's mask kept, and the forearm's search ran up the sleeve."""
    seq = make_sequence(SynthOptions(motion="reach", seed=16, look=17, seconds=4.0, speed=1 / 3))
    frames = [seq.render(i) for i in range(136)]
    # by chrominance (the default chooses chromaticity here: 9 cm at worst with the floor),
    # measured: 10 cm at worst with the floor, 82 cm without it (9 and 82 cm before the thirtieth
    # session, when the colours were learned from the frame with its gain not yet undone)
    assert _worst_hand_error(seq, frames, ColourOptions(dark_floor=0.5, chromaticity=False)) < 0.15
    assert _worst_hand_error(seq, frames, ColourOptions(dark_floor=None, chromaticity=False)) > 0.3


def test_chromaticity_tells_a_dark_shirts_shade_from_dark_skin() -> None:
    """Reach seed 6 in a drawn look: a dark olive shirt, dark skin, a dim light. From frame 109
    the hand is before the shirt; by chrominance the shirt's shaded side (its offsets from grey
    small, as all dark colours' are) passes for the forearm's colour and the track leaves the
    arm; by chromaticity it is the shirt's own, removed from the forearm's mask."""
    seq = make_sequence(SynthOptions(motion="reach", seed=6, look=7, seconds=6.0, speed=1 / 3))
    frames = [seq.render(i) for i in range(186)]
    # measured: 16 cm at worst by chromaticity, 27 cm by chrominance (10.6 and 27 cm before the
    # thirtieth session, when the colours were learned from the frame with its gain not yet undone)
    assert _worst_hand_error(seq, frames, ColourOptions(chromaticity=True)) < 0.2
    assert _worst_hand_error(seq, frames, ColourOptions(chromaticity=False)) > 0.25


def test_the_tracker_takes_chromaticity_where_it_tells_the_arm_from_the_body_better() -> None:
    """By default the colour space is chosen at the start pose, and the first tracked frame says
    when it is chromaticity: in reach 6's drawn look (above) it is; in the built-in scene, whose
    colours chrominance tells apart as well, it is not."""
    for look, space in ((7, True), (0, False)):
        seq = make_sequence(SynthOptions(motion="reach", seed=6, look=look, seconds=2.0, speed=1 / 3))
        tracker = Tracker(seq.setup)
        n = seq.setup.background_frames + 1
        reasons = [tracker.process(seq.render(i), i / 30.0, i).reason for i in range(n)]
        said = ["over chromaticity" in r for r in reasons]
        assert said == [False] * (n - 1) + [space]


def test_dark_floor_sets_the_fraction_and_zero_is_none_and_the_colour_space_is_a_choice() -> None:
    parser = argparse.ArgumentParser()
    add_tracker_arguments(parser)

    def floor(*argv: str) -> float | None:
        colour = tracker_options_from_args(parser.parse_args(list(argv))).colour
        assert colour is not None
        return colour.dark_floor

    assert floor() == 0.5
    assert floor("--dark-floor", "0.3") == 0.3
    assert floor("--dark-floor", "0") is None
    for argv, space in (
        ([], None),
        (["--colour-space", "chromaticity"], True),
        (["--colour-space", "chrominance"], False),
    ):
        colour = tracker_options_from_args(parser.parse_args(argv)).colour
        assert colour is not None and colour.chromaticity is space
    with pytest.raises(UserError, match="--dark-floor"):
        floor("--dark-floor", "1.5")
