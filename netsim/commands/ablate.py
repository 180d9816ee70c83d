"""``netsim ablate A B``: switch the model components of A to B's one at a time (netsim/studies/ablate.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

from netsim.commands.common import add_interval_arguments, add_set_arguments, set_overrides
from netsim.core.argtypes import positive_int, protocol_list
from netsim.studies.ablate import DEFAULT_EPISODES

HELP = "switch the model components of A to B's one at a time and compare"
ORDER = 90  # its place in `netsim --help`
DESCRIPTION = (
    "Compare two scenarios leaf by leaf, group the differing settings into "
    "model components, and run A with each component switched to B's values "
    "(one at a time, then all at once) on paired episodes."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Two positional scenarios, so not ``add_scenario_arguments``; ``--episodes`` and ``--protocols``
    are the variants', not overrides."""
    parser.add_argument(
        "scenario_a", metavar="SCENARIO_A", help="baseline scenario YAML (e.g. scenarios/paper-n15.yaml)"
    )
    parser.add_argument(
        "scenario_b", metavar="SCENARIO_B", help="target scenario YAML (e.g. scenarios/authors-n15.yaml)"
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=DEFAULT_EPISODES,
        help=f"paired episodes per variant (default {DEFAULT_EPISODES})",
    )
    parser.add_argument(
        "--out", help="directory of the variant runs and tables (default runs/ablate-A-vs-B); re-running resumes"
    )
    parser.add_argument("--workers", type=positive_int, help="local worker processes (default: all cores)")
    parser.add_argument("--executor", default="local", help="'local' (default) or dask://HOST:PORT")
    parser.add_argument("--protocols", type=protocol_list, help="comma-separated protocol names (default: A's)")
    parser.add_argument(
        "--reuse",
        action="append",
        default=[],
        metavar="RUN",
        help="a finished run (repeatable) whose rows a variant takes when it holds that variant's model, "
        "seed, episodes and protocols, e.g. a longer run of A for the baseline; the tables are the same",
    )
    add_set_arguments(parser, both=True)
    parser.add_argument("--format", choices=("table", "csv", "markdown"), default="table")
    add_interval_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")


def run(args: argparse.Namespace) -> int:
    from netsim.scenario import config
    from netsim.studies import ablate

    over = set_overrides(args)
    a = config.load(args.scenario_a, over)
    b = config.load(args.scenario_b, over)
    protocols = [p.strip() for p in args.protocols.split(",") if p.strip()] if args.protocols else None
    out = Path(args.out or f"runs/ablate-{a.name}-vs-{b.name}")
    result = ablate.run(
        a,
        b,
        out,
        episodes=args.episodes,
        protocols=protocols,
        workers=args.workers,
        executor=args.executor,
        progress=not args.quiet,
        confidence=args.confidence,
        n_resamples=args.resamples,
        reuse=args.reuse,
    )
    ablate.print_tables(result, args.format, args.confidence)
    return 0
