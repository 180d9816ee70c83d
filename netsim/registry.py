"""Name -> implementation registries, so that scenarios pick model components by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class Registry:
    """A small named registry: ``@REG.register("name")`` on a class or function."""

    def __init__(self, what: str):
        self.what = what
        self._items: dict[str, Any] = {}

    def register(self, name: str) -> Callable[[Any], Any]:
        def deco(obj: Any) -> Any:
            if name in self._items:
                raise ValueError(f"{self.what} {name!r} registered twice")
            self._items[name] = obj
            return obj

        return deco

    def unregister(self, name: str) -> None:
        """Remove ``name`` (tests and plugins that register temporarily)."""
        del self._items[name]

    def get(self, name: str) -> Any:
        try:
            return self._items[name]
        except KeyError:
            known = ", ".join(sorted(self._items))
            raise KeyError(f"unknown {self.what} {name!r} (known: {known})") from None

    def names(self) -> list[str]:
        """Registered names, sorted (for messages)."""
        return sorted(self._items)

    def ordered(self) -> list[str]:
        """Registered names in registration order."""
        return list(self._items)

    def check(self, name: str) -> str:
        """``name`` if registered, else ValueError listing the known names (for validators)."""
        if name not in self._items:
            raise ValueError(f"unknown {self.what} {name!r} (known: {', '.join(self.names())})")
        return name

    def __iter__(self):
        """Names in registration order."""
        return iter(list(self._items))

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, name: str) -> bool:
        return name in self._items
