"""Tracker variants compared, paired, on the development set's sequences and on short windows.

Run by hand (on 2 cores about 10 minutes per speed for the default options alone, most of it
rendering, and 3 to 4 more per variant):
``.venv/bin/python docs/windows.py [--speed 1] --variant damped:dynamics.velocity_damping=2.0``.

Each sequence of ``docs/devset.py`` is rendered once and tracked by every variant (``base``, the
default options, always among them): over the whole sequence from the setup's start pose, as
``devset.py`` does, and over windows of ``--window`` seconds every ``--step`` seconds, each
tracked from the true pose at its first frame (``Tracker.start_at``) by a copy of the tracker as
it started the sequence: with the background, the colour models and the body's place learned
there, as a track going since then would have them (learned at a pose in front of the body, the
colour models and the body's place are far worse). A window's
score is its share of frames with the hand tip within 10 cm of the truth (the tracked share of
``armtrack eval``). A track that loses the arm early in a sequence says nothing about the rest
of it; the windows do, so their mean moves less by chance than the sequences' (the paired
standard error is printed next to each difference; the windows of one sequence overlap and are
not independent, so it is computed over the sequences). Also printed: the share
of the windows' wrong frames (hand 10 cm or more off, or unknown) that the tracker reported as
``tracking`` with no reason given, i.e. that its own tests did not catch.
``--variant label:name=value[,name=value...]`` sets ``TrackerOptions`` fields as
``devset.py``'s ``--option`` does; ``--synth name=value`` sets a field of every sequence's
``SynthOptions`` (as in ``devset.py``); ``--json FILE`` writes every score.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import multiprocessing as mp
import statistics
from typing import Any

import numpy as np
from devset import sequences, synth_fields, tracker_options

from armtrack.eval.bench import limit_threads, score_track
from armtrack.eval.metrics import EvalOptions
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.tracker import Tracker

Variant = tuple[str, list[str]]


def parse_variant(text: str) -> Variant:
    label, _, rest = text.partition(":")
    if not label or not rest:
        raise SystemExit(f"--variant wants label:name=value[,name=value...], got {text!r}")
    assignments = [a for a in rest.split(",") if a]
    tracker_options(assignments)  # a bad option fails here, not in every worker
    return label, assignments


def run(job: tuple[str, dict[str, Any], float, list[Variant], float, float]) -> dict[str, Any]:
    name, kwargs, speed, variants, window_s, step_s = job
    seq = make_sequence(SynthOptions(speed=speed, **kwargs))
    frames = [seq.render(i) for i in range(len(seq))]
    fps = seq.opts.fps
    n_bg = seq.setup.background_frames
    win, step = max(int(round(window_s * fps)), 1), max(int(round(step_s * fps)), 1)
    starts = list(range(seq.motion_start_frame, len(seq) - win + 1, step))
    if not starts:
        raise SystemExit(f"{name}: no window of {window_s:g} s fits in the sequence")
    truth = seq.truth
    lost_m = EvalOptions().loss_threshold_m  # what armtrack eval counts as tracked
    out: dict[str, Any] = {"name": name, "starts": starts, "variants": {}}
    for label, assignments in variants:
        options = tracker_options(assignments)
        tracker = Tracker(seq.setup, options)
        results = []
        started = tracker
        for i in range(len(seq)):
            results.append(tracker.process(frames[i], i / fps, i))
            if i == n_bg:
                # the tracker as it starts: background, colour models and the body's place learned
                started = copy.deepcopy(tracker)
        evaluation = score_track(seq, results).to_dict()
        scores = []
        wrong = unflagged = 0
        for s in starts:
            windowed = copy.deepcopy(started)
            windowed.start_at(truth.elbow[s], truth.hand[s])
            good = 0
            for i in range(s, s + win):
                r = windowed.process(frames[i], i / fps, i)
                if r.hand_world is not None and np.linalg.norm(r.hand_world - truth.hand[i]) < lost_m:
                    good += 1
                else:
                    wrong += 1
                    unflagged += r.status == "tracking" and r.reason == ""
            scores.append(good / win)
        out["variants"][label] = {
            "tracked_share": float(evaluation["tracked_share"]),
            "no_loss": evaluation["time_to_first_loss_s"] is None,
            "hand_rms_m": float(evaluation["hand_rms_m"]),
            "windows": scores,
            "wrong_frames": wrong,
            "unflagged": unflagged,
            # over the whole sequence: the mirror check's runs, its switches (the frame's reason)
            # and its time summed over the tracked frames
            "mirror_checks": sum("mirror" in r.stage_ms for r in results),
            "mirror_taken": sum("took the mirror image" in r.reason for r in results),
            "mirror_ms": float(sum(r.stage_ms.get("mirror", 0.0) for r in results[n_bg:])),
            "frames": len(results) - n_bg,
        }
    return out


def paired(a: list[list[float]], b: list[list[float]]) -> tuple[float, float]:
    """Mean of b - a over all items, and its standard error with the items grouped by sequence
    (the windows of one sequence overlap and share its motion, so they are not independent):
    the per-sequence sums of the differences are the independent units (a ratio estimator)."""
    sums = np.array([np.sum(np.asarray(y) - np.asarray(x)) for x, y in zip(a, b, strict=True)])
    counts = np.array([len(x) for x in a], dtype=float)
    mean = float(sums.sum() / counts.sum())
    k = len(sums)
    if k < 2:
        return mean, float("nan")
    resid = sums - mean * counts
    se = math.sqrt(k / (k - 1) * float(np.sum(resid**2))) / float(counts.sum())
    return mean, se


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speed", type=float, default=1 / 3, help="motion speed factor (1 = natural)")
    ap.add_argument("--variant", action="append", default=[], help="label:name=value[,name=value...]")
    ap.add_argument("--window", type=float, default=2.0, help="window length, seconds")
    ap.add_argument("--step", type=float, default=1.0, help="seconds between window starts")
    ap.add_argument("--only", default="", help="only sequences whose name contains this")
    ap.add_argument("--synth", action="append", default=[], help="a SynthOptions field, name=value")
    ap.add_argument("--json", default=None, help="write every score to this file")
    ap.add_argument(
        "--look-offset",
        type=int,
        default=None,
        metavar="N",
        help="each sequence in look N + its seed (looks no choice was tuned on: e.g. 41; --synth "
        "look=-1 gives look seed + 1)",
    )
    args = ap.parse_args()
    variants: list[Variant] = [("base", [])] + [parse_variant(v) for v in args.variant]
    if len({label for label, _ in variants}) != len(variants):
        raise SystemExit("variant labels must differ (and not be 'base')")
    extra = synth_fields(args.synth)

    def look(kwargs: dict[str, Any]) -> dict[str, Any]:
        return {} if args.look_offset is None else {"look": args.look_offset + kwargs["seed"]}

    jobs = [
        (n, {**k, **extra, **look(k)}, args.speed, variants, args.window, args.step)
        for n, k in sequences()
        if args.only in n
    ]
    if not jobs:
        raise SystemExit(f"no sequence's name contains {args.only!r}")
    with mp.Pool(2, initializer=limit_threads) as pool:
        results = pool.map(run, jobs)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"speed": args.speed, "variants": variants, "sequences": results}, fh)
    labels = [label for label, _ in variants]
    print(f"{'sequence':44s} " + " ".join(f"{lb[:14]:>14s}" for lb in labels) + "   (whole, windows)")
    for r in results:
        cells = [r["variants"][lb] for lb in labels]
        print(
            f"{r['name']:44s} "
            + " ".join(f"{c['tracked_share']:6.0%} {statistics.mean(c['windows']):6.0%} " for c in cells)
        )
    print(
        f"\n{len(results)} sequences at speed {args.speed:.2f}, "
        f"windows of {args.window:g} s every {args.step:g} s"
    )
    base = [r["variants"]["base"] for r in results]
    for lb in labels:
        cells = [r["variants"][lb] for r in results]
        shares = [c["tracked_share"] for c in cells]
        wins = [w for c in cells for w in c["windows"]]
        line = (
            f"{lb:14s} whole {statistics.mean(shares):6.1%}  no loss {sum(c['no_loss'] for c in cells):2d}  "
            f"median RMS {100 * statistics.median(c['hand_rms_m'] for c in cells):5.1f} cm  "
            f"windows {statistics.mean(wins):6.1%} ({len(wins)}), "
            f"{sum(c['unflagged'] for c in cells) / max(sum(c['wrong_frames'] for c in cells), 1):.0%} "
            "of their wrong frames unflagged"
        )
        checks = sum(c["mirror_checks"] for c in cells)
        if checks:
            line += (
                f"  mirror checks {checks}, taken {sum(c['mirror_taken'] for c in cells)}, "
                f"{sum(c['mirror_ms'] for c in cells) / sum(c['frames'] for c in cells):.2f} ms/frame"
            )
        if lb != "base":
            dw, sw = paired([c["windows"] for c in base], [c["windows"] for c in cells])
            ds, ss = paired([[c["tracked_share"]] for c in base], [[x] for x in shares])
            line += (
                f"  vs base: whole {100 * ds:+.1f} ± {100 * ss:.1f}, windows {100 * dw:+.1f} ± {100 * sw:.1f}"
            )
        print(line)


if __name__ == "__main__":
    main()
