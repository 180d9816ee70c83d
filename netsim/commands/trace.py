"""``netsim trace RUN``: the per-message trace of a traced run, as rows or as a message sequence chart."""

from __future__ import annotations

import argparse
from pathlib import Path

from netsim.core.argtypes import nonnegative_int, positive_int, subnet_list

HELP = "show the per-message trace of a run (run it with --trace)"
ORDER = 40  # its place in `netsim --help`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="run directory")
    parser.add_argument("--lane", type=nonnegative_int, help="episode index of the lane")
    parser.add_argument("--subnet", type=subnet_list, help="subnetwork index (comma-separated for several)")
    parser.add_argument("--kind", help="message kind, e.g. UL_DATA or ul_data (comma-separated for several)")
    parser.add_argument("--protocol", help="protocol name")
    parser.add_argument("--frames", help="frame range A:B (B excluded)")
    parser.add_argument("--limit", type=positive_int, default=None, help="at most this many rows")
    parser.add_argument("--format", choices=("table", "csv", "json"), default="table")
    parser.add_argument("--chart", metavar="FILE", help="draw the message sequence chart (.svg, .png, .pdf) instead")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.verbs.report import print_trace

    if args.chart:
        from netsim.analysis.verbs import charts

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
