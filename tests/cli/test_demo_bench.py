"""``armtrack demo``, ``armtrack bench`` and the robustness sweep, on tiny sequences."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest

from armtrack.cli.main import main
from armtrack.errors import UserError
from armtrack.eval.sweep import (
    SeqResult,
    aggregate,
    default_mocap_dir,
    first_failing_speed,
    format_sweep,
    mocap_clips,
    parse_speeds,
    sweep_to_dict,
)

MOCAP = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"
TINY = ["--seconds", "2", "--width", "320", "--height", "240", "--no-progress"]


# ---------------------------------------------------------------------------- demo
def test_demo_prints_the_figures_and_writes_the_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    assert main(["demo", *TINY, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    # 2 s of motion after the 1 s hold at 30 fps: 90 scored frames after 40 of empty room.
    assert re.search(r"frames scored\s+90 \(3\.00 s at 30 fps\)", text)
    rms = re.search(r"hand tip 3D error RMS\s+([0-9.]+) cm", text)
    assert rms is not None and 0.0 < float(rms.group(1)) < 100.0
    fps = re.search(r"tracker: ([0-9]+) frames/s over 90 frames", text)
    assert fps is not None and int(fps.group(1)) > 0
    for name in ("setup.toml", "truth.csv", "track.csv", "video.mp4"):
        assert (out / name).is_file(), name
    assert len(list((out / "frames").glob("*.png"))) == 130
    track_rows = (out / "track.csv").read_text().strip().splitlines()
    assert len(track_rows) == 1 + 90  # header, then the frames from [start] on

    # In memory (no --out), the same seed gives the same figures: the PNG round trip is lossless.
    assert main(["demo", *TINY, "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert ev["n_frames"] == 90
    assert ev["demo"]["frames"] == 130
    assert ev["demo"]["tracker_fps"] > 0
    assert 100 * ev["hand_rms_m"] == pytest.approx(float(rms.group(1)), abs=0.006)
    assert 0.0 <= ev["tracked_share"] <= 1.0


def test_demo_plots_need_out(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", *TINY, "--plots"]) == 2
    assert "--out DIR" in capsys.readouterr().err


# ---------------------------------------------------------------------------- bench
def test_bench_json_times_every_stage(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--json", "--frames", "20", "--warmup", "2", "--repeat", "2"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["frames"] == 20 and r["warmup"] == 2 and r["background_frames"] == 40
    # the same frames tracked twice; the figures are the faster run's
    assert len(r["fps_runs"]) == 2 and r["fps"] == max(r["fps_runs"])
    assert (r["width"], r["height"]) == (640, 480)
    assert r["fps"] > 0
    # fps is frames over the summed per-frame times: the reciprocal of the mean.
    assert r["fps"] * r["frame_ms_mean"] == pytest.approx(1000.0, rel=1e-9)
    assert 0 < r["frame_ms_p50"] <= r["frame_ms_p95"]
    assert set(r["stage_ms"]) >= {"preprocess", "measure", "filter"}
    assert all(v > 0 for v in r["stage_ms"].values())
    # The stages are inside the per-frame path.
    assert sum(r["stage_ms"].values()) <= r["frame_ms_mean"] * 1.001
    assert 0.0 <= r["tracked_share"] <= 1.0
    assert {"cpu_count", "python", "numpy", "opencv"} <= set(r["machine"])
    assert "pinned to CPU core" in r["pinning"] and "OMP_NUM_THREADS" in r["pinning"]


def test_bench_rejects_too_short_seconds(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--frames", "100", "--seconds", "1"]) == 2
    assert "fewer than --warmup 10 + --frames 100" in capsys.readouterr().err


def test_bench_rejects_no_repeat(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--repeat", "0"]) == 2
    assert "--repeat must be at least 1, got 0" in capsys.readouterr().err


def test_bench_refuses_the_other_modes_options(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--sweep", "--seed", "2", "--repeat", "5"]) == 2
    assert "--seed, --repeat apply only to the timing (without --sweep)" in capsys.readouterr().err
    assert main(["bench", "--quick"]) == 2
    assert "--quick applies only to the sweep (--sweep)" in capsys.readouterr().err
    # a default given explicitly, as the parser converts it ("1/3"), is not a mistake: the
    # refusal comes from --frames 0 further on, not from --speed
    assert main(["bench", "--speed", "1/3", "--workers", "2", "--frames", "0"]) == 2
    assert capsys.readouterr().err.strip() == "armtrack: bench: --frames must be at least 1, got 0"


# ---------------------------------------------------------------------------- sweep logic
def _r(
    name: str, speed: float, share: float, loss_at: float | None, rms: float | None, n: int = 100
) -> SeqResult:
    return SeqResult(name, speed, n, share, loss_at, rms, None, None, 1.0, share)  # the hand always in view


def test_sweep_aggregation_and_first_failing_speed() -> None:
    results = [
        # 1/3x: all clean.
        *[_r(f"s{k}", 0.33, 1.0, None, 0.01 + 0.01 * k) for k in range(4)],
        # 1x: exactly half free of loss (not a failure), 95 % of frames tracked.
        _r("s0", 1.0, 1.0, None, 0.02),
        _r("s1", 1.0, 1.0, None, 0.03),
        _r("s2", 1.0, 0.9, 2.0, 0.05),
        _r("s3", 1.0, 0.9, 1.0, None),
        # 1.5x: three of four free of loss, but the pooled tracked share is 3.5/4.5 < 90 %.
        _r("s0", 1.5, 1.0, None, 0.02),
        _r("s1", 1.5, 1.0, None, 0.02),
        _r("s2", 1.5, 1.0, None, 0.02),
        _r("s3", 1.5, 0.5, 0.5, 0.40, n=200),
        # 3x: 99 % of frames tracked but only one sequence of four free of loss.
        _r("s0", 3.0, 1.0, None, 0.02),
        *[_r(f"s{k}", 3.0, 0.9867, 3.0, 0.03) for k in (1, 2, 3)],
    ]
    rows = aggregate(results)
    assert [r.speed for r in rows] == [0.33, 1.0, 1.5, 3.0]
    assert [r.n_sequences for r in rows] == [4, 4, 4, 4]
    assert [r.no_loss_share for r in rows] == [1.0, 0.5, 0.75, 0.25]
    assert rows[0].tracked_share == 1.0
    assert rows[1].tracked_share == pytest.approx(0.95)
    assert rows[2].tracked_share == pytest.approx(400 / 500)  # frame-weighted, not 0.875
    assert rows[3].tracked_share == pytest.approx(0.99, abs=1e-4)
    assert rows[0].hand_rms_median_m == pytest.approx(0.025)
    assert rows[1].hand_rms_median_m == pytest.approx(0.03)  # median of the three known
    assert [r.fails for r in rows] == [False, False, True, True]
    assert first_failing_speed(rows) == 1.5
    table = format_sweep(rows)
    assert "tracking first fails at 1.5x natural speed" in table and "1/3x" in table
    d = sweep_to_dict(rows, results)
    assert d["first_failing_speed"] == 1.5
    assert d["speeds"][3]["no_loss_share"] == 0.25
    json.dumps(d, allow_nan=False)


def test_sweep_holds_everywhere_and_no_rms() -> None:
    rows = aggregate([_r("a", 0.5, 1.0, None, None), _r("a", 2.0, 0.95, None, 0.02)])
    assert first_failing_speed(rows) is None
    assert rows[0].hand_rms_median_m is None
    assert "holds at every speed swept (up to 2x)" in format_sweep(rows)


def test_sweep_pools_the_frames_with_the_hand_in_view() -> None:
    # a: 50 of 100 frames in view, all tracked, and 10 of the other 50 tracked as well
    a = dataclasses.replace(_r("a", 1.0, 0.6, 0.1, 0.2), hand_in_view_share=0.5, tracked_in_view_share=1.0)
    b = dataclasses.replace(
        _r("b", 1.0, 0.9, 0.5, 0.05, n=300), hand_in_view_share=1.0, tracked_in_view_share=0.9
    )
    (row,) = aggregate([a, b])
    # 50 + 300 of the 400 frames in view, 50 + 270 of them tracked (not the 60 + 270 tracked in all)
    assert row.hand_in_view_share == pytest.approx(350 / 400)
    assert row.tracked_in_view_share == pytest.approx(320 / 350)
    assert row.tracked_share == pytest.approx(330 / 400)
    table = format_sweep([row])
    assert re.search(r"^1x\s+2\s+82\.5 %\s+87\.5 %\s+91\.4 %\s", table, re.M)
    # no frame in view: nothing to pool the tracked share over
    (row,) = aggregate([dataclasses.replace(a, hand_in_view_share=0.0, tracked_in_view_share=None)])
    assert row.hand_in_view_share == 0.0 and row.tracked_in_view_share is None
    assert re.search(r"^1x\s+1\s+60\.0 %\s+0\.0 %\s+-\s", format_sweep([row]), re.M)


def test_parse_speeds() -> None:
    assert parse_speeds("1, 1/3,0.5,1") == pytest.approx((1 / 3, 0.5, 1.0))
    with pytest.raises(UserError, match="positive"):
        parse_speeds("0,1")
    with pytest.raises(UserError, match="factors like"):
        parse_speeds("fast")


def test_default_mocap_dir_is_the_shared_data() -> None:
    assert default_mocap_dir().resolve() == MOCAP.resolve()
    assert len(mocap_clips(MOCAP)) >= 2


# ---------------------------------------------------------------------------- sweep end to end
def test_quick_sweep_json_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plot = tmp_path / "sweep.png"
    args = [
        "bench",
        "--sweep",
        "--quick",
        "--speeds",
        "1",
        "--seconds",
        "1",
        "--width",
        "320",
        "--height",
        "240",
    ]
    assert main([*args, "--json", "--plot", str(plot)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["speeds"]) == 1 and d["speeds"][0]["speed"] == 1.0
    names = [s["name"] for s in d["sequences"]]
    clips = [p.stem for p in mocap_clips(MOCAP)[:2]]
    assert names == [*clips, "reach-0"]  # --quick: 2 clips and 1 reach
    assert all(s["n_frames"] == 60 for s in d["sequences"])  # 1 s hold + 1 s motion at 30 fps
    row = d["speeds"][0]
    shares = [s["tracked_share"] for s in d["sequences"]]
    assert row["tracked_share"] == pytest.approx(sum(shares) / 3)
    # pooled over frames, as the tracked share is
    seen = [s["n_frames"] * s["hand_in_view_share"] for s in d["sequences"]]
    frames = sum(s["n_frames"] for s in d["sequences"])
    assert row["hand_in_view_share"] == pytest.approx(sum(seen) / frames)
    seen_tracked = [
        n * s["tracked_in_view_share"] for n, s in zip(seen, d["sequences"], strict=True) if n > 0
    ]
    assert row["tracked_in_view_share"] == pytest.approx(sum(seen_tracked) / sum(seen))
    assert row["fails"] == (row["no_loss_share"] < 0.5 or row["tracked_share"] < 0.9)
    assert d["first_failing_speed"] == (1.0 if row["fails"] else None)
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sweep_without_mocap_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["bench", "--sweep", "--speeds", "2", "--seconds", "1", "--width", "320", "--height", "240"]
    # a folder that is not there is a mistake, told before any sweep
    assert main([*args, "--mocap-dir", str(tmp_path / "none"), "--reaches", "1", "--workers", "1"]) == 2
    assert "--mocap-dir" in capsys.readouterr().err
    (tmp_path / "none").mkdir()
    assert main([*args, "--mocap-dir", str(tmp_path / "none"), "--reaches", "1", "--workers", "1"]) == 0
    cap = capsys.readouterr()
    assert "no mocap clips" in cap.err and "sweeping the reaches only" in cap.err
    assert "robustness sweep over 1 sequences: reach-0" in cap.out
    # tracked, hand in view, tracked in view, no loss
    row = re.search(r"^2x\s+1\s+([0-9.]+) %\s+([0-9.]+) %\s+([0-9.]+) %\s+(0|100) %", cap.out, re.M)
    assert row is not None and all(0.0 <= float(row.group(k)) <= 100.0 for k in (1, 2, 3))


def test_sweep_plot_path_is_checked_before_the_sweep(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A plot name matplotlib cannot write failed only after the whole sweep (minutes)."""
    args = [
        "bench",
        "--sweep",
        "--speeds",
        "2",
        "--seconds",
        "1",
        "--reaches",
        "1",
        "--mocap-dir",
        str(tmp_path),
    ]
    (tmp_path / "dir.png").mkdir()
    for name, why in (("out.xyz", "give a file name ending in one of"), ("dir.png", "is a folder")):
        assert main([*args, "--plot", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert why in err and "robustness sweep" not in err and "Traceback" not in err
