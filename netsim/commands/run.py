"""``netsim run SCENARIO``: run a scenario into its run directory, print its tables, draw its figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from netsim.commands.common import add_scenario_arguments, load_scenario
from netsim.core.argtypes import executor, positive_int

HELP = "run a scenario and print the comparison tables"
ORDER = 20  # its place in `netsim --help`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--out", help="run directory (default runs/NAME); an existing partial run is resumed")
    parser.add_argument("--workers", type=positive_int, help="local worker processes (default: all cores)")
    parser.add_argument("--executor", type=executor, default="local", help="'local' (default) or dask://HOST:PORT")
    parser.add_argument("--trace", action="store_true", help="also write per-event rows of the trace lanes")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--export-gains",
        metavar="DIR",
        help="also write the run's UL and DL gains there (replay them with channel.source: tensor)",
    )
    parser.add_argument(
        "--no-figures", action="store_true", help="do not draw RUN/figures/ (netsim plot draws them later)"
    )


def run(args: argparse.Namespace) -> int:
    from netsim import api
    from netsim.analysis.verbs.report import print_report
    from netsim.core import files

    sc = load_scenario(args)
    out = Path(args.out or f"runs/{sc.name}")
    with files.output_dir(out, verb="run") as made:  # held through the summaries: no other command writes here
        info = api.run(  # the run and its summaries, as netsim.run() makes them; a run that fails before
            sc,  # its first batch is committed leaves no directory it made
            out=out,
            workers=args.workers,
            executor=args.executor,
            trace=args.trace,
            progress=not args.quiet,
            export_gains=args.export_gains,
            force=args.force,
        ).last
        print(
            f"{sc.name}: {info.episodes_run} episodes run, {info.episodes_resumed} resumed, {info.seconds:.1f} s "
            f"-> {out}"
        )
        made.kept = f"all {sc.episodes} episodes"
    print_report(out, "table")
    if not args.no_figures:
        from netsim.analysis.verbs import plot

        plot.after_run(out)  # RUN/figures/; a failure is a warning line, never a failed run
    return 0
