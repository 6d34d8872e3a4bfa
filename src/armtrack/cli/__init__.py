"""The ``armtrack`` command line: one module per subcommand, each with ``register``."""

from __future__ import annotations

import argparse


class DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, but not the empty ones (None, False) whose meaning the help
    text gives, nor where the help text names its own default."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False or "(default:" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)
