"""Colour models per limb: what each limb's mask keeps."""

from __future__ import annotations

import cv2
import numpy as np

from armtrack.vision.colour import (
    BINS,
    ColourOptions,
    LimbColours,
    _separation,
    learn_limb_colours,
    limb_mask,
    skin_colours,
)

SKIN = np.array([120.0, 150.0, 210.0])  # BGR
SHIRT = np.array([120.0, 40.0, 110.0])  # a purple
DARK_SKIN, OLIVE = np.array([40.0, 60.0, 100.0]), np.array([20.0, 75.0, 75.0])  # of one luminance
#: light from full at the top row to 0.8 of it at the bottom
ROWS = np.linspace(1.0, 0.8, 80)[:, None, None]


def _ycc(frame_bgr: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2YCrCb)


def _frame(shade_left: float) -> np.ndarray:
    """A shirt on the left half, a bare limb on the right, each shaded from full light at the top
    to 0.6 of it at the bottom; the shirt's left quarter shaded by ``shade_left`` more."""
    rows = np.linspace(1.0, 0.6, 80)[:, None, None]
    img = np.empty((80, 80, 3))
    img[:, :40] = SHIRT * rows
    img[:, 40:] = SKIN * rows
    img[:, :20] *= shade_left
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def test_a_shirts_deep_shade_is_not_taken_for_a_rare_colour_of_the_limb() -> None:
    fg = np.ones((80, 80), np.uint8)
    limb = np.zeros((80, 80), np.uint8)
    limb[:, 44:] = 1
    learned = _frame(1.0)
    # the shirt's rim in deep shade: its chrominance shrinks toward grey with its luminance
    test = _frame(0.2)
    ycc = cv2.cvtColor(test, cv2.COLOR_BGR2YCrCb)
    assert ycc[:, :20, 0].max() < 20 and ycc[:, 40:, 0].min() > 90
    # by chrominance, where the rim's shrunken offsets are what the floor is for
    (with_floor,) = learn_limb_colours(_ycc(learned), fg, [limb], ColourOptions(chromaticity=False))
    (without,) = learn_limb_colours(
        _ycc(learned), fg, [limb], ColourOptions(dark_floor=None, chromaticity=False)
    )
    assert without.min_luma == 0 and 40 < with_floor.min_luma < 60
    kept, kept_before = limb_mask(ycc, fg, with_floor), limb_mask(ycc, fg, without)
    # the lit shirt is the rest's colour either way, the limb its own
    assert not kept[:, 22:38].any() and not kept_before[:, 22:38].any()
    assert kept[:, 42:].all() and kept_before[:, 42:].all()
    # the shaded rim's near-grey colours, never seen, passed for the limb's
    assert kept_before[:, 2:18].mean() > 0.9
    assert not kept[:, 2:18].any()


def test_a_dark_limb_keeps_its_own_shades() -> None:
    fg = np.ones((80, 80), np.uint8)
    limb = np.zeros((80, 80), np.uint8)
    limb[:, 44:] = 1
    # dark skin in dim light: the floor follows the limb's own luminance
    dim = np.where(np.arange(80) >= 40, 0.25, 1.0)[None, :, None]
    learned = (_frame(1.0).astype(float) * dim).astype(np.uint8)
    (colours,) = learn_limb_colours(_ycc(learned), fg, [limb])
    ycc = cv2.cvtColor(learned, cv2.COLOR_BGR2YCrCb)
    assert colours.min_luma < ycc[:, 44:, 0].min() / 1.5
    assert limb_mask(ycc, fg, colours)[:, 42:].all()


def test_a_shirts_shaded_side_keeps_its_chromaticity() -> None:
    """A dark olive shirt and dark skin, of the same luminance, told apart where lit; the shirt's
    side in shade (0.6 of the light, still above the floor) has chrominance nearer grey, in bins
    the lit shirt never showed, but the lit shirt's chromaticity."""

    def frame(shirt_light: float) -> np.ndarray:
        img = np.empty((80, 80, 3))
        img[:, :40] = OLIVE * ROWS
        img[:, :20] *= shirt_light
        img[:, 40:] = DARK_SKIN * ROWS
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    fg = np.ones((80, 80), np.uint8)
    limb = np.zeros((80, 80), np.uint8)
    limb[:, 44:] = 1
    ycc = cv2.cvtColor(frame(0.6), cv2.COLOR_BGR2YCrCb)
    kept = {}
    for chromaticity in (False, True):
        (colours,) = learn_limb_colours(
            _ycc(frame(1.0)), fg, [limb], ColourOptions(chromaticity=chromaticity)
        )
        assert ycc[:, :20, 0].min() >= colours.min_luma  # the floor takes none of the shade
        kept[chromaticity] = limb_mask(ycc, fg, colours)
        # the lit shirt is the rest's colour, the limb its own, either way
        assert not kept[chromaticity][:, 22:38].any() and kept[chromaticity][:, 42:].all()
    # the shade's chrominance, never seen, passed for the limb's; its chromaticity does not
    assert kept[False][:, 2:18].mean() > 0.9
    assert not kept[True][:, 2:18].any()


