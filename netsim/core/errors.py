"""Errors that reach the user as one line on stderr (exit code 2, or 1 for a disk fault), never as a
traceback."""

import os


class UserError(Exception):
    """Bad input: a file, a field or a flag. The message names it."""


class DiskError(Exception):
    """A write into output directory ``path`` failed for want of space or a working disk (not bad input):
    one line naming the directory and what it keeps (``what``; ``kept`` False once it is removed as
    half-made); the command adds how to resume. Exit code 1."""

    def __init__(self, path, what: str, cause: OSError, kept: bool = True):
        super().__init__(path, what, cause)
        self.path, self.what, self.cause, self.kept = path, what, cause, kept

    def __str__(self) -> str:
        reason = os.strerror(self.cause.errno) if self.cause.errno else " ".join(str(self.cause).split())
        if not self.kept:
            left = "nothing was kept"
        else:
            left = f"{self.what} kept there" if self.what else "what it finished is kept there"
        return f"writing {self.path} failed: {reason}; {left}"
