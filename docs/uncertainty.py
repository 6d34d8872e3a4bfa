"""How honest the hand tip's reported standard deviations are, over the development set.

Run by hand (about 5 minutes per variant on 2 cores):
``.venv/bin/python docs/uncertainty.py [--speed 1] [--synth name=value] [--variant
label:name=value,...]``.

Tracks the sequences of ``docs/devset.py`` whole with the default options and with each variant
(``TrackerOptions`` fields as there, e.g. ``filter:uncertainty.spread_scale=1.0,
uncertainty.mirror_images=False`` for the filter's own spread), and pools over all their tracked
frames the figures of ``armtrack eval`` (``hand_std_within_2_share``, ``hand_std_z_median``,
``hand_std_auc``), split into the frames within 10 cm of the truth and the others, with the
median reported spread (the RMS of the three standard deviations) of each.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np
from devset import sequences, synth_fields, tracker_options

from armtrack.eval.bench import limit_threads, track_sequence
from armtrack.eval.metrics import EvalOptions, std_honesty
from armtrack.synth.sequence import SynthOptions, make_sequence


def run(job: tuple[str, dict, float, list[tuple[str, list[str]]]]) -> dict[str, np.ndarray]:
    name, kwargs, speed, variants = job
    seq = make_sequence(SynthOptions(speed=speed, **kwargs))
    images = [seq.render(i) for i in range(len(seq))]
    out = {}
    for label, assignments in variants:
        results = track_sequence(seq, tracker_options(assignments), images=images).results
        rows = [
            (r.hand_world - seq.truth.hand[r.frame], r.hand_std_world)
            for r in results
            if r.frame >= seq.motion_start_frame and r.hand_world is not None and r.hand_std_world is not None
        ]
        out[label] = np.array(rows).reshape(-1, 2, 3)
    return out


def figures(rows: np.ndarray) -> str:
    err, std = rows[:, 0], rows[:, 1]
    keep = np.all(std > 0, axis=1)
    err, std = err[keep], std[keep]
    spread = np.sqrt(np.mean(std**2, axis=1))
    right = np.linalg.norm(err, axis=1) < EvalOptions().loss_threshold_m
    within_2, z_median, auc = std_honesty(err, std, right)
    parts = [f"{len(err):6d} frames: within 2 std {within_2:6.1%}, median z {z_median:5.2f}"]
    for what, m in (("right", right), ("wrong", ~right)):
        if m.any():
            w, z, _ = std_honesty(err[m], std[m], right[m])
            parts.append(
                f"{what} ({np.mean(m):4.0%}) {w:6.1%} z {z:5.2f} std {100 * np.median(spread[m]):5.1f} cm"
            )
    parts.append("AUC -" if auc is None else f"AUC {auc:.3f}")
    return "; ".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speed", type=float, default=1 / 3, help="motion speed factor (1 = natural)")
    ap.add_argument("--synth", action="append", default=[], help="a SynthOptions field, name=value")
    ap.add_argument("--variant", action="append", default=[], help="label:name=value,... (TrackerOptions)")
    args = ap.parse_args()
    variants = [("default", [])]
    for text in args.variant:
        label, _, rest = text.partition(":")
        variants.append((label, [a for a in rest.split(",") if a]))
    for _, assignments in variants:
        tracker_options(assignments)  # a bad option fails here, not in every worker
    extra = synth_fields(args.synth)
    jobs = [(n, {**k, **extra}, args.speed, variants) for n, k in sequences()]
    with mp.Pool(2, initializer=limit_threads) as pool:
        results = pool.map(run, jobs)
    print(f"{len(jobs)} sequences at speed {args.speed:.2f}")
    for label, _ in variants:
        print(f"{label:12s} {figures(np.concatenate([r[label] for r in results]))}")


if __name__ == "__main__":
    main()
