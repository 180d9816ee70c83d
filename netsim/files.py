"""Writing result files: atomically (temporary name + rename, so a reader or a resumed command never
sees half a file) into output directories that are created, checked and, if the command then fails
on bad input, removed again (no half-made directory is left behind)."""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from netsim.errors import UserError

TMP_MARK = ".tmp"  # temporary names are NAME.tmpPID, beside their final name


def temporary_name(path: Path) -> Path:
    """Where ``path`` is written before it is renamed into place (same directory, this process)."""
    path = Path(path)
    return path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the body returns, rename it to ``path`` (a file,
    or a new directory the body made there); when it raises, remove it. For writers that need a
    path (parquet, PNG, a directory of parts)."""
    path = Path(path)
    tmp = temporary_name(path)
    _remove(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write text (UTF-8) or bytes to ``path`` atomically. Returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
    return path


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()


def _first_missing(path: Path) -> Path | None:
    """The outermost directory of ``path`` (itself or a parent) that does not exist yet."""
    missing = None
    for p in (path, *path.parents):
        if p.exists():
            break
        missing = p
    return missing


def prepare_dir(path: str | Path, flag: str = "--out") -> Path | None:
    """Create directory ``path`` (and its parents) if needed and check that it is writable; bad
    paths raise a one-line UserError naming ``flag`` and the path. Returns the outermost directory
    created here (None if ``path`` already existed)."""
    path = Path(path)
    created = _first_missing(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise UserError(f"{flag} {path}: exists and is not a directory") from None
    except OSError as exc:
        raise UserError(f"{flag} {path}: cannot create the directory ({exc.strerror or exc})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {path}: the directory is not writable")
    return created


class OutputDir:
    """An output directory being written (see :func:`output_dir`): ``path``, and ``created``, the
    outermost directory made for it by this command (None if it existed, or once kept)."""

    def __init__(self, path: Path, created: Path | None):
        self.path, self.created = path, created

    def keep(self) -> None:
        """Results worth keeping are in the directory (a committed batch, a told trial, a finished
        step): it is not removed from now on, whatever happens (the command resumes from it)."""
        self.created = None


@contextlib.contextmanager
def output_dir(path: str | Path, flag: str = "--out") -> Iterator[OutputDir]:
    """:func:`prepare_dir`, then the body; if the body raises UserError (bad input found after the
    directory was made) before it called :meth:`OutputDir.keep`, the directories created here are
    removed again. Directories that existed before (a run being resumed) are never removed, nor
    anything after other errors or Ctrl-C (the command resumes from what it wrote)."""
    made = OutputDir(Path(path), prepare_dir(path, flag))
    try:
        yield made
    except UserError:
        if made.created is not None:
            shutil.rmtree(made.created, ignore_errors=True)
        raise
