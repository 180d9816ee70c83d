"""Errors that reach the user as one line on stderr (exit code 2), never as a traceback."""


class UserError(Exception):
    """Bad input: a file, a field or a flag. The message names it."""
