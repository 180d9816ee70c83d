"""The ``netsim`` command: ``main()`` and the flags every verb takes; the verbs are in :mod:`netsim.commands`.

Bad input never ends in a traceback: a :class:`~netsim.core.errors.UserError` (or an argparse error) is
one line on stderr and exit code 2; any other exception is one line naming its type (exit code 1),
with the traceback only under ``--debug``.
"""

from __future__ import annotations

import argparse
import functools
import shlex
import sys

from netsim import commands
from netsim.core.errors import DiskError, UserError

EXIT_USER = 2
EXIT_INTERNAL = 1


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2)."""

    def error(self, message: str):
        self.exit(EXIT_USER, f"{self.prog}: error: {_one_line(message)}\n")


def _version() -> str:
    import importlib.metadata as md

    try:
        return md.version("netsim")
    except md.PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="netsim",
        description="Protocol simulator for interference coordination "
        "in 6G in-factory subnetworks (SimPy, batch-first).",
    )
    p.add_argument("--version", action="version", version=f"netsim {_version()}")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    p.add_argument("--plugin", action="append", dest="plugin_top", metavar="PATH", help="as VERB --plugin PATH")
    sub = p.add_subparsers(dest="verb", required=True, metavar="VERB", parser_class=_Parser)
    for verb_parser in commands.add_parsers(sub).values():
        verb_parser.add_argument(  # `netsim VERB ... --debug` works too
            "--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of an internal error"
        )
        verb_parser.add_argument(  # every verb, loaded before a scenario is read (netsim/scenario/plugins.py)
            "--plugin",
            action="append",
            metavar="PATH",
            help="a Python file that registers protocols (repeatable; docs/PROTOCOLS.md)",
        )
    return p


@functools.cache
def _parser() -> argparse.ArgumentParser:
    """:func:`build_parser`, built once per process for :func:`main` (called in-process many times by
    the tests and by reproduce's steps; parsing leaves the parser unchanged)."""
    return build_parser()


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        args = _parser().parse_args(argv)
        debug = debug or getattr(args, "debug", False)
        from netsim.scenario import plugins

        files = [*(getattr(args, "plugin_top", None) or ()), *(getattr(args, "plugin", None) or ())]
        plugins.load(files)  # the installed entry points, then the --plugin files
        return args.fn(args)
    except UserError as exc:
        print(f"netsim: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER
    except DiskError as exc:
        if debug:
            raise
        again = f"run `{shlex.join(['netsim', *argv])}` again" + (" to resume" if exc.kept else "")
        print(f"netsim: error: {_one_line(exc)}; make room, then {again}", file=sys.stderr)
        return EXIT_INTERNAL
    except KeyboardInterrupt:
        print("netsim: interrupted; finished batches are kept, run the same command again to resume", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:
        if debug:
            raise
        print(
            f"netsim: internal error: {type(exc).__name__}: {_one_line(exc)} (run with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
