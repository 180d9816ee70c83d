"""The record of a study's plan in its directory, and the refusal of a directory made for another.

A :class:`Manifest` is one file of the study's directory (``sweep.yaml``, ``capacity.yaml``,
``ablation.yaml``, ``reproduce.json``; YAML or JSON by its suffix) whose plan is the whole file or the
mapping under ``key``. Any other :class:`Store` works as well (a tuning keeps its plan in its Optuna
study). :meth:`Manifest.settle` compares the plan recorded there with this invocation's: the same plan
continues (the points resume), another is refused in one line naming the first key that differs.
:func:`open_study` is the directory's whole opening: owned by the verb (netsim/core/ownership.py: locked,
refused if another verb made it), settled, and removed again if the study stops before a result."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import yaml

from netsim.core import files
from netsim.core.errors import UserError

# refusal(old plan, first differing key) -> the one line of the UserError
Refusal = Callable[[dict, str], str]


class Store(Protocol):
    """Where a plan is recorded: ``read()`` gives the record (None: nothing recorded yet), ``write``
    replaces it."""

    def read(self) -> dict | None: ...

    def write(self, record: Mapping[str, Any]) -> None: ...


def first_difference(
    old: Mapping, mine: Mapping, compare: Sequence[str] | None = None, exact: bool = False
) -> str | None:
    """The first key of ``compare`` (default: every key of ``mine``, in order, and with ``exact`` then
    the keys only ``old`` has) whose value in ``old`` differs from ``mine``'s; None when the plans agree."""
    if compare is None:
        compare = [*mine, *(k for k in old if k not in mine and exact)]
    return next((k for k in compare if old.get(k) != mine.get(k)), None)


class Manifest:
    """The manifest file ``path`` (``.yaml`` or ``.json``); its plan is the mapping under ``key`` (or
    the whole file), each of its ``read_as`` keys read by its function (e.g. a recorded scenario
    identity through today's schema: :func:`netsim.studies.identity.recorded`). ``flag`` names the
    directory in the one-line errors."""

    def __init__(
        self,
        path: str | Path,
        key: str | None = None,
        flag: str = "--out",
        read_as: Mapping[str, Callable[[Any], Any]] | None = None,
    ):
        self.path, self.key, self.flag = Path(path), key, flag
        self.read_as = dict(read_as or {})

    @property
    def json(self) -> bool:
        return self.path.suffix == ".json"

    def read(self) -> dict | None:
        """The whole record (None when the file does not exist); UserError if it cannot be read."""
        if not self.path.exists():
            return None
        try:
            text = self.path.read_text(encoding="utf-8")
            record = json.loads(text) if self.json else yaml.safe_load(text) or {}
        except (OSError, ValueError, yaml.YAMLError):  # UnicodeDecodeError is a ValueError
            raise self._unreadable() from None
        if not isinstance(record, dict) or (self.key is not None and not isinstance(record.get(self.key, {}), dict)):
            raise self._unreadable()
        return record

    def _unreadable(self) -> UserError:
        return UserError(f"{self.flag} {self.path.parent}: {self.path.name} is unreadable; choose another {self.flag}")

    def plan(self, record: Mapping) -> dict:
        """The plan held by ``record`` (the mapping under ``key``, or the record)."""
        plan = dict(record.get(self.key) or {}) if self.key is not None else dict(record)
        return {k: self.read_as[k](v) if k in self.read_as else v for k, v in plan.items()}

    def write(self, record: Mapping[str, Any]) -> None:
        """Replace the file atomically by ``record``."""
        text = json.dumps(record, indent=2) if self.json else yaml.safe_dump(dict(record), sort_keys=False)
        files.atomic_write(self.path, text)

    def settle(
        self, mine: Mapping, refusal: Refusal, compare: Sequence[str] | None = None, exact: bool = False
    ) -> dict | None:
        """Refuse (UserError ``refusal(old plan, key)``) a directory whose manifest records another plan
        than ``mine`` (compared on ``compare``, default every key of ``mine``, with ``exact`` every key
        of either); the old record when the plans agree, None when there is none (a new study: the
        caller writes it)."""
        return settle(self, mine, refusal, compare, self.plan, exact)


def settle(
    store: Store,
    mine: Mapping,
    refusal: Refusal,
    compare: Sequence[str] | None = None,
    plan: Callable[[dict], dict] = dict,
    exact: bool = False,
) -> dict | None:
    """:meth:`Manifest.settle` over any :class:`Store` (``plan`` takes the plan out of its record)."""
    record = store.read()
    if record is None:
        return None
    old = plan(record)
    key = first_difference(old, mine, compare, exact)
    if key is not None:
        raise UserError(refusal(old, key))
    return record


@contextlib.contextmanager
def open_study(
    out: str | Path,
    verb: str,
    manifest: Manifest,
    mine: Mapping,
    refusal: Refusal,
    compare: Sequence[str] | None = None,
    record: Callable[[dict | None], Mapping[str, Any] | None] | None = None,
    exact: bool = False,
) -> Iterator[files.OutputDir]:
    """Own ``out`` for ``verb`` (:func:`netsim.core.files.output_dir`), settle ``manifest`` against the plan
    ``mine`` (:meth:`Manifest.settle`), write it, and run the body. ``record(old record or None)``
    gives what is written (default ``mine``; None: nothing). A refusal removes nothing that existed;
    a study stopped before its first result leaves nothing it made."""
    with files.output_dir(out, verb=verb) as made:
        old = manifest.settle(mine, refusal, compare, exact)
        doc = dict(mine) if record is None else record(old)
        if doc is not None:
            manifest.write(doc)
        yield made
