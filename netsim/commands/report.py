"""``netsim report RUN``: the control-cost and overhead tables of a finished run."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "print the control-cost and overhead tables of a finished run"
ORDER = 30  # its place in `netsim --help`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="run directory")
    parser.add_argument(
        "--format",
        choices=("table", "csv", "markdown", "json"),
        default="table",
        help="csv: one table, or both with a 'table' column; json: {control: [...], overhead: [...]}",
    )
    parser.add_argument("--table", choices=("control", "overhead"), help="only this table")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.verbs.report import print_report

    print_report(Path(args.dir), args.format, table=args.table)
    return 0