def test_the_generic_skin_table_keeps_skin_lit_and_shaded() -> None:
    """Before anything is learned: skin of light and dark tones, lit and in shade, against a
    grey, a blue and a green shirt, of chromaticity; of chrominance, light skin's shade falls out."""
    tones = np.array([[170.0, 190.0, 240.0], [60.0, 90.0, 150.0]])  # BGR, light and dark skin
    others = np.array([[128.0, 128.0, 128.0], [160.0, 80.0, 40.0], [60.0, 140.0, 60.0]])
    light = np.array([1.0, 0.25])[:, None, None]
    patches = np.clip(np.rint(np.concatenate([tones, others])[None] * light), 0, 255).astype(np.uint8)
    img = np.repeat(np.repeat(patches, 10, axis=0), 10, axis=1)  # 10x10 patches
    ycc = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb)
    fg = np.ones(img.shape[:2], np.uint8)
    kept = limb_mask(ycc, fg, skin_colours(chromaticity=True))
    assert kept[:, :20].all() and not kept[:, 20:].any()
    assert not limb_mask(ycc, fg, skin_colours())[10:, :10].any()  # light skin, by chrominance


def test_the_colour_space_is_chromaticity_where_it_tells_the_limb_from_the_rest_better() -> None:
    """By default (``chromaticity`` None) both spaces' tables are learned, and chromaticity's are
    taken only where they tell the limb from the rest clearly better on the frame they are
    learned from: a dark olive shirt beside dark skin, whose chrominances are both near grey,
    but not the same two lit, which either space tells apart."""
    fg = np.ones((80, 80), np.uint8)
    limb = np.zeros((80, 80), np.uint8)
    limb[:, 44:] = 1
    for light, space in ((1.0, False), (0.5, True)):
        img = np.empty((80, 80, 3))
        img[:, :40] = OLIVE * ROWS * light
        img[:, 40:] = DARK_SKIN * ROWS * light
        img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
        ycc = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb)
        kept = {}
        for fixed in (False, True):
            (colours,) = learn_limb_colours(_ycc(img), fg, [limb], ColourOptions(chromaticity=fixed))
            kept[fixed] = limb_mask(ycc, fg, colours)
            assert kept[fixed][:, 44:].all()
        (chosen,) = learn_limb_colours(_ycc(img), fg, [limb])
        assert chosen.chromaticity is space
        assert not limb_mask(ycc, fg, chosen)[:, :36].any()
        # in the dim light chrominance keeps the shirt; lit, both spaces leave it out
        assert kept[False][:, :36].all() if space else not kept[False][:, :36].any()
        assert not kept[True][:, :36].any()


def test_the_separation_scores_the_masks_as_limb_masks_makes_them() -> None:
    """A table that removes no colour keeps the whole foreground, its floor unused (as
    ``limb_masks`` has it), so it tells the limb from nothing; one that removes the rest's colour
    tells them apart fully, and only the limbs judged count."""
    img = np.full((20, 20, 3), 200, np.uint8)
    img[:, :10] = 40  # the rest, dark
    ycc = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb)
    limb, rest = np.zeros((20, 20), np.uint8), np.zeros((20, 20), np.uint8)
    limb[:, 12:], rest[:, :8] = 1, 1
    keeps_all = LimbColours(np.ones((BINS, BINS), np.float32), min_luma=100)
    removes = np.ones((BINS, BINS), np.float32)
    removes[0, 0] = 0.0  # a colour seen nowhere here: only the floor leaves out the rest
    floored = LimbColours(removes, min_luma=100)
    assert _separation(ycc, [limb], rest, [keeps_all], [0]) == 0.0
    assert _separation(ycc, [limb], rest, [floored], [0]) == 1.0
    assert _separation(ycc, [limb, limb], rest, [floored, keeps_all], [0]) == 1.0
