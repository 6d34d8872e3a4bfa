"""Issue-3 figures: track synthetic sequences at the paper's pace and score them.

Run by hand (a few minutes on 2 cores): ``.venv/bin/python docs/figures.py [--speed 0.333]
[--option name=value ...]`` (``TrackerOptions`` fields, as in ``devset.py``).
Prints a Markdown table of the evaluation figures per sequence and over all of them.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from pathlib import Path

from devset import tracker_options

from armtrack.eval.bench import limit_threads, score_synthetic
from armtrack.synth.sequence import SynthOptions

MOCAP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"

#: (name, SynthOptions keyword arguments)
SEQUENCES = [
    ("reach seed 0", {"motion": "reach", "seed": 0, "seconds": 12.0}),
    ("reach seed 1", {"motion": "reach", "seed": 1, "seconds": 12.0}),
    ("reach seed 2", {"motion": "reach", "seed": 2, "seconds": 12.0}),
    ("repeat", {"motion": "repeat", "seed": 0, "seconds": 40.0}),
    *[
        (f"mocap {name}", {"motion": "mocap", "bvh": str(MOCAP / f"{name}.bvh"), "seconds": 12.0})
        for name in (
            "cmu_02_05_punch_strike_ccrig",
            "cmu_02_06_lift_arm_ccrig",
            "cmu_02_10_wash_self_ccrig",
            "cmu_13_26_direct_traffic_wave",
            "cmu_13_29_jumping_jacks_twists",
            "cmu_141_16_wave_hello",
        )
    ],
]


def run(job: tuple[str, dict[str, object], float, list[str]]) -> tuple[str, dict[str, object]]:
    name, kwargs, speed, assignments = job
    options = SynthOptions(speed=speed, **kwargs)  # type: ignore[arg-type]
    return name, score_synthetic(options, tracker_options(assignments)).to_dict()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--speed", type=float, default=1 / 3, help="motion speed factor (1 = natural)")
    ap.add_argument("--json", action="store_true", help="print the per-sequence figures as JSON")
    ap.add_argument("--option", action="append", default=[], help="a TrackerOptions field, name=value")
    args = ap.parse_args()
    tracker_options(args.option)  # a bad option fails here, not in every worker
    with mp.Pool(2, initializer=limit_threads) as pool:
        results = pool.map(run, [(n, k, args.speed, args.option) for n, k in SEQUENCES])
    if args.json:
        print(json.dumps(dict(results), indent=1))
        return
    print(
        "| sequence | hand RMS (cm) | LOS max (%) | LOS p95 (%) | tracked | hand in view | tracked in view "
        "| first loss (s) | repeatability (cm) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")

    def cell(v: object, scale: float = 1.0, fmt: str = "{:.1f}") -> str:
        return "never" if v is None else fmt.format(float(v) * scale)  # type: ignore[arg-type]

    def pct(v: object) -> str:
        return "-" if v is None else f"{100 * float(v):.0f} %"  # type: ignore[arg-type]

    for name, d in results:
        rep = d.get("repeatability_std_m")
        print(
            f"| {name} | {cell(d['hand_rms_m'], 100)} | {cell(d['los_max_pct'])} | {cell(d['los_p95_pct'])} "
            f"| {pct(d['tracked_share'])} | {pct(d['hand_in_view_share'])} "
            f"| {pct(d['tracked_in_view_share'])} | {cell(d['time_to_first_loss_s'])} "
            f"| {'-' if rep is None else cell(rep, 100)} |"
        )
    shares = [float(d["tracked_share"]) for _, d in results]  # type: ignore[arg-type]
    no_loss = sum(d["time_to_first_loss_s"] is None for _, d in results)
    seen = [d["tracked_in_view_share"] for _, d in results if d["tracked_in_view_share"] is not None]
    in_view = f"{sum(seen) / len(seen):.1%}" if seen else "-"
    print(
        f"\nmean tracked share {sum(shares) / len(shares):.1%} "
        f"({in_view} of the frames with the hand in view, mean over sequences); "
        f"no loss in {no_loss} of {len(results)} sequences"
    )


if __name__ == "__main__":
    main()
