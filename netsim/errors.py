"""Errors that reach the user as one line on stderr (exit code 2, or 1 for a disk fault), never as a
traceback."""

import os


class UserError(Exception):
    """Bad input: a file, a field or a flag. The message names it."""


class DiskError(Exception):
    """A write into an output directory failed for want of space or a working disk (not bad input):
    one line naming the directory, what it keeps and (added by the command) how to resume; exit code 1."""

    def __init__(self, path, kept: bool, what: str, cause: OSError):
        self.path, self.kept, self.what, self.cause = path, kept, what, cause
        reason = os.strerror(cause.errno) if cause.errno else " ".join(str(cause).split())
        if kept:
            left = f"{what} kept there" if what else "what it finished is kept there"
        else:
            left = "nothing was kept"
        super().__init__(f"writing {path} failed: {reason}; {left}")
