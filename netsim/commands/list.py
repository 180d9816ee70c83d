"""``netsim list protocols|models|kinds|keys``: what a scenario can name (netsim/analysis/verbs/listing.py)."""

from __future__ import annotations

import argparse
import sys

HELP = "list the protocols, models, message kinds or scenario keys"
ORDER = 70  # its place in `netsim --help`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=("protocols", "models", "kinds", "keys"))
    parser.add_argument("--format", choices=("table", "csv", "json"), default="table")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.verbs import listing

    sys.stdout.write(listing.render(args.what, args.format))
    return 0
