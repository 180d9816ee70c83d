"""``netsim validate SCENARIO``: check a scenario as ``run`` would and print the resolved one."""

from __future__ import annotations

import argparse
import sys

from netsim.commands.common import add_scenario_arguments, load_scenario
from netsim.core.argtypes import positive_int

HELP = "check a scenario (and that it fits in memory), print the resolved one"
ORDER = 10  # its place in `netsim --help`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument(
        "--workers",
        type=positive_int,
        help="worker processes the run would use, for the memory estimate (default: all cores)",
    )


def run(args: argparse.Namespace) -> int:
    sys.stdout.write(load_scenario(args).to_yaml())
    return 0
