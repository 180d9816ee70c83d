"""``netsim map RUN``: the deployment map and interference graph of a traced episode (a frame or an animation)."""

from __future__ import annotations

import argparse
from pathlib import Path

from netsim.core.argtypes import decibels, nonnegative_int

HELP = "draw the deployment map and interference graph of a traced episode"
ORDER = 50  # its place in `netsim --help`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="run directory (run with --trace)")
    parser.add_argument("--frame", type=nonnegative_int, help="frame to draw (default: the trace's first)")
    parser.add_argument("--frames", help="frame range A:B (B excluded): an animation (.gif or .html)")
    parser.add_argument("--lane", type=nonnegative_int, help="episode index of a traced lane")
    parser.add_argument("--protocol", help="protocol whose sub-bands are drawn")
    parser.add_argument("--threshold-db", type=decibels, default=-10.0, help="ISR above which an edge is drawn (dB)")
    parser.add_argument("--out", help="output file (default RUN/map.svg, or RUN/map.gif with --frames)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars (animations)")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.verbs import charts

    d = Path(args.dir)
    print(
        charts.write_run_map(
            d, args.out, args.frame, args.frames, args.lane, args.protocol, args.threshold_db, not args.quiet
        )
    )
    return 0
