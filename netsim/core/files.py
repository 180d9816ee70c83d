"""Writing result files: atomically (temporary name + rename, so a reader or a resumed command never
sees half a file) into output directories that are created, checked and, if the command then fails
on bad input, removed again (no half-made directory is left behind)."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from netsim.core import ownership
from netsim.core.errors import DiskError, UserError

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


def load_yaml(text: str) -> Any:
    """``yaml.safe_load(text)`` parsed by libyaml when PyYAML has it (the same values: the tags are
    resolved and the objects built by PyYAML's Python code either way; several times faster)."""
    import yaml

    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def dump_yaml(data: Any, **kwargs: Any) -> str:
    """``yaml.safe_dump(data, **kwargs)``, emitted by libyaml when PyYAML has it and every key and
    string of the mapping or list ``data`` is printable ASCII (keys not empty), where both emitters
    write the same text; otherwise by PyYAML's Python emitter (libyaml wraps long escaped strings and
    ends a lone scalar differently)."""
    import yaml

    fast = isinstance(data, (dict, list, tuple)) and _plain_text(data)
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper) if fast else yaml.SafeDumper
    return yaml.dump(data, Dumper=dumper, **kwargs)


def _plain_text(obj: Any, key: bool = False) -> bool:
    """Whether every string in nested dicts/lists/tuples ``obj`` is printable ASCII (and no key is empty)."""
    if isinstance(obj, str):
        return obj.isascii() and obj.isprintable() and not (key and not obj)
    if isinstance(obj, dict):
        return all(_plain_text(k, True) and _plain_text(v) for k, v in obj.items())
    if isinstance(obj, (list, tuple)):
        return all(_plain_text(v) for v in obj)
    return True


SUMS_FILE = "sums.json"  # in a directory committed whole: its files' sizes and SHA-256


def record_sums(directory: Path) -> None:
    """Record the size and SHA-256 of every file of ``directory`` (before it is renamed into place)."""
    sums = {p.name: {"bytes": p.stat().st_size, "sha256": _sha256(p)} for p in sorted(directory.iterdir())}
    (directory / SUMS_FILE).write_text(json.dumps(sums, indent=1), encoding="utf-8")


def check_sums(directory: Path) -> str | None:
    """Why ``directory``'s files differ from its recorded sums (None: they match, or none are recorded)."""
    path = directory / SUMS_FILE
    if not path.exists():
        return None
    try:
        sums = json.loads(path.read_text(encoding="utf-8"))
        for name, want in sums.items():
            p = directory / name
            if not p.is_file():
                return f"{name} is missing"
            if p.stat().st_size != want["bytes"]:
                return f"{name} has {p.stat().st_size} bytes, {want['bytes']} were committed"
            if _sha256(p) != want["sha256"]:
                return f"{name} differs from what was committed (SHA-256)"
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        return f"{SUMS_FILE} is not readable"
    return None


def _sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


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
    """An output directory being written (see :func:`output_dir`): ``path``, ``created``, the
    outermost directory made for it by this command (None if it existed, or once kept), and ``kept``,
    what a disk fault leaves there (said in its one line, e.g. "3 batches (30 of 70 episodes)")."""

    def __init__(self, path: Path, created: Path | None, verb: str | None = None):
        self.path, self.created, self.verb = path, created, verb
        self.kept = ""

    def keep(self) -> None:
        """Results worth keeping are in the directory (a committed batch, a told trial, a finished
        step): neither it nor an output directory of this process that encloses it (a sweep's, whose
        point this is) is removed from now on, whatever happens (the command resumes from it)."""
        here = self.path.resolve()
        for d in (self, *_ACTIVE):
            if here.is_relative_to(d.path.resolve()):
                d.created = None


_ACTIVE: list[OutputDir] = []  # the output directories this process is writing, outermost first
# A write that failed for want of space or a working disk (not bad input): told as a DiskError.
DISK_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EFBIG}


@contextlib.contextmanager
def output_dir(path: str | Path, flag: str = "--out", verb: str | None = None) -> Iterator[OutputDir]:
    """:func:`prepare_dir`, then the body. With ``verb`` (the command: run, sweep, ...) the directory
    is owned while the body runs (netsim/core/ownership.py): locked against other commands, refused if
    another verb made it, marked as ``verb``'s. If the body raises before it called
    :meth:`OutputDir.keep` (bad input, a failure, Ctrl-C before the first result), the directories
    created here are removed again; directories that existed before (a run being resumed) never are.
    A disk fault (full, read-only, I/O error) becomes a one-line :class:`DiskError`."""
    path = Path(path)
    lock = None
    held = any(d.verb == verb and d.path.resolve() == path.resolve() for d in _ACTIVE)  # by this command
    for _ in range(5):  # a directory removed by the command that held it while we took its lock
        created = prepare_dir(path, flag)
        if verb is None or held:
            break
        lock = ownership.acquire(path, verb, flag)  # a refusal here removes nothing: it is another's
        if lock is not None:
            break
    else:
        raise UserError(f"{flag} {path}: removed again and again while being opened; try again")
    made = OutputDir(path, created, verb)
    _ACTIVE.append(made)
    try:
        if verb is not None:
            ownership.claim(path, verb, flag)
        yield made
    except BaseException as exc:
        removed = made.created
        if removed is not None:
            shutil.rmtree(removed, ignore_errors=True)
            if isinstance(exc, DiskError) and _inside(str(exc.path), removed):
                exc.kept = False  # the inner directory whose fault it is went with this one
        if isinstance(exc, OSError) and (exc.errno in DISK_ERRNOS or _inside(exc.filename, path)):
            raise DiskError(path, made.kept, exc, kept=removed is None and path.exists()) from exc
        raise
    finally:
        _ACTIVE.remove(made)
        if lock is not None:
            lock.release()


def _inside(filename: object, path: Path) -> bool:
    """``filename`` (an OSError's, maybe None) is ``path`` or below it."""
    if not isinstance(filename, str | os.PathLike):
        return False
    return Path(filename).resolve().is_relative_to(path.resolve())
