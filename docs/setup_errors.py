"""How much a setup measured a little wrong costs, paired over the development set.

Run by hand (on 2 cores about 30 minutes at either speed, on a slow day):
``.venv/bin/python docs/setup_errors.py [--speed 1] [--error label:name=value[,name=value...]]
[--option name=value]``.

Each of the 40 sequences of ``docs/devset.py`` is rendered once and tracked by the same tracker
told the true setup and told each setup error (``armtrack.eval.setup_error.SetupError`` fields,
Python literals, e.g. ``--error low:shoulder_m=(0,0,-0.03)``; by default the list below): the
scene, the motion and the truth are the same, only what the tracker is told differs, as when a
user measures the arm with a tape and places the shoulder by eye. Prints, per error, the tracked
share (hand tip within 10 cm of the truth), its difference from the true setup's with the
standard error over the sequences, the sequences with no loss and the median hand-tip RMS error.

With ``--calibrate``, each setup (the true one too) is first calibrated by ``armtrack calibrate
arm`` on a clip of its routine (:data:`CALIBRATION_CLIP`, the same scene), the found shoulder's
error printed, and the sequences are tracked with the calibrated setups as well (rows "...,
calibrated"); a few minutes more for the calibrations, and twice the tracking.
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import multiprocessing as mp
import statistics
from typing import Any

import numpy as np
from devset import sequences, tracker_options

from armtrack.calib.arm import ArmCalibration, calibrate_arm, depth_move
from armtrack.eval.bench import limit_threads, score_track, track_sequence
from armtrack.eval.setup_error import SetupError, misstate
from armtrack.synth.sequence import SynthOptions, make_sequence

Errors = list[tuple[str, dict[str, Any]]]

#: (label, SetupError keyword arguments): errors of the size a careful user makes
ERRORS: Errors = [
    ("upper arm and forearm each 2 cm long", {"lengths_m": (0.02, 0.02, 0.0)}),
    ("upper arm and forearm each 2 cm short", {"lengths_m": (-0.02, -0.02, 0.0)}),
    ("shoulder 3 cm low", {"shoulder_m": (0.0, 0.0, -0.03)}),
    ("shoulder 3 cm toward the camera", {"shoulder_m": (0.03, 0.0, 0.0)}),
    ("camera turned 1 degree", {"yaw_deg": 1.0}),
]


def parse_error(text: str) -> tuple[str, dict[str, Any]]:
    label, _, rest = text.partition(":")
    if not label or not rest:
        raise SystemExit(f"--error wants label:name=value[,name=value...], got {text!r}")
    # the fields read as the keyword arguments of a call, so that Python's parser, not a comma
    # count, tells the commas between fields from those inside a tuple
    try:
        call = ast.parse(f"f({rest})", mode="eval").body
        if not isinstance(call, ast.Call) or call.args or any(kw.arg is None for kw in call.keywords):
            raise ValueError("not name=value items")
        fields: dict[str, Any] = {str(kw.arg): ast.literal_eval(kw.value) for kw in call.keywords}
    except (ValueError, SyntaxError) as exc:
        raise SystemExit(f"bad --error fields {rest!r}: {exc}") from None
    try:
        SetupError(**fields)
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"bad --error {text!r}: {exc}") from None
    return label, fields


#: The calibration clip (``armtrack calibrate arm``'s routine) for ``--calibrate``.
CALIBRATION_CLIP: dict[str, Any] = {"motion": "calibrate", "speed": 1 / 3, "seconds": 28.0, "seed": 0}


def calibrate(job: tuple[str, dict[str, Any]]) -> tuple[str, ArmCalibration, list[float]]:
    """The calibration of the setup told with one error, and the found shoulder's error (cm):
    along the world axes, then along the camera's line of sight to the shoulder (positive away
    from the camera) and across it."""
    label, fields = job
    seq = make_sequence(SynthOptions(**CALIBRATION_CLIP))
    images = [seq.render(i) for i in range(len(seq))]
    fps = seq.opts.fps
    told = misstate(seq.setup, SetupError(**fields))
    cal = calibrate_arm(lambda: ((im, i / fps, i) for i, im in enumerate(images)), told)
    # where the camera places the found shoulder, against where it places the true one
    found = cal.setup.arm.shoulder_world - cal.setup.camera.position
    truth = seq.setup.arm.shoulder_world - seq.setup.camera.position
    off = found - truth
    along = depth_move(seq.setup, seq.setup.arm.shoulder_world + off)
    across = float(np.linalg.norm(off - along * truth / np.linalg.norm(truth)))
    return label, cal, [100 * float(v) for v in (*off, along, across)]


def run(
    job: tuple[str, dict[str, Any], float, Errors, list[str], dict[str, ArmCalibration]],
) -> dict[str, Any]:
    name, kwargs, speed, errors, assignments, calibrations = job
    seq = make_sequence(SynthOptions(speed=speed, **kwargs))
    frames = [seq.render(i) for i in range(len(seq))]
    options = tracker_options(assignments)
    out: dict[str, Any] = {"sequence": name}
    for label, fields in [("true setup", {}), *errors]:
        told = misstate(seq.setup, SetupError(**fields)) if fields else None
        results = track_sequence(seq, options, images=frames, setup=told).results
        out[label] = score_track(seq, results).to_dict()
        if label in calibrations:
            setup = calibrations[label].applied(told if told is not None else seq.setup)
            results = track_sequence(seq, options, images=frames, setup=setup).results
            out[f"{label}, calibrated"] = score_track(seq, results).to_dict()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speed", type=float, default=1 / 3, help="motion speed factor (1 = natural)")
    ap.add_argument("--error", action="append", default=[], help="label:name=value[,name=value...]")
    ap.add_argument("--option", action="append", default=[], help="a TrackerOptions field, name=value")
    ap.add_argument("--json", default=None, help="write every score to this file")
    ap.add_argument(
        "--calibrate",
        action="store_true",
        help="also track with each setup calibrated by armtrack calibrate arm on a clip of the routine",
    )
    args = ap.parse_args()
    tracker_options(args.option)  # a bad option fails here, not in every worker
    errors = [parse_error(e) for e in args.error] or ERRORS
    labels = [label for label, _ in errors]
    if len(set(labels)) != len(labels) or "true setup" in labels:
        raise SystemExit(f"--error labels must differ from each other and from 'true setup', got {labels}")
    calibrations: dict[str, ArmCalibration] = {}
    with mp.Pool(2, initializer=limit_threads) as pool:
        if args.calibrate:
            print(
                "| setup told the tracker | shoulder found, off by (x, y, z cm) | along the line of sight, "
                "across (cm) | held frames | clip tracked |"
            )
            print("| --- | --- | --- | --- | --- |")
            for label, cal, off in pool.map(calibrate, [("true setup", {}), *errors]):
                calibrations[label] = cal
                share = ", ".join(f"{100 * s:.0f} %" for s in cal.tracked_share)
                print(
                    f"| {label} | {off[0]:+.1f}, {off[1]:+.1f}, {off[2]:+.1f} | {off[3]:+.1f}, {off[4]:.1f} "
                    f"| {len(cal.frames)} | {share} |"
                )
            print()
        jobs = [(n, k, args.speed, errors, args.option, calibrations) for n, k in sequences()]
        rows = pool.map(run, jobs)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)
    base = [float(r["true setup"]["tracked_share"]) for r in rows]
    print(f"{len(rows)} sequences of docs/devset.py at speed {args.speed:.2f}\n")
    print("| setup told the tracker | tracked | difference (points) | no loss | hand RMS, median (cm) |")
    print("| --- | --- | --- | --- | --- |")
    for label in [x for e in ["true setup", *(e[0] for e in errors)] for x in (e, f"{e}, calibrated")]:
        if label not in rows[0]:
            continue
        figs = [r[label] for r in rows]
        shares = [float(d["tracked_share"]) for d in figs]
        diffs = [100 * (s - b) for s, b in zip(shares, base, strict=True)]
        se = statistics.stdev(diffs) / math.sqrt(len(diffs)) if len(diffs) > 1 else float("nan")
        diff = "-" if label == "true setup" else f"{statistics.mean(diffs):+.1f} ± {se:.1f}"
        no_loss = sum(d["time_to_first_loss_s"] is None for d in figs)
        rms = statistics.median(float(d["hand_rms_m"]) for d in figs)
        print(
            f"| {label} | {statistics.mean(shares):.1%} | {diff} | {no_loss} of {len(figs)} "
            f"| {100 * rms:.1f} |"
        )


if __name__ == "__main__":
    main()
