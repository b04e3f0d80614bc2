"""Errors that a user can cause and fix: the CLI prints them as one line and exits non-zero."""

__all__ = ["UserError"]


class UserError(Exception):
    """A mistake in the user's input (a file, a row, a field, a flag).

    The message is one line that names the file, row or field and what was expected. The
    CLI prints it without a traceback and exits with status 2.
    """
