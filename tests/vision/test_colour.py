"""Colour models per limb: what each limb's mask keeps."""

from __future__ import annotations

import cv2
import numpy as np

from armtrack.vision.colour import ColourOptions, learn_limb_colours, limb_mask

SKIN = np.array([120.0, 150.0, 210.0])  # BGR
SHIRT = np.array([120.0, 40.0, 110.0])  # a purple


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
    (with_floor,) = learn_limb_colours(learned, fg, [limb])
    (without,) = learn_limb_colours(learned, fg, [limb], ColourOptions(dark_floor=None))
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
    (colours,) = learn_limb_colours(learned, fg, [limb])
    ycc = cv2.cvtColor(learned, cv2.COLOR_BGR2YCrCb)
    assert colours.min_luma < ycc[:, 44:, 0].min() / 1.5
    assert limb_mask(ycc, fg, colours)[:, 42:].all()
