"""``netsim reproduce``: every result of the paper's Main Results section (netsim/studies/reproduce/)."""

from __future__ import annotations

import argparse
import textwrap
import time
from pathlib import Path

from netsim.core.argtypes import positive_int
from netsim.studies.reproduce.plan import FULL, QUICK, SIZES, Sizes

HELP = "run and render every result of the paper's Main Results section"
ORDER = 100  # its place in `netsim --help`
FORMATTER = argparse.RawDescriptionHelpFormatter
DESCRIPTION = """\
Run and render every result of the paper's Main Results section from scratch: the plants' response
to the inter-arrival time, the cost and BLER CCDFs at N = 15 (both profiles, plus CADIC re-tuned),
CADIC's policy and one plant's trace, the 99%/99.9% cost for N = 10, 15, 20, the train-N x
execution-N sensitivity table, the execution-cost table, the sub-band balance and CADIC (Modified)'s
transmissions relative to SISA, and the ablation between the two profiles; then DIR/report.md.
Every step writes into its own subdirectory of DIR; re-running the command skips finished steps and
resumes an interrupted one."""


def describe(s: Sizes) -> str:
    """One line of what ``s`` runs (the --help text)."""
    frames = f"{s.frames} frames per episode" if s.frames else "1000 frames per episode"
    abl = f"{s.ablation_episodes} episodes" + (f" x {s.ablation_frames} frames" if s.ablation_frames else "")
    return (
        f"{s.n15_episodes} episodes at N = 15, {s.density_episodes} per density cell, "
        f"{s.sensitivity_episodes} per sensitivity cell, {s.interarrival_episodes} per inter-arrival point, "
        f"tuning {s.tune_trials} trials x {s.tune_episodes} episodes ({s.tune_startup} start-up, "
        f"{s.tune_candidates} candidates), {frames}, ablation {abl}, {s.resamples} bootstrap resamples"
    )


def _epilog() -> str:
    def block(flag: str, s: Sizes, extra: str) -> str:
        return textwrap.fill(
            describe(s) + extra,
            width=100,
            initial_indent=f"  {flag:<8} ",
            subsequent_indent=" " * 11,
            break_on_hyphens=False,
        )

    return (
        "sizes:\n"
        + block("--quick", QUICK, ": a few minutes on 2 cores (the default)")
        + "\n"
        + block("--full", FULL, ": the paper's")
        + "\n\nexample:\n"
        "  netsim reproduce --quick --out runs/reproduce-quick\n"
        "  netsim reproduce --full --out runs/reproduce-full --workers 2"
    )


EPILOG = _epilog()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument(
        "--quick",
        dest="sizes",
        action="store_const",
        const="quick",
        help="scaled-down sizes, a few minutes on 2 cores (default)",
    )
    g.add_argument("--full", dest="sizes", action="store_const", const="full", help="the paper's sizes")
    g.add_argument("--sizes", dest="sizes", choices=sorted(SIZES), help=argparse.SUPPRESS)
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="output directory (default runs/reproduce-quick or runs/reproduce-full); re-running resumes",
    )
    parser.add_argument("--workers", type=positive_int, help="local worker processes (default: all cores)")
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bars or lines of the steps' commands (step lines remain)"
    )
    parser.add_argument(
        "--scenarios",
        metavar="DIR",
        help="directory of the paper-n*.yaml and authors-n*.yaml scenarios (default: the repository's scenarios/)",
    )
    parser.set_defaults(sizes=None)


def run(args: argparse.Namespace) -> int:
    from netsim.studies.reproduce.plan import Reproduction, default_scenarios
    from netsim.studies.reproduce.report import write_report

    sizes = SIZES[args.sizes or "quick"]
    out = Path(args.out or f"runs/reproduce-{sizes.name}")
    scenarios = Path(args.scenarios) if args.scenarios else default_scenarios()
    argv = ["reproduce", f"--{sizes.name}" if sizes.name != "tiny" else "--sizes=tiny", "--out", str(out)]
    if args.workers:
        argv += ["--workers", str(args.workers)]
    if args.quiet:
        argv += ["--quiet"]

    def say(text: str) -> None:
        print(text, flush=True)

    out = out.resolve()
    repro = Reproduction(
        out=out, sizes=sizes, workers=args.workers, scenarios=scenarios.resolve(), say=say, quiet=args.quiet
    )
    say(f"netsim reproduce --{sizes.name} -> {out}")
    t0 = time.perf_counter()
    statuses = repro.execute()
    path = write_report(repro, statuses, argv, time.perf_counter() - t0)
    say(f"report: {path} ({time.perf_counter() - t0:.1f} s)")
    return 0
