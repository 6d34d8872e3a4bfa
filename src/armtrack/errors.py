"""Errors that are the user's to fix: the CLI prints them as one line and exits with status 2."""


class UserError(Exception):
    """A mistake in the user's input (a file, an option): one clear line, no traceback."""


class SetupError(UserError):
    """A bad setup file: the message names the file, section, key, what was expected and found."""


class SetupWarning(UserWarning):
    """Something in a setup file that is read past (an unknown table or key): the CLI prints it
    as one ``armtrack: warning:`` line and goes on."""
