"""Every command's ``--help`` prints its usage (argparse formats each help string with ``%``, so a
bare percent sign in one crashes the whole page)."""

from __future__ import annotations

import argparse
import re

import pytest

from armtrack.cli.main import COMMANDS, build_parser, main

Parsers = list[tuple[list[str], argparse.ArgumentParser]]


def _parsers(parser: argparse.ArgumentParser, path: list[str]) -> Parsers:
    """The parser and its subcommands' parsers, at any depth, with the words that reach each."""
    found = [(path, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found += _parsers(sub, [*path, name])
    return found


def test_every_command_is_reached() -> None:
    paths = [p for p, _ in _parsers(build_parser(), [])]
    assert {p[0] for p in paths if p} == set(COMMANDS)


@pytest.mark.parametrize("path", [p for p, _ in _parsers(build_parser(), [])], ids=" ".join)
def test_help_prints_the_usage(path: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main([*path, "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: armtrack")
    # a default shows once, and an empty one (None, False) not at all
    assert not re.search(r"\(default: [^()]*\) \(default:", " ".join(out.split()))
    assert "(default: None)" not in out and "(default: False)" not in out
    if "--shadows {" in out:
        # the percent sign of a help string comes through once
        assert "more than 20% of the arm" in " ".join(out.split())
