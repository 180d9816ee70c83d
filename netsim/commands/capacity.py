"""``netsim capacity SCENARIO --n LO:HI:STEP --target ...``: the largest N each protocol supports
(netsim/studies/capacity.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

from netsim.commands.common import add_interval_arguments, add_scenario_arguments, overrides
from netsim.core.argtypes import executor, positive_int
from netsim.core.errors import UserError

HELP = "the largest N each protocol supports under targets (grid, then bisection; paired, resumable)"
ORDER = 120  # its place in `netsim --help`
DESCRIPTION = (
    "For each protocol, the largest number of subnetworks N at which the upper end of every "
    "target's interval meets it: run the grid --n LO:HI:STEP with every protocol, then bisect between the "
    "last passing and the first failing N. Every N is a run directory OUT/n=N/ on the scenario's seed "
    "(paired episodes); re-running the same command resumes. Writes capacity.csv, capacity.md, "
    "points.csv, capacity.png and capacity.yaml."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--n", required=True, metavar="LO:HI:STEP", help="grid of N, HI included, e.g. 10:40:5")
    parser.add_argument(
        "--target",
        action="append",
        metavar="METRIC<=BOUND",
        help="METRIC (failed, p99, p999, median, mean) <= or < a number or K*PROTO (K times PROTO's estimate "
        "at the same N), e.g. 'failed<=0.001', 'p999<=2*ideal' (repeatable: all must hold)",
    )
    parser.add_argument(
        "--ratio", action="append", metavar="A/B", help="also print capacity(A)/capacity(B) and its bracket"
    )
    parser.add_argument(
        "--stop-at-failure",
        action="store_true",
        help="in the grid, run a protocol no more above its first failing N (fewer runs; a protocol that "
        "would pass again there is not seen)",
    )
    parser.add_argument("--out", help="directory of the point runs and tables (default runs/capacity-NAME)")
    parser.add_argument("--workers", type=positive_int, help="local worker processes (default: all cores)")
    parser.add_argument("--executor", type=executor, default="local", help="'local' (default) or dask://HOST:PORT")
    add_interval_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")


def run(args: argparse.Namespace) -> int:
    from netsim.analysis.tables import render
    from netsim.analysis.verbs import capacity as cap
    from netsim.scenario import config
    from netsim.studies import capacity

    grid = capacity.parse_range(args.n)
    known = config.registered_protocols()
    if not args.target:
        raise UserError("--target: give at least one, e.g. --target 'failed<=0.001'")
    targets = [cap.parse_target(t, known) for t in args.target]
    data = config.load_mapping(args.scenario)
    over = overrides(args)
    if over:
        data = config.apply_overrides(data, over)
    base = config.build(data, str(args.scenario))
    protocols = list(base.protocols)
    ratios = [capacity.parse_ratio(r, protocols) for r in args.ratio or []]
    out = Path(args.out or f"runs/capacity-{base.name}")
    res = capacity.run(
        base,
        grid,
        targets,
        out,
        base_data=data,
        protocols=protocols,
        ratios=ratios,
        workers=args.workers,
        executor=args.executor,
        progress=not args.quiet,
        force=args.force,
        confidence=args.confidence,
        n_resamples=args.resamples,
        stop_at_failure=args.stop_at_failure,
    )
    rows = cap.capacity_rows(res)
    print(render(rows, ["protocol", "capacity", "status", "last_pass", "first_fail", "non_monotone"]), end="")
    for a, b in ratios:
        print(cap.ratio_line(rows, a, b))
    for w in res.warnings:
        print(w)
    print(f"-> {out}/capacity.csv, capacity.md, points.csv, capacity.png")
    return 0
