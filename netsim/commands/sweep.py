"""``netsim sweep SCENARIO --grid KEY=V1,V2,...``: a grid of overrides into one directory (netsim/studies/sweep.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

from netsim.commands.common import add_interval_arguments, add_scenario_arguments, overrides
from netsim.core.argtypes import executor, positive_int

HELP = "run a grid of overrides into one directory (paired episodes, resumable) and tabulate it"
ORDER = 110  # its place in `netsim --help`
DESCRIPTION = (
    "Run the scenario at every point of the grid (the Cartesian product of the --grid "
    "keys' values) into OUT/<point>/, each with the scenario's seed (paired episodes); write "
    "sweep.csv, sweep.md, sweep.yaml and sweep.png. Re-running the same command resumes."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument(
        "--grid",
        action="append",
        metavar="KEY=V1,V2,...",
        help="a dotted scenario key and its values, read as YAML like --set, e.g. "
        "--grid protocol.sisa.period_frames=5,10,20 (repeatable: the grid is the product)",
    )
    parser.add_argument(
        "--out", help="directory of the point runs and tables (default runs/sweep-NAME); re-running resumes"
    )
    parser.add_argument("--workers", type=positive_int, help="local worker processes (default: all cores)")
    parser.add_argument("--executor", type=executor, default="local", help="'local' (default) or dask://HOST:PORT")
    add_interval_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.verbs import sweep as tables
    from netsim.scenario import config
    from netsim.studies import sweep

    grid = sweep.parse_grid(args.grid or [])
    data = config.load_mapping(args.scenario)
    over = overrides(args)
    if over:
        data = config.apply_overrides(data, over)
    base = config.build(data, str(args.scenario))
    out = Path(args.out or f"runs/sweep-{base.name}")
    result = sweep.run(
        base,
        grid,
        out,
        base_data=data,
        workers=args.workers,
        executor=args.executor,
        progress=not args.quiet,
        force=args.force,
        confidence=args.confidence,
        n_resamples=args.resamples,
    )
    print(tables.render(result.rows, list(result.grid), "table", args.confidence))
    print(f"-> {result.out}/sweep.csv, sweep.md, sweep.png")
    return 0
