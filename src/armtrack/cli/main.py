"""Entry point of the ``armtrack`` console script."""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from typing import TextIO

from armtrack import __version__
from armtrack.errors import SetupWarning, UserError

#: Subcommand modules under armtrack.cli; each defines ``register(subparsers)`` that adds a
#: parser whose ``func`` default takes the parsed arguments and returns an exit status.
COMMANDS = ("synth", "eval", "track", "demo", "bench", "calibrate")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armtrack",
        description="Track a human arm in 3D from one camera (units: metres, radians, pixels, seconds).",
    )
    parser.add_argument("--version", action="version", version=f"armtrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"armtrack.cli.cmd_{name}")
        module.register(sub)
    return parser


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """A :class:`SetupWarning` as one ``armtrack: warning:`` line; others as Python shows them."""
    if issubclass(category, SetupWarning):
        print(f"armtrack: warning: {message}", file=sys.stderr)
    else:
        _python_show_warning(message, category, filename, lineno, file, line)


_python_show_warning = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return int(args.func(args) or 0)
    except UserError as exc:
        print(f"armtrack: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("armtrack: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (e.g. `| head`): stop quietly, as Unix tools do
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
