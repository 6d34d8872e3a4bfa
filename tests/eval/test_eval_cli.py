"""`armtrack eval` end to end: table, JSON, plots and user errors."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from eval_seq import START, Seq

from armtrack.cli.main import main

KEYS = {
    "n_frames", "fps", "duration_s", "hand_rms_m", "hand_median_m", "hand_max_m", "elbow_rms_m",
    "elbow_median_m", "elbow_max_m", "los_max_pct", "los_p95_pct", "los_mean_pct", "camera_to_shoulder_m",
    "loss_threshold_m", "tracked_share", "hand_in_view_share", "tracked_in_view_share",
    "status_tracking_share", "status_lost_share",
    "time_to_first_loss_s", "loss_episodes", "longest_recovery_s",
    "longest_recovery_in_view_s", "lost_at_end", "marks",
    "repeatability_std_m", "jitter_std_m", "jitter_std_axes_m",
    "hand_std_within_2_share", "hand_std_z_median", "hand_std_auc",
}  # fmt: skip


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(["eval", *argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_json_has_the_figures(seq: Seq, tmp_path, capsys):
    track = seq.write_track(tmp_path / "t.csv", seq.hand + [0.02, 0.0, 0.0])
    rc, out, err = _run(capsys, str(track), str(seq.dir), "--json")
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert set(d) == KEYS
    assert d["hand_rms_m"] == pytest.approx(0.02, abs=1e-9)
    assert d["tracked_share"] == 1.0 and d["time_to_first_loss_s"] is None
    assert [m["mark"] for m in d["marks"]] == [0, 1, 2, 3]
    mark_keys = {"mark", "rounds", "std_3d_m", "std_axes_m", "offset_m", "points", "truth_centroid"}
    assert set(d["marks"][0]) == mark_keys
    assert d["marks"][0]["rounds"] == 4 and len(d["marks"][0]["points"]) == 4


def test_empty_track_json_uses_null(seq: Seq, tmp_path, capsys):
    track = seq.write_track(tmp_path / "t.csv", np.full_like(seq.hand, np.nan))
    rc, out, _ = _run(capsys, str(track), str(seq.dir), "--json")
    d = json.loads(out)
    assert rc == 0 and d["hand_rms_m"] is None and d["tracked_share"] == 0.0 and d["lost_at_end"] is True
    assert "NaN" not in out


def test_table_and_truth_setup_options(seq: Seq, tmp_path, capsys):
    hand = seq.hand.copy()
    hand[100:130] += [0.0, 0.0, 0.2]
    track = seq.write_track(tmp_path / "t.csv", hand)
    rc, out, _ = _run(capsys, str(track), str(seq.dir))
    assert rc == 0
    lines = out.splitlines()
    assert lines[1].split() == ["figure", "armtrack", "paper"]
    los = next(line for line in lines if line.startswith("line-of-sight error max"))
    assert los.rstrip().endswith("8 %")
    tracked = next(line for line in lines if line.startswith("tracked (hand error < 10 cm)"))
    assert f"{100 * (1 - 30 / 720):.2f} %" in tracked
    # the test sequence keeps the hand in view throughout
    in_view = next(line for line in lines if line.strip().startswith("hand in view / tracked while in view"))
    assert in_view.rstrip().endswith(f"100.00 % / {100 * (1 - 30 / 720):.2f} %")
    first = next(line for line in lines if line.startswith("time to first loss"))
    assert f"{90 / 30:.2f} s" in first
    rc2, out2, _ = _run(
        capsys, str(track), "--truth", str(seq.dir / "truth.csv"), "--setup", str(seq.dir / "setup.toml")
    )
    assert rc2 == 0 and out2 == out


def test_plots_are_written(seq: Seq, tmp_path, capsys):
    track = seq.write_track(tmp_path / "t.csv", seq.hand + [0.01, -0.01, 0.0])
    plots = tmp_path / "plots"
    rc, out, _ = _run(capsys, str(track), str(seq.dir), "--json", "--plots", str(plots))
    assert rc == 0
    json.loads(out)  # the plots do not disturb the JSON on stdout
    for name in ("error.png", "xyz.png", "repeatability.png"):
        data = (plots / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    # with reported standard deviations, xyz.png draws the band of 2 of them around the track
    banded = seq.write_track(
        tmp_path / "b.csv", seq.hand + [0.01, -0.01, 0.0], hand_std=np.full(seq.hand.shape, 0.02)
    )
    rc, _, _ = _run(capsys, str(banded), str(seq.dir), "--plots", str(tmp_path / "banded"))
    assert rc == 0

    # the band is the track's colour (C0, #1f77b4) at 20 % over white: BGR (240, 228, 210)
    def tinted(path):
        image = cv2.imread(str(path)).astype(int)
        return float(np.mean(np.all(np.abs(image - [240, 228, 210]) <= 3, axis=2)))

    assert tinted(tmp_path / "banded" / "xyz.png") > 0.02 and tinted(plots / "xyz.png") < 0.001


@pytest.mark.parametrize(
    "case",
    ["no-track", "no-seq", "nothing", "missing-column", "bad-threshold", "bad-setup"],
)
def test_user_errors_exit_2_with_one_line(seq: Seq, tmp_path, capsys, case):
    track = seq.write_track(tmp_path / "t.csv", seq.hand)
    argv = {
        "no-track": [str(tmp_path / "none.csv"), str(seq.dir)],
        "no-seq": [str(track), str(tmp_path / "nowhere")],
        "nothing": [str(track)],
        "missing-column": [str(tmp_path / "cut.csv"), str(seq.dir)],
        "bad-threshold": [str(track), str(seq.dir), "--loss-threshold", "-1"],
        "bad-setup": [str(track), "--truth", str(seq.dir / "truth.csv"), "--setup", str(track)],
    }[case]
    lines = track.read_text().splitlines()
    (tmp_path / "cut.csv").write_text("\n".join(line.replace("hand_z", "hand_q") for line in lines) + "\n")
    rc, out, err = _run(capsys, *argv)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("armtrack: ")
    expected = {
        "no-track": "file not found",
        "no-seq": "sequence folder not found",
        "nothing": "give SEQ_DIR",
        "missing-column": "missing column(s) hand_z",
        "bad-threshold": "--loss-threshold must be",
        "bad-setup": "not valid TOML",
    }[case]
    assert expected in err


def test_help_states_defaults(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "(default: 0.1)" in out and "(default: 0.3)" in out and "metres" in out


def test_plots_into_a_file_is_refused_before_scoring(seq: Seq, tmp_path, capsys):
    track = seq.write_track(tmp_path / "t.csv", seq.hand)
    (tmp_path / "notes.txt").write_text("", encoding="utf-8")
    rc, out, err = _run(capsys, str(track), str(seq.dir), "--plots", str(tmp_path / "notes.txt"))
    assert rc == 2 and out == ""
    assert "Traceback" not in err and "is a file: give a folder" in err


def test_a_track_that_does_not_cover_the_truth_is_warned_of(seq: Seq, tmp_path, capsys):
    """Scored all the same (a missing row is a lost frame), with a warning on stderr: rows missing,
    rows for frames the truth lacks (another sequence's track), no rows at all."""
    late = seq.write_track(tmp_path / "late.csv", seq.hand, first=len(seq.frame) - 10)
    rc, out, err = _run(capsys, str(late), str(seq.dir), "--json")
    scored = len(seq.frame) - START
    assert rc == 0 and json.loads(out)["tracked_share"] == pytest.approx(10 / scored)
    assert f"no row for {scored - 10} of the {scored} frames scored" in err
    other = tmp_path / "other.csv"
    text = late.read_text(encoding="utf-8").splitlines()
    # the same rows, then rows beyond the truth's last frame
    extra = [",".join([str(len(seq.frame) + k), *line.split(",")[1:]]) for k, line in enumerate(text[1:4])]
    other.write_text("\n".join([*text, *extra]) + "\n", encoding="utf-8")
    rc, _, err = _run(capsys, str(other), str(seq.dir), "--json")
    assert rc == 0 and "3 of the track's 13 rows are for frames the truth does not have" in err
    empty = tmp_path / "empty.csv"
    empty.write_text(text[0] + "\n", encoding="utf-8")
    rc, out, err = _run(capsys, str(empty), str(seq.dir), "--json")
    assert rc == 0 and json.loads(out)["tracked_share"] == 0.0
    assert "the track has no rows" in err
