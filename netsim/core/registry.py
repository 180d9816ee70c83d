"""Name -> implementation registries, so that scenarios pick model components by name.

One convention for every family (protocols, transports, channel sources, LOS, shadowing, fading,
mobility, packet success): ``@REG.register("name")`` on a class or a function. The name is stated
there only: a registered class gets it as ``cls.name`` (a class that states another ``name`` in its
own body is refused).

The built-ins do not depend on import order: a registry names the modules that register them
(``builtins``) and imports them, in that order, before it is first read; its order is theirs, then
whatever registered later (plugins: :func:`netsim.scenario.plugins.load`, the one documented call), in
registration order. A family whose entries carry a parameter model (``Params``) gives the
scenario one sub-section per entry (:meth:`Registry.sections`, read by
:class:`netsim.core.schema.RegistrySection`); a field that names an entry is ``Annotated[str, REG.known]``.

Tests that register something for a while use :meth:`Registry.temporarily` or :func:`restored`.
"""

from __future__ import annotations

import importlib
import threading
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from pydantic import AfterValidator

_ALL: weakref.WeakSet[Registry] = weakref.WeakSet()


class Registry:
    """A small named registry: ``@REG.register("name")`` on a class or function.

    ``what``: what it holds, for messages ("protocol"). ``builtins``: the modules that register the
    built-in entries, imported (in this order) before the registry is first read."""

    def __init__(self, what: str, builtins: tuple[str, ...] = ()):
        self.what = what
        self.builtins = tuple(builtins)
        self._items: dict[str, Any] = {}
        self._loaded = not self.builtins
        self._lock = threading.RLock()
        self.known = AfterValidator(self.check)  # a name field: ``x: Annotated[str, REG.known] = Field(...)``
        _ALL.add(self)

    # ---- registering --------------------------------------------------------------------------
    def register(self, name: str) -> Callable[[Any], Any]:
        """A decorator registering its class or function as ``name`` (a class gets ``cls.name``)."""

        def deco(obj: Any) -> Any:
            self.add(name, obj)
            return obj

        return deco

    def add(self, name: str, obj: Any) -> None:
        """Register ``obj`` as ``name`` (what :meth:`register` does); ValueError if the name is taken
        or ``obj`` is a class whose own body states another ``name``."""
        with self._lock:
            if name in self._items:
                raise ValueError(f"{self.what} {name!r} registered twice")
            if isinstance(obj, type) and obj is not object:
                own = obj.__dict__.get("name")
                if isinstance(own, str) and own and own != name:
                    raise ValueError(f"{self.what} {name!r}: its class {obj.__name__} states name {own!r}")
                setattr(obj, "name", name)  # noqa: B010  (any class, not only those declaring it)
            self._items[name] = obj
            self._order()

    def unregister(self, name: str) -> None:
        """Remove ``name`` (plugins that failed to load; tests use :meth:`temporarily`)."""
        with self._lock:
            del self._items[name]

    @contextmanager
    def temporarily(self, name: str, obj: Any) -> Iterator[Any]:
        """``obj`` registered as ``name`` inside the block, unregistered after it."""
        self.add(name, obj)
        try:
            yield obj
        finally:
            self._items.pop(name, None)

    def _order(self) -> None:
        """The built-ins in the order of their modules in ``builtins``, then the rest as registered."""
        if not self.builtins:
            return
        rank = {m: i for i, m in enumerate(self.builtins)}
        last = len(self.builtins)
        items = sorted(self._items.items(), key=lambda kv: rank.get(getattr(kv[1], "__module__", ""), last))
        self._items = dict(items)

    def _load(self) -> dict[str, Any]:
        """The entries, after the built-in modules are imported (once)."""
        if not self._loaded:
            with self._lock:
                if not self._loaded:
                    self._loaded = True  # a built-in module may read the registry while it is imported
                    for module in self.builtins:
                        importlib.import_module(module)
                    self._order()
        return self._items

    # ---- reading ------------------------------------------------------------------------------
    def get(self, name: str) -> Any:
        try:
            return self._load()[name]
        except KeyError:
            known = ", ".join(sorted(self._items))
            raise KeyError(f"unknown {self.what} {name!r} (known: {known})") from None

    def names(self) -> list[str]:
        """Registered names, sorted (for messages)."""
        return sorted(self._load())

    def ordered(self) -> list[str]:
        """Registered names in order (the built-ins' order, then later registrations)."""
        return list(self._load())

    def check(self, name: str) -> str:
        """``name`` if registered, else ValueError listing the known names (for validators)."""
        if name not in self._load():
            raise ValueError(f"unknown {self.what} {name!r} (known: {', '.join(self.names())})")
        return name

    def sections(self) -> dict[str, type]:
        """Sub-section name -> its parameter model, for the entries that declare ``Params``, in order.
        The sub-section is the entry's ``section`` (protocols may share one; None: no section), else
        its name. TypeError if two entries give one sub-section two models."""
        out: dict[str, type] = {}
        for name, obj in list(self._load().items()):
            section, params = getattr(obj, "section", name), getattr(obj, "Params", None)
            if section is None or params is None:
                continue
            if out.setdefault(section, params) is not params:
                raise TypeError(f"{self.what} {name!r}: section {section} has two parameter models")
        return out

    def __iter__(self) -> Iterator[str]:
        """Names in order."""
        return iter(list(self._load()))

    def __len__(self) -> int:
        return len(self._load())

    def __contains__(self, name: object) -> bool:
        return name in self._load()


def registries() -> list[Registry]:
    """Every registry made in this process."""
    return list(_ALL)


Snapshot = list[tuple[Registry, dict[str, Any]]]


def snapshot() -> Snapshot:
    """What every registry holds now (its built-ins loaded), for :func:`added_since` and :func:`restore`."""
    return [(reg, dict(reg._load())) for reg in registries()]


def added_since(saved: Snapshot) -> list[str]:
    """The names registered since ``saved`` (in any registry, in its order), also a name registered
    anew under another object (a plugin that replaces what an earlier import of it registered)."""
    return [name for reg, items in saved for name in reg.ordered() if items.get(name) is not reg._items.get(name)]


def restore(saved: Snapshot) -> None:
    """Every registry of ``saved`` as it was then (a registry made since is left as it is)."""
    for reg, items in saved:
        with reg._lock:
            reg._items = dict(items)


@contextmanager
def restored() -> Iterator[None]:
    """Every registry as it was when the block began, after it (what a test registered is gone, what
    it unregistered is back, in the same order)."""
    saved = snapshot()
    try:
        yield
    finally:
        restore(saved)
