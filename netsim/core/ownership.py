"""Who may write an output directory: one command at a time, and only the verb that made it.

The lock is ``fcntl.flock`` on ``DIR/.netsim-lock``, chosen over a pid file: the kernel releases it when
its process ends, however it ends (SIGKILL included), so a lock left by a killed command is free again
with no guessing whether a recorded pid is still alive (or reused). While held the file says who holds
it (pid, verb, host, start time) for the one-line refusal; a clean release empties it, so a holder found
in a free lock is one that was killed (said in one line when the lock is taken over). The verb that
made the directory is ``DIR/.netsim-verb``, written once; another verb refuses the directory."""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import json
import os
import socket
import sys
from pathlib import Path
from typing import IO

from netsim.core.errors import UserError

LOCK_FILE = ".netsim-lock"
VERB_FILE = ".netsim-verb"
# Directories made before VERB_FILE existed: the verb told by a file only it writes (first match).
LEGACY = (
    ("sweep.yaml", "sweep"),
    ("capacity.yaml", "capacity"),
    ("ablation.yaml", "ablate"),
    ("reproduce.json", "reproduce"),
    ("study.journal", "tune"),
    ("tune.json", "tune"),
)  # then a run's parts/ or run.json (netsim.core.results names them)


class Lock:
    """A held lock on ``path`` (an open lock file); :meth:`release` gives it up."""

    def __init__(self, path: Path, handle: IO[str]):
        self.path, self.handle = path, handle
        _HELD.add(self)

    def release(self) -> None:
        _HELD.discard(self)
        if self.handle.closed:
            return
        with contextlib.suppress(OSError):  # the directory may be gone (removed as half-made)
            self.handle.truncate(0)
            self.handle.flush()
        self.handle.close()  # closing the last descriptor releases the flock


_HELD: set[Lock] = set()


def _forget_in_child() -> None:
    """A forked process (a worker of the run's pool) closes its copies of the lock files: a flock lasts
    until every descriptor of it is closed, and a worker outliving its killed runner must not hold it."""
    for lock in _HELD:
        with contextlib.suppress(OSError):
            lock.handle.close()
    _HELD.clear()


os.register_at_fork(after_in_child=_forget_in_child)


def _holder(text: str) -> str:
    """The holder recorded in a lock file, as the refusal and the takeover lines say it."""
    try:
        h = json.loads(text)
        return f"`netsim {h['verb']}` (pid {h['pid']} on {h['host']}, started {h['started']})"
    except (ValueError, KeyError, TypeError):
        return "another netsim command"


def acquire(path: Path, verb: str, flag: str = "--out") -> Lock | None:
    """Lock directory ``path`` (it exists) for ``verb``. Raises a one-line UserError naming the holder
    if another process holds it. None if the directory was removed or replaced meanwhile (try again)."""
    lock_path = path / LOCK_FILE
    try:
        handle = open(lock_path, "a+", encoding="utf-8")  # noqa: SIM115 - held until release()
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = _holder(handle.read())
        handle.close()
        raise UserError(f"{flag} {path}: in use by {holder}; wait for it to end or choose another {flag}") from None
    try:
        same = os.stat(lock_path).st_ino == os.fstat(handle.fileno()).st_ino
    except FileNotFoundError:
        same = False
    if not same:  # its holder removed the directory (or its lock file) between our open and flock
        handle.close()
        return None
    handle.seek(0)
    left = handle.read()
    if left.strip():
        print(
            f"netsim: {flag} {path}: taking over the lock of {_holder(left)}, which ended without releasing it",
            file=sys.stderr,
        )
    started = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    me = {"pid": os.getpid(), "verb": verb, "host": socket.gethostname(), "started": started}
    with contextlib.suppress(OSError):  # a full disk: held all the same (the next write tells the fault)
        handle.seek(0)
        handle.truncate(0)
        handle.write(json.dumps(me) + "\n")
        handle.flush()
    return Lock(path, handle)


def made_by(path: Path) -> str | None:
    """The verb that made directory ``path`` (None: nothing made it yet)."""
    marker = path / VERB_FILE
    if marker.exists():
        return marker.read_text(encoding="utf-8").strip() or None
    from netsim.core import results  # pyarrow: only when a directory is opened (netsim --help stays light)

    legacy = (*LEGACY, (results.PARTS, "run"), (results.RUN_JSON, "run"))
    return next((verb for name, verb in legacy if (path / name).exists()), None)


def claim(path: Path, verb: str, flag: str = "--out") -> None:
    """Refuse ``path`` (locked by this process) if another verb made it; else record ``verb`` as its maker."""
    maker = made_by(path)
    if maker is not None and maker != verb:
        raise UserError(
            f"{flag} {path}: holds the output of `netsim {maker}`; `netsim {verb}` does not write into it, "
            f"choose another {flag}"
        )
    marker = path / VERB_FILE
    if not marker.exists():
        tmp = marker.with_name(f"{marker.name}.tmp{os.getpid()}")
        try:
            tmp.write_text(verb + "\n", encoding="utf-8")
            os.replace(tmp, marker)
        finally:
            tmp.unlink(missing_ok=True)
