"""Board geometry, corner detection accuracy and the canonical corner order."""

from __future__ import annotations

import numpy as np
import pytest
from calib_scenes import INTRINSICS_BOARD, RenderedView

from armtrack.calib.checkerboard import Board, canonical_order, find_corners, parse_board
from armtrack.errors import UserError


def test_parse_board_reads_inner_corners_and_square() -> None:
    board = parse_board(" 9x6 ", 0.025)
    assert (board.cols, board.rows, board.square_m) == (9, 6, 0.025)
    assert board.pattern_size == (9, 6)
    # Corner k is column k % cols, row k // cols, spaced one square apart.
    np.testing.assert_allclose(board.pts_board[10], [0.025, 0.025, 0.0])
    np.testing.assert_allclose(board.pts_board[-1], [8 * 0.025, 5 * 0.025, 0.0])


@pytest.mark.parametrize(
    ("text", "square", "message"),
    [
        ("9-6", 0.025, "COLSxROWS"),
        ("9", 0.025, "COLSxROWS"),
        ("1x6", 0.025, "at least 2x2"),
        ("9x6", 0.0, "positive"),
        ("9x6", 25.0, "metres"),
    ],
)
def test_parse_board_rejects_bad_text_in_one_line(text: str, square: float, message: str) -> None:
    with pytest.raises(UserError, match=message) as info:
        parse_board(text, square)
    assert "\n" not in str(info.value)


def test_corners_are_found_to_a_tenth_of_a_pixel(intrinsic_views: list[RenderedView]) -> None:
    errors = []
    for view in intrinsic_views:
        uv = find_corners(view.image, INTRINSICS_BOARD)
        assert uv is not None
        uv, certain = canonical_order(view.image, uv, INTRINSICS_BOARD)
        assert certain
        errors.append(np.linalg.norm(uv - view.uv_true_px, axis=1))
    err = np.concatenate(errors)
    # Measured: RMS 0.083 px, max 0.33 px over 648 corners (blur 0.7 px, noise 2 grey levels);
    # the SB detector alone gives 0.14 px RMS.
    assert np.sqrt(np.mean(err**2)) < 0.11
    assert err.max() < 0.5


@pytest.mark.parametrize("reorder", ["reversed", "mirrored", "mirrored_reversed"])
def test_canonical_order_undoes_any_detector_order(intrinsic_views: list[RenderedView], reorder: str) -> None:
    board = INTRINSICS_BOARD
    view = intrinsic_views[7]  # the board turned 90 degrees in the image
    grid = view.uv_true_px.reshape(board.rows, board.cols, 2)
    given = {
        "reversed": grid.reshape(-1, 2)[::-1],
        "mirrored": grid[::-1].reshape(-1, 2),
        "mirrored_reversed": grid[::-1].reshape(-1, 2)[::-1],
    }[reorder]
    uv, certain = canonical_order(view.image, given, board)
    assert certain
    assert np.abs(uv - view.uv_true_px).max() < 1e-9


def test_even_board_order_is_reported_uncertain() -> None:
    board = Board(8, 6, 0.03)
    uv = board.pts_board[:, :2] * 1000 + 100  # a front view, already right-handed
    image = np.full((400, 500), 128, np.uint8)
    out, certain = canonical_order(image, uv, board)
    assert not certain
    np.testing.assert_array_equal(out, uv)


def test_no_board_gives_none() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (240, 320), dtype=np.uint8)
    assert find_corners(image, INTRINSICS_BOARD) is None
