"""A wider development set: 40 synthetic sequences of 8 s, for comparing tracker changes.

Run by hand (about 5 minutes per speed on 2 cores, most of it rendering):
``.venv/bin/python docs/devset.py [--speed 1] [--option redetect_support=None]``.

Reaches with seeds 0-19, the repeat protocol (10 s) with seeds 0-3, and the mocap clips of
``../shared/data/mocap`` from three start times (0, 3 and 6 s into the clip; the 2.5 s
wave-hello clip from 0 only). Outcomes of single sequences swing with small changes (a track
that takes the mirrored branch once stays wrong for seconds), so compare means over the set.
``--option name=value`` sets a ``TrackerOptions`` field (``sub.name=value`` a field of one of
its parts, e.g. ``dynamics.accel_density=100``); the value is a Python literal.
``--synth name=value`` sets a ``SynthOptions`` field of every sequence, e.g. ``other_arm=moving``
(a value that is no Python literal is taken as a string). ``--every 2`` takes every other sequence
(for slow variants such as ``--synth width=1280 --synth height=720``, about 15 minutes).
"""

from __future__ import annotations

import argparse
import ast
import multiprocessing as mp
import statistics
from dataclasses import replace
from pathlib import Path
from typing import Any

from armtrack.eval.bench import limit_threads, score_synthetic
from armtrack.synth.sequence import SynthOptions

MOCAP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"


def sequences() -> list[tuple[str, dict[str, Any]]]:
    out: list[tuple[str, dict[str, Any]]] = []
    out += [(f"reach {s}", {"motion": "reach", "seed": s, "seconds": 8.0}) for s in range(20)]
    out += [(f"repeat {s}", {"motion": "repeat", "seed": s, "seconds": 10.0}) for s in range(4)]
    for seed, start in ((0, 0.0), (1, 6.0), (2, 3.0)):
        for path in sorted(MOCAP.glob("*.bvh")):
            if start > 0 and "wave_hello" in path.stem:
                continue  # a 2.5 s clip
            kwargs = {"motion": "mocap", "bvh": str(path), "seed": seed, "seconds": 8.0, "start_time": start}
            out.append((f"{path.stem} from {start:g} s", kwargs))
    return out


def tracker_options(assignments: list[str]) -> Any:
    from armtrack.tracking.tracker import TrackerOptions

    options = TrackerOptions()
    for item in assignments:
        key, _, text = item.partition("=")
        try:
            value = ast.literal_eval(text)
            if "." in key:
                part, name = key.split(".", 1)
                options = replace(options, **{part: replace(getattr(options, part), **{name: value})})
            else:
                options = replace(options, **{key: value})
        except (ValueError, SyntaxError, TypeError, AttributeError) as exc:
            raise SystemExit(f"bad tracker option {item!r} (name=value, a Python literal): {exc}") from None
    return options


def synth_fields(assignments: list[str]) -> dict[str, Any]:
    """``name=value`` items as ``SynthOptions`` keyword arguments (checked here)."""
    out: dict[str, Any] = {}
    for item in assignments:
        key, _, text = item.partition("=")
        try:
            out[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[key] = text
    SynthOptions(**out).validate()
    return out


def run(job: tuple[str, dict[str, Any], float, list[str]]) -> tuple[str, dict[str, Any]]:
    name, kwargs, speed, assignments = job
    return name, score_synthetic(SynthOptions(speed=speed, **kwargs), tracker_options(assignments)).to_dict()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speed", type=float, default=1 / 3, help="motion speed factor (1 = natural)")
    ap.add_argument("--option", action="append", default=[], help="a TrackerOptions field, name=value")
    ap.add_argument("--synth", action="append", default=[], help="a SynthOptions field, name=value")
    ap.add_argument("--every", type=int, default=1, help="every n-th sequence only (2: 20 of them)")
    args = ap.parse_args()
    tracker_options(args.option)  # a bad option fails here, not in every worker
    extra = synth_fields(args.synth)
    jobs = [(n, {**k, **extra}, args.speed, args.option) for n, k in sequences()[:: max(args.every, 1)]]
    with mp.Pool(2, initializer=limit_threads) as pool:
        results = pool.map(run, jobs)
    for name, d in results:
        share, rms_cm = float(d["tracked_share"]), 100 * float(d["hand_rms_m"])
        print(f"{name:44s} tracked {share:6.1%}  hand RMS {rms_cm:5.1f} cm")
    shares = [float(d["tracked_share"]) for _, d in results]
    no_loss = sum(d["time_to_first_loss_s"] is None for _, d in results)
    rms = statistics.median(float(d["hand_rms_m"]) for _, d in results)
    print(
        f"\nmean tracked share {statistics.mean(shares):.1%} over {len(results)} sequences at speed "
        f"{args.speed:.2f}; no loss in {no_loss}; median hand RMS {100 * rms:.1f} cm"
    )


if __name__ == "__main__":
    main()
