"""The ``netsim`` command.

Bad input never ends in a traceback: a :class:`~netsim.errors.UserError` (or an argparse error) is
one line on stderr and exit code 2; any other exception is one line naming its type (exit code 1),
with the traceback only under ``--debug``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from netsim import config
from netsim.argtypes import executor as _executor
from netsim.argtypes import nonnegative_int as _nonnegative_int
from netsim.argtypes import positive_int as _positive_int
from netsim.argtypes import protocol_list as _protocol_list
from netsim.argtypes import subnet_list as _subnet_list
from netsim.errors import DiskError, UserError

EXIT_USER = 2
EXIT_INTERNAL = 1


def _overrides(args) -> dict:
    out = config.command_line_overrides(getattr(args, "set", None), getattr(args, "set_file", None))
    for flag, key in (("episodes", "episodes"), ("seed", "seed"), ("batch", "batch")):
        if getattr(args, flag, None) is not None:
            out[key] = getattr(args, flag)
    if getattr(args, "protocols", None) is not None:
        out["protocols"] = args.protocols.split(",")
    return out


def _scenario(args):
    """The validated scenario of ``args``, refused if its estimated peak memory does not fit."""
    from netsim import memory

    sc = config.load(args.scenario, _overrides(args))
    memory.check(sc, workers=getattr(args, "workers", None), force=getattr(args, "force", False))
    return sc


def cmd_validate(args) -> int:
    sc = _scenario(args)
    sys.stdout.write(sc.to_yaml())
    return 0


def cmd_run(args) -> int:
    from netsim import files, runner
    from netsim.report import print_report, write_summaries

    sc = _scenario(args)
    out = Path(args.out or f"runs/{sc.name}")
    with files.output_dir(out, verb="run") as made:  # held through the summaries: no other command writes here
        info = runner.run(  # a run that fails before its first batch is committed leaves no directory it made
            sc,
            out,
            workers=args.workers,
            executor=args.executor,
            trace=args.trace,
            progress=not args.quiet,
            export_gains=args.export_gains,
        )
        print(
            f"{sc.name}: {info.episodes_run} episodes run, {info.episodes_resumed} resumed, {info.seconds:.1f} s "
            f"-> {out}"
        )
        made.kept = f"all {sc.episodes} episodes"
        write_summaries(out)
    print_report(out, "table")
    if not args.no_figures:
        from netsim import plot

        plot.after_run(out)  # RUN/figures/; a failure is a warning line, never a failed run
    return 0


def cmd_report(args) -> int:
    from netsim.report import print_report

    print_report(Path(args.dir), args.format, table=args.table)
    return 0


def cmd_trace(args) -> int:
    from netsim.report import print_trace

    if args.chart:
        from netsim import charts

        print(charts.write_trace_chart(Path(args.dir), args.chart, args.frames, args.subnet, args.lane, args.protocol))
        return 0
    print_trace(
        Path(args.dir),
        lane=args.lane,
        subnet=args.subnet,
        kind=args.kind,
        frames=args.frames,
        protocol=args.protocol,
        fmt=args.format,
        limit=args.limit,
    )
    return 0


def cmd_map(args) -> int:
    from netsim import charts

    d = Path(args.dir)
    print(charts.write_run_map(d, args.out, args.frame, args.frames, args.lane, args.protocol, args.threshold_db))
    return 0


def cmd_view(args) -> int:
    from netsim import view

    print(view.write_page(Path(args.dir), args.out))
    return 0


def cmd_list(args) -> int:
    from netsim import listing

    sys.stdout.write(listing.render(args.what, args.format))
    return 0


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

    def scenario_args(sp, with_run_flags: bool = True) -> None:
        sp.add_argument("scenario", help="scenario YAML file (see scenarios/)")
        sp.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a dotted scenario key, e.g. --set protocol.cadic.k0=0.4 (repeatable)",
        )
        sp.add_argument(
            "--set-file",
            action="append",
            metavar="YAML",
            help="a flat mapping of dotted keys to values (e.g. best.yaml from netsim tune)",
        )
        sp.add_argument(
            "--force", action="store_true", help="run even if the estimated peak memory exceeds the memory available"
        )
        if with_run_flags:
            sp.add_argument("--episodes", type=_positive_int, help="number of episodes")
            sp.add_argument("--protocols", type=_protocol_list, help="comma-separated protocol names")
            sp.add_argument("--seed", type=_nonnegative_int, help="base seed (>= 0)")
            sp.add_argument("--batch", type=_positive_int, help="lanes per batch (episodes run in lockstep)")

    sp = sub.add_parser("validate", help="check a scenario (and that it fits in memory), print the resolved one")
    scenario_args(sp)
    sp.add_argument(
        "--workers",
        type=_positive_int,
        help="worker processes the run would use, for the memory estimate (default: all cores)",
    )
    sp.set_defaults(fn=cmd_validate)

    sp = sub.add_parser("run", help="run a scenario and print the comparison tables")
    scenario_args(sp)
    sp.add_argument("--out", help="run directory (default runs/NAME); an existing partial run is resumed")
    sp.add_argument("--workers", type=_positive_int, help="local worker processes (default: all cores)")
    sp.add_argument("--executor", type=_executor, default="local", help="'local' (default) or dask://HOST:PORT")
    sp.add_argument("--trace", action="store_true", help="also write per-event rows of the trace lanes")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument(
        "--export-gains",
        metavar="DIR",
        help="also write the run's UL and DL gains there (replay them with channel.source: tensor)",
    )
    sp.add_argument("--no-figures", action="store_true", help="do not draw RUN/figures/ (netsim plot draws them later)")
    sp.set_defaults(fn=cmd_run)

    sp = sub.add_parser("report", help="print the control-cost and overhead tables of a finished run")
    sp.add_argument("dir", help="run directory")
    sp.add_argument(
        "--format",
        choices=("table", "csv", "markdown", "json"),
        default="table",
        help="csv: one table, or both with a 'table' column; json: {control: [...], overhead: [...]}",
    )
    sp.add_argument("--table", choices=("control", "overhead"), help="only this table")
    sp.set_defaults(fn=cmd_report)

    sp = sub.add_parser("trace", help="show the per-message trace of a run (run it with --trace)")
    sp.add_argument("dir", help="run directory")
    sp.add_argument("--lane", type=_nonnegative_int, help="episode index of the lane")
    sp.add_argument("--subnet", type=_subnet_list, help="subnetwork index (comma-separated for several)")
    sp.add_argument("--kind", help="message kind, e.g. UL_DATA or ul_data (comma-separated for several)")
    sp.add_argument("--protocol", help="protocol name")
    sp.add_argument("--frames", help="frame range A:B (B excluded)")
    sp.add_argument("--limit", type=_positive_int, default=None, help="at most this many rows")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
    sp.add_argument("--chart", metavar="FILE", help="draw the message sequence chart (.svg, .png, .pdf) instead")
    sp.set_defaults(fn=cmd_trace)

    sp = sub.add_parser("map", help="draw the deployment map and interference graph of a traced episode")
    sp.add_argument("dir", help="run directory (run with --trace)")
    sp.add_argument("--frame", type=_nonnegative_int, help="frame to draw (default: the trace's first)")
    sp.add_argument("--frames", help="frame range A:B (B excluded): an animation (.gif or .html)")
    sp.add_argument("--lane", type=_nonnegative_int, help="episode index of a traced lane")
    sp.add_argument("--protocol", help="protocol whose sub-bands are drawn")
    sp.add_argument("--threshold-db", type=float, default=-10.0, help="ISR above which an edge is drawn (dB)")
    sp.add_argument("--out", help="output file (default RUN/map.svg, or RUN/map.gif with --frames)")
    sp.set_defaults(fn=cmd_map)

    sp = sub.add_parser("view", help="write RUN/report.html: one self-contained page of a run")
    sp.add_argument("dir", help="run directory")
    sp.add_argument("--out", help="page file (default RUN/report.html)")
    sp.set_defaults(fn=cmd_view)

    sp = sub.add_parser("list", help="list the protocols, models, message kinds or scenario keys")
    sp.add_argument("what", choices=("protocols", "models", "kinds", "keys"))
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
    sp.set_defaults(fn=cmd_list)

    import importlib

    for extra in ("netsim.tune", "netsim.ablate", "netsim.reproduce", "netsim.sweep", "netsim.capacity", "netsim.plot"):
        try:
            module = importlib.import_module(extra)
        except ModuleNotFoundError as exc:
            if exc.name != extra:  # a missing dependency, not a missing verb
                raise
            continue
        module.add_parser(sub, scenario_args)
    for verb_parser in sub.choices.values():  # `netsim VERB ... --debug` works too
        verb_parser.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of an internal error"
        )
        verb_parser.add_argument(  # every verb, loaded before a scenario is read (netsim/plugins.py)
            "--plugin",
            action="append",
            metavar="PATH",
            help="a Python file that registers protocols (repeatable; docs/PROTOCOLS.md)",
        )
    return p


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        debug = debug or getattr(args, "debug", False)
        from netsim import plugins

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
