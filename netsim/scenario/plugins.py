"""Protocols (and transports, channel sources, models) from outside the repository (docs/PROTOCOLS.md):
the entry points of installed packages (group ``netsim.protocols``) and the files named by
``--plugin PATH``. :func:`load` is the one call that registers them (the built-ins register
themselves: ``netsim.core.registry``).

Each must register at least one entry in a registry (``netsim.protocols.PROTOCOLS``, ``TRANSPORTS``,
``SOURCES``, ...; every registry is compared before and after it is loaded). Loading is idempotent
per process: the entry points are loaded once, a file once per resolved path. A command loads them
before it validates a scenario; the runner's and the tuner's worker tasks carry :func:`loaded_files`
and call :func:`load` before they look a protocol up (a forked worker finds them loaded already; a
spawned process or a Dask worker loads them, and finds the entry points of the packages installed
where it runs).

A bad ``--plugin`` file (missing, not ``.py``, raising on import, registering nothing) is a
:class:`~netsim.core.errors.UserError` naming the file; a broken installed entry point is one warning line
on stderr and is skipped, so that one broken package does not stop every command.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import re
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import ParamSpec, TypeVar

from netsim.core import registry as registries
from netsim.core.errors import UserError

GROUP = "netsim.protocols"

_files: dict[Path, list[str]] = {}  # resolved path -> the protocol names it registered
_entry_points: dict[str, list[str]] | None = None  # entry point "name = value" -> names; None: not loaded
_lock = threading.RLock()
P = ParamSpec("P")
T = TypeVar("T")


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _registry():
    from netsim.protocols import PROTOCOLS

    return PROTOCOLS


def _warn(message: str) -> None:
    print(f"netsim: warning: {message}", file=sys.stderr)


def _locked(fn: Callable[P, T]) -> Callable[P, T]:
    """``fn`` under the module's lock (a Dask worker may run several tasks in threads)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> T:
        with _lock:
            return fn(*args, **kwargs)

    return wrapper


@_locked
def load(paths: Iterable[str | Path] = (), entry_points: bool = True) -> list[str]:
    """Load the installed entry points (once per process, unless ``entry_points`` is False), then each
    plugin file of ``paths``. Returns the names registered by this call, in order. Safe to
    call from several threads (a Dask worker runs tasks in threads)."""
    new = load_entry_points() if entry_points else []
    for p in paths:
        new += load_file(p)
    return new


@contextmanager
def restored() -> Iterator[None]:
    """Every registry and the loaded plugin files (and their modules) as they were when the block
    began, after it: what a test registers or loads inside is gone (a protocol left registered would
    add its section to every scenario)."""
    files = dict(_files)
    with registries.restored():
        try:
            yield
        finally:
            _files.clear()
            _files.update(files)
            for mod in [m for m in sys.modules if m.startswith("netsim_plugin_") and m not in _modules(files)]:
                del sys.modules[mod]


def _modules(files: dict[Path, list[str]]) -> set[str]:
    """The module names of the plugin files ``files``."""
    return {_module_name(p) for p in files}


def _module_name(key: Path) -> str:
    """The module a plugin file (resolved path) is imported as: unique per path."""
    digest = hashlib.sha1(str(key).encode()).hexdigest()[:10]
    stem = re.sub(r"\W", "_", key.stem)
    return f"netsim_plugin_{stem}_{digest}"


def loaded_files() -> list[str]:
    """The absolute paths of the plugin files loaded in this process, in loading order (what a worker
    task passes to :func:`load`)."""
    return [str(p) for p in _files]


