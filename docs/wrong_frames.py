"""Where tracks go wrong: each wrong frame of the sweep's sequences put in one class.

Run by hand (about 2 minutes on 2 cores): ``.venv/bin/python docs/wrong_frames.py [--speed 1]
[--seconds 8] [--option name=value ...]`` (``TrackerOptions`` fields, as in ``devset.py``).
Tracks the speed sweep's nine sequences (the six mocap clips and reaches 0 to 2) from the setup's
start pose and sorts every frame after the start by the first of these that holds:

- ``right``: the hand tip within 10 cm of the truth (the tracked share of ``armtrack eval``);
- ``tip out of view``: the true hand tip outside the image;
- ``elbow``: the elbow 8 cm or more off;
- ``hand image``: the elbow right, the hand tip's image 20 px or more from the true one's;
- ``mirror``: the images right, and the estimate's forearm mirrored in depth (the hand tip moved
  along its camera ray to the other point at the forearm's length from the estimated elbow)
  within 10 cm of the truth: the forearm on the wrong branch;
- ``depth other``: the images right, the hand wrong in depth otherwise.

Prints a Markdown table, a row per sequence and one over all of them.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
from pathlib import Path

import numpy as np
from devset import tracker_options

from armtrack.eval.bench import limit_threads, track_sequence
from armtrack.synth.sequence import SynthOptions, make_sequence
from armtrack.tracking.acquire import _other_root

MOCAP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"
CLASSES = ("right", "tip out of view", "elbow", "hand image", "mirror", "depth other")


def classify_frames(job: tuple[str, dict[str, object], float, float, list[str]]) -> tuple[str, list[str]]:
    name, kwargs, speed, seconds, assignments = job
    seq = make_sequence(SynthOptions(speed=speed, seconds=seconds, **kwargs))  # type: ignore[arg-type]
    camera, truth = seq.setup.camera, seq.truth
    classes = []
    for r in track_sequence(seq, tracker_options(assignments)).results:
        if r.frame < seq.setup.background_frames:
            continue
        i = r.frame
        if r.hand_world is None or r.elbow_world is None:
            classes.append("elbow" if camera.in_image(truth.hand[i][None])[0] else "tip out of view")
            continue
        hand, elbow = np.asarray(r.hand_world), np.asarray(r.elbow_world)
        uv, _ = camera.project(np.stack([hand, truth.hand[i]]))
        # the other point of the hand tip's camera ray at the forearm's length from the elbow
        mirror = _other_root(camera.position, hand, elbow, float(np.linalg.norm(hand - elbow)))
        if np.linalg.norm(hand - truth.hand[i]) < 0.10:
            classes.append("right")
        elif not camera.in_image(truth.hand[i][None])[0]:
            classes.append("tip out of view")
        elif np.linalg.norm(elbow - truth.elbow[i]) >= 0.08:
            classes.append("elbow")
        elif np.linalg.norm(uv[0] - uv[1]) >= 20.0:
            classes.append("hand image")
        elif mirror is not None and np.linalg.norm(mirror - truth.hand[i]) < 0.10:
            classes.append("mirror")
        else:
            classes.append("depth other")
    return name, classes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--speed", type=float, default=1.0, help="motion speed factor (1 = natural)")
    ap.add_argument("--seconds", type=float, default=8.0, help="each sequence's motion, seconds")
    ap.add_argument("--option", action="append", default=[], help="a TrackerOptions field, name=value")
    args = ap.parse_args()
    tracker_options(args.option)  # a bad option fails here, not in every worker
    jobs = [(p.stem, {"motion": "mocap", "bvh": str(p)}) for p in sorted(MOCAP.glob("*.bvh"))]
    jobs += [(f"reach seed {s}", {"motion": "reach", "seed": s}) for s in (0, 1, 2)]
    with mp.Pool(2, initializer=limit_threads) as pool:
        results = pool.map(classify_frames, [(n, k, args.speed, args.seconds, args.option) for n, k in jobs])
    print("| sequence | frames | " + " | ".join(CLASSES) + " |")
    print("| --- | --- |" + " --- |" * len(CLASSES))
    every = [c for _, classes in results for c in classes]
    for name, classes in [*results, ("all", every)]:
        n = max(len(classes), 1)
        cells = " | ".join(f"{100 * classes.count(c) / n:.1f} %" for c in CLASSES)
        print(f"| {name} | {len(classes)} | {cells} |")


if __name__ == "__main__":
    main()
