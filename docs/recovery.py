"""Issue-4 recovery: how soon the tracker finds the arm again after a cut or after it leaves.

Run by hand (about two minutes on 2 cores): ``.venv/bin/python docs/recovery.py [--speed 1]
[--option name=value ...]`` (``TrackerOptions`` fields, as in ``devset.py``).
Reaches with seeds 0-2, 8 s each; at 3 s into the motion the arm either jumps to another pose
(``cut_at``, back to the reach later) or leaves the view for a second (``leave_at``). Prints, per
sequence, the frames tracked, the loss episodes (runs of frames with the hand 10 cm or more
off), the longest time from a loss to the next tracked frame (and the same less the time the
hand tip spent out of the image), and whether the track ends lost.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

from devset import tracker_options

from armtrack.eval.bench import limit_threads, score_synthetic
from armtrack.synth.sequence import SynthOptions


def run(
    job: tuple[str, int, float, list[str]],
) -> tuple[tuple[str, int, float, list[str]], dict[str, object]]:
    kind, seed, speed, assignments = job
    event = {"cut_at": 3.0} if kind == "cut" else {"leave_at": 3.0}
    options = SynthOptions(motion="reach", seconds=8.0, speed=speed, seed=seed, **event)  # type: ignore[arg-type]
    return job, score_synthetic(options, tracker_options(assignments)).to_dict()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speed", type=float, default=1.0, help="motion speed factor (1 = natural)")
    ap.add_argument("--option", action="append", default=[], help="a TrackerOptions field, name=value")
    args = ap.parse_args()
    tracker_options(args.option)  # a bad option fails here, not in every worker
    jobs = [(kind, seed, args.speed, args.option) for kind in ("cut", "leave") for seed in (0, 1, 2)]
    with mp.Pool(2, initializer=limit_threads) as pool:
        results = pool.map(run, jobs)
    print(
        "| event | seed | tracked | loss episodes | longest recovery (s) "
        "| the same, less the time the hand is out of view (s) | lost at the end |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for (kind, seed, _, _), d in results:
        share = float(d["tracked_share"])  # type: ignore[arg-type]
        recovery, in_view = (
            "-" if v is None else f"{float(v):.2f}"  # type: ignore[arg-type]
            for v in (d["longest_recovery_s"], d["longest_recovery_in_view_s"])
        )
        end = "yes" if d["lost_at_end"] else "no"
        print(f"| {kind} | {seed} | {share:.0%} | {d['loss_episodes']} | {recovery} | {in_view} | {end} |")


if __name__ == "__main__":
    main()
