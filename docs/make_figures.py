"""Regenerate the README's pictures: ``docs/display.png`` and ``docs/arm_measures.png``.

Run by hand from the project root (not by the tests)::

    .venv/bin/python docs/make_figures.py              # both
    .venv/bin/python docs/make_figures.py --only arm   # just the arm diagram

``display.png`` is the feedback display (``armtrack.viz.display.compose``) of one frame of a
synthetic reach, tracked from the start of the sequence with the tracker's default options.
``arm_measures.png`` is a side view of the arm model drawn with OpenCV, labelled with the
seven shape numbers of the setup file's ``[arm]`` table and their default values.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

DOCS = Path(__file__).resolve().parent

# ---------------------------------------------------------------------------- display.png

#: The sequence and frame shown: a reach (seed 2) at the paper's pace, the arm out to the side.
DISPLAY_SEED = 2
DISPLAY_FRAME = 128


def make_display(path: Path = DOCS / "display.png") -> Path:
    """Track a short synthetic reach and save the display of frame ``DISPLAY_FRAME``."""
    from PIL import Image  # pillow comes with matplotlib

    from armtrack.synth.sequence import SynthOptions, make_sequence
    from armtrack.tracking.tracker import Tracker, TrackerOptions
    from armtrack.viz.display import compose

    seq = make_sequence(SynthOptions(motion="reach", seconds=4.0, speed=1 / 3, seed=DISPLAY_SEED))
    tracker = Tracker(seq.setup, TrackerOptions(want_outline=True))
    fps = seq.opts.fps
    for i in range(DISPLAY_FRAME + 1):
        image = seq.render(i)
        result = tracker.process(image, i / fps, i)
    err_cm = 100.0 * float(np.linalg.norm(result.hand_world - seq.truth.hand[DISPLAY_FRAME]))
    print(f"display: frame {DISPLAY_FRAME}, {result.status}, hand-tip error {err_cm:.1f} cm")
    # the live display shows the rate frames are processed at: the camera's 30 frames/s
    view = compose(image, result, seq.setup.camera, seq.setup.arm, fps=fps)
    # sensor noise makes a full-colour PNG large; 256 colours keep it under ~200 KB
    rgb = Image.fromarray(np.ascontiguousarray(view[:, :, ::-1]))
    rgb.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        path, optimize=True
    )
    return path


# ---------------------------------------------------------------------------- arm_measures.png

SS = 2  # drawn at twice the size, then shrunk: smooth edges and text
W, H = 1400, 660
PX_PER_M = 1250.0
INK = (40, 40, 40)
DIM = (170, 70, 20)  # dimension arrows, BGR (a dark blue)
DIAM = (30, 110, 200)  # diameter arrows (orange-brown)
SLEEVE = (190, 120, 50)  # upper arm in a sleeve, BGR blue
SKIN = (150, 185, 235)
SKIN_DARK = (110, 145, 200)
BODY = (225, 225, 225)
FONT = cv2.FONT_HERSHEY_SIMPLEX

Point = tuple[float, float]


def _p(pt: Point) -> tuple[int, int]:
    return int(round(pt[0] * SS)), int(round(pt[1] * SS))


def _text(img: NDArray[np.uint8], s: str, at: Point, scale: float = 0.6, colour=INK, bold=False, align="l"):
    thick = 2 if bold else 1
    (tw, th), _ = cv2.getTextSize(s, FONT, scale * SS, thick * SS)
    x, y = at[0] * SS, at[1] * SS
    if align == "c":
        x -= tw / 2
    elif align == "r":
        x -= tw
    cv2.putText(img, s, (int(x), int(y)), FONT, scale * SS, colour, thick * SS, cv2.LINE_AA)


def _arrow(img: NDArray[np.uint8], a: Point, b: Point, colour, both: bool = True, width: float = 2.0):
    """A dimension arrow from ``a`` to ``b`` with filled heads."""
    pa, pb = np.array(a, float), np.array(b, float)
    d = pb - pa
    n = float(np.linalg.norm(d))
    u = d / n
    v = np.array([-u[1], u[0]])
    head, half = 12.0, 5.0
    ends = [(pb, u)] + ([(pa, -u)] if both else [])
    shaft_a = pa + (u * head if both else 0)
    shaft_b = pb - u * head
    cv2.line(img, _p(tuple(shaft_a)), _p(tuple(shaft_b)), colour, int(width * SS), cv2.LINE_AA)
    for tip, dirn in ends:
        base = tip - dirn * head
        tri = np.array([tip, base + v * half, base - v * half]) * SS
        cv2.fillPoly(img, [np.round(tri).astype(np.int32)], colour, cv2.LINE_AA)


def _dashed(img: NDArray[np.uint8], a: Point, b: Point, colour, dash: float = 8.0, width: float = 1.0):
    pa, pb = np.array(a, float), np.array(b, float)
    n = float(np.linalg.norm(pb - pa))
    k = max(int(n // (2 * dash)), 1)
    for i in range(k + 1):
        s = pa + (pb - pa) * min(2 * i * dash / n, 1.0)
        e = pa + (pb - pa) * min((2 * i + 1) * dash / n, 1.0)
        cv2.line(img, _p(tuple(s)), _p(tuple(e)), colour, int(width * SS), cv2.LINE_AA)


def _cone(img: NDArray[np.uint8], x0: float, x1: float, y: float, r0: float, r1: float, fill, edge):
    """Side view of a horizontal truncated cone: a trapezoid with elliptical end caps."""
    poly = np.array([(x0, y - r0), (x1, y - r1), (x1, y + r1), (x0, y + r0)]) * SS
    cv2.fillPoly(img, [np.round(poly).astype(np.int32)], fill, cv2.LINE_AA)
    cv2.ellipse(img, _p((x1, y)), (int(0.28 * r1 * SS), int(r1 * SS)), 0, 0, 360, fill, -1, cv2.LINE_AA)
    cv2.ellipse(img, _p((x1, y)), (int(0.28 * r1 * SS), int(r1 * SS)), 0, -90, 90, edge, SS * 2, cv2.LINE_AA)
    cv2.ellipse(img, _p((x0, y)), (int(0.28 * r0 * SS), int(r0 * SS)), 0, 0, 360, edge, SS * 1, cv2.LINE_AA)
    cv2.line(img, _p((x0, y - r0)), _p((x1, y - r1)), edge, SS * 2, cv2.LINE_AA)
    cv2.line(img, _p((x0, y + r0)), _p((x1, y + r1)), edge, SS * 2, cv2.LINE_AA)


def make_arm_measures(path: Path = DOCS / "arm_measures.png") -> Path:
    """Draw the arm model in side view with the seven shape numbers and the shoulder."""
    from armtrack.geometry.arm import ArmShape

    arm = ArmShape()
    img = np.full((H * SS, W * SS, 3), 255, np.uint8)

    sx, sy = 300.0, 330.0  # shoulder joint centre, pixels
    m = PX_PER_M
    ex = sx + arm.upper_arm_length * m
    wx = ex + arm.forearm_length * m
    hx = ex + arm.hand_reach * m
    r_s, r_e = (d / 2 * m for d in arm.upper_arm_diameter)
    r_e2, r_w = (d / 2 * m for d in arm.forearm_diameter)

    # the person in profile (facing right, toward the camera), behind the arm; the skin over
    # the shoulder lies above the bony tip (acromion), which lies ~4 cm above the joint centre
    acromion = (sx - 12, sy - 0.04 * m)
    skin_top = sy - 78
    torso = np.array(
        [
            (sx - 170, skin_top + 30),
            (sx - 140, skin_top + 4),
            (sx - 40, skin_top - 2),
            (sx + 10, skin_top + 6),
            (sx + 40, skin_top + 40),
            (sx + 60, H - 20),
            (sx - 170, H - 20),
        ]
    )
    cv2.fillPoly(img, [np.round(torso * SS).astype(np.int32)], BODY, cv2.LINE_AA)
    neck = np.array([(sx - 110, skin_top + 10), (sx - 100, skin_top - 70), (sx - 50, skin_top - 70)])
    neck = np.vstack([neck, [(sx - 45, skin_top + 10)]])
    cv2.fillPoly(img, [np.round(neck * SS).astype(np.int32)], BODY, cv2.LINE_AA)
    cv2.circle(img, _p((sx - 70, skin_top - 120)), 58 * SS, BODY, -1, cv2.LINE_AA)

    # hand: a flat paddle carried on along the forearm axis (the model has no hand shape)
    hand = np.array(
        [(wx, sy - r_w * 0.95), (wx + 70, sy - r_w * 1.15), (hx - 25, sy - r_w * 0.7), (hx, sy - 4)]
        + [(hx, sy + 4), (hx - 25, sy + r_w * 0.75), (wx + 70, sy + r_w * 1.05), (wx, sy + r_w * 0.95)]
    )
    cv2.fillPoly(img, [np.round(hand * SS).astype(np.int32)], SKIN, cv2.LINE_AA)
    cv2.polylines(img, [np.round(hand * SS).astype(np.int32)], True, SKIN_DARK, SS * 2, cv2.LINE_AA)
    _cone(img, ex, wx, sy, r_e2, r_w, SKIN, SKIN_DARK)
    _cone(img, sx, ex, sy, r_s, r_e, SLEEVE, (120, 70, 20))

    # the axis and the joint centres
    _dashed(img, (sx - 40, sy), (hx + 30, sy), INK, dash=6.0)
    for x in (sx, ex, wx):
        cv2.circle(img, _p((x, sy)), 7 * SS, (255, 255, 255), -1, cv2.LINE_AA)
        cv2.circle(img, _p((x, sy)), 7 * SS, INK, SS * 2, cv2.LINE_AA)
    cv2.circle(img, _p((hx, sy)), 6 * SS, INK, -1, cv2.LINE_AA)

    # lengths, above the arm
    ly = sy - r_s - 95
    for x in (sx, ex, wx, hx):
        _dashed(img, (x, sy - 10), (x, ly - 12), (150, 150, 150), dash=5.0)
    labels = (
        (sx, ex, f"upper_arm_length  {arm.upper_arm_length:.2f} m", "shoulder centre to elbow crease"),
        (ex, wx, f"forearm_length  {arm.forearm_length:.2f} m", "elbow to wrist crease"),
        (wx, hx, f"hand_length  {arm.hand_length:.2f} m", "wrist to fingertip"),
    )
    for a, b, name, how in labels:
        _arrow(img, (a + 2, ly), (b - 2, ly), DIM)
        _text(img, name, ((a + b) / 2, ly - 30), 0.62, DIM, bold=True, align="c")
        _text(img, how, ((a + b) / 2, ly - 10), 0.5, (90, 90, 90), align="c")

    # diameters, at each end of each cone, labelled below the arm
    # (x of the arrow, radius, name, where, label row, label alignment)
    diam = (
        (sx + 26, r_s, f"upper_arm_diameter[0]  {arm.upper_arm_diameter[0]:.3f} m", "at the armpit", 0, "c"),
        (
            ex - 24,
            r_e,
            f"upper_arm_diameter[1]  {arm.upper_arm_diameter[1]:.3f} m",
            "above the elbow",
            1,
            "r",
        ),
        (ex + 26, r_e2, f"forearm_diameter[0]  {arm.forearm_diameter[0]:.3f} m", "below the elbow", 0, "l"),
        (wx - 14, r_w, f"forearm_diameter[1]  {arm.forearm_diameter[1]:.3f} m", "at the wrist", 1, "c"),
    )
    row_y = (sy + r_s + 78, sy + r_s + 148)
    shift = {"c": 0.0, "r": 30.0, "l": -30.0}
    for x, r, name, where, row, align in diam:
        _arrow(img, (x, sy - r + 2), (x, sy + r - 2), DIAM, width=2.0)
        ty = row_y[row]
        _dashed(img, (x, sy + r + 4), (x, ty - 40), DIAM, dash=4.0)
        _text(img, name, (x + shift[align], ty - 20), 0.55, DIAM, bold=True, align=align)
        _text(img, where, (x + shift[align], ty), 0.5, (90, 90, 90), align=align)

    # the shoulder joint centre, about 4 cm below the acromion
    cv2.circle(img, _p(acromion), 5 * SS, (120, 120, 120), -1, cv2.LINE_AA)
    bx = sx - 200
    cv2.line(img, _p((bx - 8, acromion[1])), _p((acromion[0] - 8, acromion[1])), (150, 150, 150), SS)
    cv2.line(img, _p((bx - 8, sy)), _p((sx - 12, sy)), (150, 150, 150), SS)
    _arrow(img, (bx, acromion[1]), (bx, sy), INK, width=1.5)
    _text(img, "~4 cm", (bx - 12, (acromion[1] + sy) / 2 + 6), 0.5, INK, align="r")
    _text(img, "acromion (bony tip of the shoulder)", (bx - 30, acromion[1] - 14), 0.45, (90, 90, 90))
    _text(img, "shoulder joint centre", (sx - 120, sy + 62), 0.58, INK, bold=True, align="c")
    _text(img, "= [arm] shoulder, the origin", (sx - 120, sy + 84), 0.5, (90, 90, 90), align="c")
    cv2.line(img, _p((sx - 6, sy + 6)), _p((sx - 60, sy + 44)), INK, SS, cv2.LINE_AA)

    # world axes at the bottom left: x toward the camera, z up, y into the page
    ox, oy = 40.0, H - 40.0
    _arrow(img, (ox, oy), (ox + 70, oy), (40, 40, 200), both=False)
    _arrow(img, (ox, oy), (ox, oy - 70), (200, 90, 40), both=False)
    cv2.circle(img, _p((ox, oy)), 6 * SS, (60, 150, 40), SS * 2, cv2.LINE_AA)
    cv2.circle(img, _p((ox, oy)), 2 * SS, (60, 150, 40), -1, cv2.LINE_AA)
    _text(img, "x: toward the camera", (ox + 78, oy + 5), 0.45, (40, 40, 200))
    _text(img, "z: up", (ox + 8, oy - 60), 0.45, (200, 90, 40))
    _text(img, "y: into the page (person's left)", (ox + 78, oy - 22), 0.45, (60, 150, 40))

    # title and the rule for diameters
    _text(
        img,
        "Right arm seen from its side, held toward the camera (default shape numbers)",
        (20, 32),
        0.7,
        INK,
        bold=True,
    )
    _text(
        img,
        "lengths: along the limb axis between joint centres    diameters: circumference / pi",
        (20, 58),
        0.55,
        (90, 90, 90),
    )

    out = cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(path), out, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("display", "arm"), default=None, help="make one picture")
    args = parser.parse_args()
    made = []
    if args.only in (None, "arm"):
        made.append(make_arm_measures())
    if args.only in (None, "display"):
        made.append(make_display())
    for p in made:
        print(f"wrote {p} ({p.stat().st_size / 1024:.0f} KB)")


if __name__ == "__main__":
    main()