@_locked
def load_file(path: str | Path) -> list[str]:
    """Import the Python file ``path`` as a module of its own; it must register something (a protocol,
    a transport, a channel source, a model). Returns the names it registered (empty if that file was
    loaded already). UserError naming the file otherwise."""
    p = Path(path).expanduser()
    flag = f"--plugin {path}"
    if not p.exists():
        raise UserError(f"{flag}: no such file")
    if not p.is_file():
        raise UserError(f"{flag}: not a file")
    if p.suffix != ".py":
        raise UserError(f"{flag}: not a Python file (.py)")
    key = p.resolve()
    if key in _files:
        return []
    module_name = _module_name(key)
    spec = importlib.util.spec_from_file_location(module_name, key)
    if spec is None or spec.loader is None:  # pragma: no cover - a .py file always has a loader
        raise UserError(f"{flag}: cannot be imported")
    module = importlib.util.module_from_spec(spec)
    loader = spec.loader
    names = _registering(lambda: loader.exec_module(module), f"{flag}: import failed", module_name, module)
    if not names:
        sys.modules.pop(module_name, None)
        raise UserError(
            f"{flag}: registers no protocol, transport, channel source or model (decorate a Protocol subclass "
            "with @PROTOCOLS.register(NAME); see docs/PROTOCOLS.md)"
        )
    _files[key] = names
    return names


def _registering(action: Callable[[], object], what: str, module_name: str | None = None, module=None) -> list[str]:
    """Run ``action`` (an import) and return the names it registered (a protocol, a transport, a
    channel source, a model: in any registry); on an exception undo its registrations and raise
    UserError(``what: Type: message``)."""
    before = registries.snapshot()
    if module_name is not None:
        sys.modules[module_name] = module  # dataclasses, pickling and relative lookups need it
    try:
        action()
    except Exception as exc:
        registries.restore(before)
        if module_name is not None:
            sys.modules.pop(module_name, None)
        reason = f"{type(exc).__name__}: {_one_line(exc)}"
        if isinstance(exc, ValueError) and str(exc).endswith("registered twice"):
            reason += " (the name is taken: by netsim, an installed package's entry point or another --plugin)"
        raise UserError(f"{what}: {reason}") from None
    return registries.added_since(before)


@_locked
def load_entry_points() -> list[str]:
    """Load every entry point of group ``netsim.protocols`` (once per process). An entry point names a
    module or an object in one (``lbt = "netsim_lbt"`` or ``"netsim_lbt:Lbt"``); importing it must
    register a protocol, or its name must be a registered protocol. A broken one is a warning line and
    is skipped. Returns the names registered now."""
    global _entry_points
    if _entry_points is not None:
        return []
    _entry_points = {}
    from importlib.metadata import entry_points

    registry = _registry()
    new: list[str] = []
    for ep in entry_points(group=GROUP):
        dist = getattr(ep, "dist", None)
        origin = f"{dist.name} {dist.version}" if dist is not None else "an installed package"
        label = f"entry point {ep.name} = {ep.value} ({origin}, group {GROUP})"
        try:
            names = _registering(ep.load, label)
        except UserError as exc:
            _warn(f"{exc}; skipped (fix or uninstall that package)")
            continue
        if not names and ep.name not in registry:
            _warn(f"{label} registers no protocol; skipped")
            continue
        _entry_points[f"{ep.name} = {ep.value}"] = names
        new += names
    return new


def loaded_entry_points() -> dict[str, list[str]]:
    """Entry point ("name = value") -> the protocols it registered, of the entry points loaded so far."""
    return dict(_entry_points or {})


def load_recorded(directory: str | Path, info: dict) -> list[str]:
    """Before a finished run is read (``netsim report``, ``view``): load the plugin files its run.json
    (``info``) records when some of its protocols are not registered and the files are there. What
    stays unknown is one warning line naming the protocols and the missing files (its tables then hold
    placeholders: period 1, no formula). Returns the run's protocols still unknown."""
    registry = _registry()
    unknown = [p for p in info.get("protocols") or () if p not in registry]
    if not unknown:
        return []
    recorded = info.get("plugins") or {}
    gone = []
    for f in recorded.get("files") or ():
        if not Path(f).is_file():
            gone.append(str(f))
            continue
        try:
            load_file(f)
        except UserError as exc:  # e.g. the file changed since: the run is still readable
            _warn(f"{directory}: {exc}")
    unknown = [p for p in unknown if p not in registry]
    if unknown:
        packages = sorted(recorded.get("entry_points") or {})
        why = (f"run.json records {', '.join(gone)}, not found; " if gone else "") + (
            f"recorded entry points: {', '.join(packages)}; " if packages else ""
        )
        _warn(
            f"{directory}: protocol {', '.join(unknown)} not loaded ({why}give --plugin FILE): "
            "its period, coordination and formula columns are placeholders"
        )
    return unknown
