"""`armtrack track`: placeholder until built."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("track", help="(not yet built)")
    p.set_defaults(func=lambda args: print("armtrack track: not yet built") or 1)
