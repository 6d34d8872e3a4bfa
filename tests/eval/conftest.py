"""Fixtures of the evaluation tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from eval_seq import Seq, make_seq


@pytest.fixture
def seq(tmp_path: Path) -> Seq:
    """A synthetic sequence folder (setup.toml, truth.csv with marks) under ``tmp_path``."""
    return make_seq(tmp_path)
