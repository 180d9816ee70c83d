"""``netsim view RUN``: RUN/report.html, one self-contained page of a run."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "write RUN/report.html: one self-contained page of a run"
ORDER = 60  # its place in `netsim --help`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="run directory")
    parser.add_argument("--out", help="page file (default RUN/report.html)")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.verbs import view

    print(view.write_page(Path(args.dir), args.out))
    return 0
