"""The command table of ``netsim``: one module per verb, registered in :data:`COMMANDS` and nowhere else.

A verb module defines

``HELP``
    its line in ``netsim --help``;
``DESCRIPTION``, ``EPILOG``, ``FORMATTER`` (optional)
    the text of ``netsim VERB --help`` around its options, and the argparse formatter class for it;
``add_arguments(parser)``
    its arguments (the shared ones from :mod:`netsim.commands.common`);
``run(args) -> int``
    the verb itself: its exit code, or a :class:`~netsim.core.errors.UserError` for bad input.

:mod:`netsim.cli` adds the common flags (``--debug``, ``--plugin``) to every verb. A verb module
imports only argparse-level code at its top: numpy, pydantic, the simulator, the figures... are
imported inside ``run``, so that ``netsim --help`` and ``netsim VERB --help`` load none of them.
"""

from __future__ import annotations

import argparse
from typing import Protocol

from netsim.commands import ablate, capacity, plot, report, reproduce, run, sweep, trace, tune, validate, view
from netsim.commands import list as list_
from netsim.commands import map as map_


class Command(Protocol):
    """What a verb module provides (optional: ``DESCRIPTION``, ``EPILOG``, ``FORMATTER``)."""

    HELP: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    def run(self, args: argparse.Namespace) -> int: ...


# verb -> its module, in the order of `netsim --help`
COMMANDS: dict[str, Command] = {
    "validate": validate,
    "run": run,
    "report": report,
    "trace": trace,
    "map": map_,
    "view": view,
    "list": list_,
    "tune": tune,
    "ablate": ablate,
    "reproduce": reproduce,
    "sweep": sweep,
    "capacity": capacity,
    "plot": plot,
}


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
