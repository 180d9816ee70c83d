"""The command table of ``netsim``: one module per verb, ``netsim/commands/VERB.py``, found by a scan of
this package (:data:`COMMANDS`); a new verb is its module and nothing else.

A verb module (any module of this package that defines ``HELP``; ``common`` and ``_private`` ones are
not verbs) defines

``HELP``
    its line in ``netsim --help``;
``DESCRIPTION``, ``EPILOG``, ``FORMATTER`` (optional)
    the text of ``netsim VERB --help`` around its options, and the argparse formatter class for it;
``add_arguments(parser)``
    its arguments (the shared ones from :mod:`netsim.commands.common`);
``run(args) -> int``
    the verb itself: its exit code, or a :class:`~netsim.core.errors.UserError` for bad input;
``ORDER`` (optional)
    its place in ``netsim --help`` (ascending, then by name; default: after the numbered ones).

:mod:`netsim.cli` adds the common flags (``--debug``, ``--plugin``) to every verb. A verb module
imports only argparse-level code at its top: numpy, pydantic, the simulator, the figures... are
imported inside ``run``, so that ``netsim --help`` and ``netsim VERB --help`` load none of them.
"""

from __future__ import annotations

import argparse
import importlib
import math
import pkgutil
from typing import Protocol, cast


class Command(Protocol):
    """What a verb module provides (optional: ``DESCRIPTION``, ``EPILOG``, ``FORMATTER``)."""

    HELP: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    def run(self, args: argparse.Namespace) -> int: ...


def discover() -> dict[str, Command]:
    """verb -> its module, for every module of this package that defines ``HELP``, in the order of
    ``netsim --help`` (``ORDER``, then the name). A verb module that fails to import is an error."""
    found = []
    for info in pkgutil.iter_modules(__path__):
        if info.ispkg or info.name.startswith("_") or info.name == "common":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(module, "HELP"):
            found.append((getattr(module, "ORDER", math.inf), info.name, module))
    return {verb: cast(Command, module) for _, verb, module in sorted(found, key=lambda f: f[:2])}


# verb -> its module, in the order of `netsim --help`
COMMANDS: dict[str, Command] = discover()


def add_parsers(sub: argparse._SubParsersAction) -> dict[str, argparse.ArgumentParser]:
    """One sub-parser per verb of :data:`COMMANDS` in ``sub``, with ``fn`` set to the verb's ``run``."""
    parsers = {}
    for verb, command in COMMANDS.items():
        parser = sub.add_parser(
            verb,
            help=command.HELP,
            description=getattr(command, "DESCRIPTION", None),
            epilog=getattr(command, "EPILOG", None),
            formatter_class=getattr(command, "FORMATTER", argparse.HelpFormatter),
        )
        command.add_arguments(parser)
        parser.set_defaults(fn=command.run)
        parsers[verb] = parser
    return parsers
