"""``netsim compare RUN_A RUN_B``: run A minus run B per protocol, paired on the episodes both hold."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from netsim.commands.common import add_interval_arguments

HELP = "run A minus run B per protocol on the same episodes: failed plants, PER and cost, with paired intervals"
ORDER = 35  # its place in `netsim --help`, after report


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_a", type=Path, help="finished run directory A")
    parser.add_argument("run_b", type=Path, help="finished run directory B (the same scenario and seed's episodes)")
    parser.add_argument("--out", type=Path, help="also write the rows as CSV here")
    add_interval_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from netsim.analysis import contrast

    sys.stdout.write(contrast.report(args.run_a, args.run_b, args.confidence, args.resamples, args.out))
    return 0
