"""`armtrack calibrate`: placeholder until built."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("calibrate", help="(not yet built)")
    p.set_defaults(func=lambda args: print("armtrack calibrate: not yet built") or 1)
