"""``netsim plot RUN...``: the figures of finished runs, or several overlaid (netsim/analysis/verbs/plot.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

COMPARE_DIR = "figures-compare"  # where several runs are overlaid by default (netsim.analysis.verbs.plot reads it)

HELP = "draw the figures of finished runs, or overlay several (two scenarios, a sweep's points)"
ORDER = 130  # its place in `netsim --help`
DESCRIPTION = (
    "Draw cost_ccdf.png, failures.png, per.png and overhead.png from the files of finished runs. "
    "One RUN: its figures (default --out RUN/figures). A netsim sweep directory: its points overlaid "
    f"(default --out SWEEP/figures). Several: overlaid, labelled by directory name (default --out {COMPARE_DIR} "
    "in the current directory)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", nargs="+", metavar="RUN", help="run directory (or a netsim sweep directory)")
    parser.add_argument("--out", help=f"output directory (default: RUN/figures, SWEEP/figures or ./{COMPARE_DIR})")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.verbs import plot

    paths = plot.draw([Path(d) for d in args.runs], Path(args.out) if args.out else None)
    if paths:
        print(f"{len(paths)} figures -> {paths[0].parent}")
    return 0
