"""The guided pose: measured distances and angles to a camera rotation and position."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

from armtrack.calib.guided import GuidedAnswers, answers_reader, ask_guided, pose_from_answers, stream_reader
from armtrack.calib.pose import rotation_angle_deg
from armtrack.errors import UserError
from armtrack.io.setup import paper_camera

DEFAULTS = GuidedAnswers(distance_m=1.126, height_m=0.65)


def test_tilt_30_pan_0_rotation() -> None:
    world2cam, position = pose_from_answers(GuidedAnswers(1.3, 0.65, 0.0, tilt_deg=30.0, pan_deg=0.0))
    np.testing.assert_allclose(position, [1.3, 0.0, 0.65])
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    # Rows: image right = +y (the person's left), image down, optical axis 30 deg below -x.
    expected = np.array([[0.0, 1.0, 0.0], [s, 0.0, -c], [-c, 0.0, -s]])
    np.testing.assert_allclose(world2cam, expected, atol=1e-12)


def test_pan_turns_the_axis_toward_the_persons_right() -> None:
    world2cam, _ = pose_from_answers(GuidedAnswers(1.0, 0.5, 0.0, tilt_deg=20.0, pan_deg=10.0))
    axis = world2cam[2]
    assert math.degrees(math.atan2(-axis[1], -axis[0])) == pytest.approx(10.0)
    assert math.degrees(math.asin(-axis[2])) == pytest.approx(20.0)
    assert axis[1] < 0  # toward -y, the right of a person facing +x
    assert abs(world2cam[0, 2]) < 1e-12  # no roll: image x stays level


def test_look_at_matches_the_paper_camera() -> None:
    paper = paper_camera()
    world2cam, position = pose_from_answers(GuidedAnswers(*paper.position[[0, 2]], sideways_m=0.0))
    assert rotation_angle_deg(world2cam, paper.world2cam) < 1e-9
    np.testing.assert_allclose(position, paper.position)


def test_look_at_with_offset_puts_the_shoulder_on_the_axis() -> None:
    shoulder = np.array([0.0, 0.1, 0.2])
    world2cam, position = pose_from_answers(GuidedAnswers(1.0, 0.4, -0.3), shoulder_world=shoulder)
    np.testing.assert_allclose(position, [1.0, -0.2, 0.6])
    to_shoulder = (shoulder - position) / np.linalg.norm(shoulder - position)
    np.testing.assert_allclose(world2cam[2], to_shoulder, atol=1e-12)


def test_impossible_placements_are_user_errors() -> None:
    with pytest.raises(UserError, match="tilt"):
        pose_from_answers(GuidedAnswers(1.0, 0.5, tilt_deg=90.0))
    with pytest.raises(UserError, match="straight above"):
        pose_from_answers(GuidedAnswers(0.0, 1.0))
    # at the shoulder, tilted or pointing at it (0,0,0,0 used to give a camera at the shoulder)
    for tilt in (0.0, None):
        with pytest.raises(UserError, match="3 cm from the shoulder: it must be at least 20 cm"):
            pose_from_answers(GuidedAnswers(0.03, 0.0, tilt_deg=tilt))


def test_dialogue_takes_defaults_on_enter_and_look() -> None:
    out = io.StringIO()
    answers = ask_guided(DEFAULTS, read=stream_reader(io.StringIO("1.2\n\n-0.1\nlook\n")), out=out)
    assert answers == GuidedAnswers(1.2, 0.65, -0.1, None, 0.0)
    text = out.getvalue()
    assert "[1.126]" in text and "[look]" in text
    assert "Pan" not in text  # pointing at the shoulder fixes the pan


def test_dialogue_retries_a_bad_answer_then_uses_tilt_and_pan() -> None:
    out = io.StringIO()
    answers = ask_guided(DEFAULTS, read=stream_reader(io.StringIO("abc\n1.3\n0.7\n0\n25\n-5\n")), out=out)
    assert answers == GuidedAnswers(1.3, 0.7, 0.0, 25.0, -5.0)
    assert "not a number: 'abc'" in out.getvalue()


def test_dialogue_gives_up_after_three_bad_answers() -> None:
    with pytest.raises(UserError, match="not a number"):
        ask_guided(DEFAULTS, read=stream_reader(io.StringIO("a\nb\nc\n")), out=io.StringIO())


def test_end_of_input_keeps_the_remaining_defaults() -> None:
    answers = ask_guided(DEFAULTS, read=stream_reader(io.StringIO("1.5\n")), out=io.StringIO())
    assert answers == GuidedAnswers(1.5, 0.65, 0.0, None, 0.0)


def test_answers_string_in_order() -> None:
    answers = ask_guided(DEFAULTS, read=answers_reader("1.3,0.65,0,30,0"), out=io.StringIO(), attempts=1)
    assert answers == GuidedAnswers(1.3, 0.65, 0.0, 30.0, 0.0)
    with pytest.raises(UserError, match="negative"):
        ask_guided(DEFAULTS, read=answers_reader("-1"), out=io.StringIO(), attempts=1)


def test_more_answers_than_questions_is_a_user_error() -> None:
    with pytest.raises(UserError, match="at most 5 answers"):
        answers_reader("1.2,0.6,0,10,0,7")
    # a pan after "look" (or after a blank tilt that keeps "look") was read past without a word
    for tilt in ("look", ""):
        read = answers_reader(f"1.13,0.65,0,{tilt},10")
        ask_guided(DEFAULTS, read=read, out=io.StringIO(), attempts=1)
        assert read.left == ["10"]
    read = answers_reader("1.13,0.65,0,20,10")
    ask_guided(DEFAULTS, read=read, out=io.StringIO(), attempts=1)
    assert read.left == []
