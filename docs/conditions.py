"""How the tracker holds up under capture conditions a real camera brings.

Run by hand (on 2 cores 10 to 12 minutes for the first twelve rows on a quiet day, 2 to 3 more
for the other looks, about 20 for the eight "setup" rows alone on a slow one):
``.venv/bin/python docs/conditions.py``. Tracks the
same four synthetic sequences (reaches with seeds 0-2 and the wave-hello clip, 10 s at the
paper's 1/3 speed, shadows and noise on) under each condition and prints a Markdown table of
the tracked share, the hand-tip RMS error and how many sequences had no loss. The last rows
render the scene as the first does but tell the tracker a setup as a user might measure it,
off by the row's amounts (``armtrack.eval.setup_error``). ``--option name=value`` sets a
``TrackerOptions`` field, as in ``devset.py``; ``--only TEXT`` keeps the conditions whose name
contains it, ``--skip TEXT`` leaves out those whose name does (``--skip setup:`` runs all but the
setup rows; the first row is always kept, to compare with).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics
from pathlib import Path

from devset import tracker_options

from armtrack.eval.bench import limit_threads, score_synthetic
from armtrack.eval.setup_error import SetupError
from armtrack.synth.sequence import SynthOptions

MOCAP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"

SEQUENCES: list[dict[str, object]] = [{"motion": "reach", "seed": s} for s in (0, 1, 2)]
SEQUENCES.append({"motion": "mocap", "bvh": str(MOCAP / "cmu_141_16_wave_hello.bvh")})

#: (condition, SynthOptions keyword arguments, SetupError keyword arguments)
CONDITIONS: list[tuple[str, dict[str, object], dict[str, object]]] = [
    ("as for issue 3 (noise 2 grey levels, gain flicker 1 %, shadows)", {}, {}),
    ("JPEG quality 40", {"jpeg_quality": 40}, {}),
    ("motion blur (8 poses over half the frame time)", {"motion_blur": 8}, {}),
    ("gain flicker 5 % per frame", {"flicker": 0.05}, {}),
    ("sensor noise 4 grey levels", {"noise": 4.0}, {}),
    ("sensor noise 6 grey levels", {"noise": 6.0}, {}),
    ("camera 25 degrees to the side", {"camera_azimuth_deg": 25.0}, {}),
    ("camera at 2 m (1.3 m above)", {"camera_distance": 2.0}, {}),
    ("left arm", {"side": "left"}, {}),
    ("no shadows", {"shadows": False}, {}),
    ("the other arm moving (the clip's own; for reaches a slow sway)", {"other_arm": "moving"}, {}),
    ("long sleeves (the forearm in the shirt's colour)", {"sleeves": "long"}, {}),
    ("other looks (skin, clothes, walls and light drawn per sequence)", {"look": -1}, {}),
    ("JPEG quality 75 (twenty-first session)", {"jpeg_quality": 75}, {}),
    (
        "auto exposure 20 % brighter, white balance 6 % warmer, the person in view (thirtieth session)",
        {"exposure_drift": 0.2, "white_balance_drift": 0.06},
        {},
    ),
    (
        "auto exposure 30 % darker, white balance 10 % cooler (thirtieth session)",
        {"exposure_drift": -0.3, "white_balance_drift": -0.1},
        {},
    ),
    ("setup: upper arm and forearm each measured 2 cm long", {}, {"lengths_m": (0.02, 0.02, 0.0)}),
    ("setup: upper arm and forearm each measured 2 cm short", {}, {"lengths_m": (-0.02, -0.02, 0.0)}),
    ("setup: hand measured 2 cm long", {}, {"lengths_m": (0.0, 0.0, 0.02)}),
    ("setup: diameters measured 20 % thick", {}, {"diameter_scale": 1.2}),
    ("setup: shoulder placed 3 cm toward the camera", {}, {"shoulder_m": (0.03, 0.0, 0.0)}),
    ("setup: shoulder placed 3 cm low", {}, {"shoulder_m": (0.0, 0.0, -0.03)}),
    ("setup: focal length 3 % long", {}, {"focal_scale": 1.03}),
    ("setup: camera turned 1 degree", {}, {"yaw_deg": 1.0}),
    ("image 1280x720, the same field of view (twenty-third session)", {"width": 1280, "height": 720}, {}),
]


def run(job: tuple[int, int, float, list[str]]) -> tuple[int, int, dict[str, object]]:
    ci, si, speed, assignments = job
    _, synth, stated = CONDITIONS[ci]
    options = SynthOptions(speed=speed, seconds=10.0, **{**SEQUENCES[si], **synth})  # type: ignore[arg-type]
    error = SetupError(**stated) if stated else None  # type: ignore[arg-type]
    return ci, si, score_synthetic(options, tracker_options(assignments), error=error).to_dict()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--speed", type=float, default=1 / 3, help="motion speed factor (1 = natural)")
    ap.add_argument("--json", action="store_true", help="print the per-sequence figures as JSON")
    ap.add_argument("--option", action="append", default=[], help="a TrackerOptions field, name=value")
    ap.add_argument("--only", default="", help="only the conditions whose name contains this")
    ap.add_argument("--skip", default=None, help="leave out the conditions whose name contains this")
    args = ap.parse_args()
    tracker_options(args.option)  # a bad option fails here, not in every worker
    chosen = [
        ci
        for ci, (name, _, _) in enumerate(CONDITIONS)
        if ci == 0 or (args.only in name and (args.skip is None or args.skip not in name))
    ]
    jobs = [(ci, si, args.speed, args.option) for ci in chosen for si in range(len(SEQUENCES))]
    with mp.Pool(2, initializer=limit_threads) as pool:
        results = pool.map(run, jobs)
    if args.json:
        rows = [{"condition": CONDITIONS[c][0], "sequence": s, **d} for c, s, d in results]
        print(json.dumps(rows, indent=1))
        return
    print("| condition | tracked (mean) | hand RMS, median (cm) | no loss |")
    print("| --- | --- | --- | --- |")
    for ci in chosen:
        name = CONDITIONS[ci][0]
        figs = [d for c, _, d in results if c == ci]
        shares = [float(d["tracked_share"]) for d in figs]  # type: ignore[arg-type]
        rms = [float(d["hand_rms_m"]) for d in figs]  # type: ignore[arg-type]
        no_loss = sum(d["time_to_first_loss_s"] is None for d in figs)
        print(
            f"| {name} | {statistics.mean(shares):.0%} | {100 * statistics.median(rms):.1f} "
            f"| {no_loss} of {len(figs)} |"
        )


if __name__ == "__main__":
    main()
