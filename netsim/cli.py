"""The ``netsim`` command."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from netsim import config
from netsim.argtypes import positive_int as _positive_int
from netsim.errors import UserError


def _overrides(args) -> dict:
    out = config.command_line_overrides(getattr(args, "set", None), getattr(args, "set_file", None))
    for flag, key in (("episodes", "episodes"), ("seed", "seed"), ("batch", "batch")):
        if getattr(args, flag, None) is not None:
            out[key] = getattr(args, flag)
    if getattr(args, "protocols", None):
        out["protocols"] = [p.strip() for p in args.protocols.split(",") if p.strip()]
    return out


def _scenario(args):
    return config.load(args.scenario, _overrides(args))


def cmd_validate(args) -> int:
    sc = _scenario(args)
    sys.stdout.write(sc.to_yaml())
    return 0


def cmd_run(args) -> int:
    from netsim import runner
    from netsim.report import print_report, write_summaries

    sc = _scenario(args)
    out = Path(args.out or f"runs/{sc.name}")
    info = runner.run(sc, out, workers=args.workers, executor=args.executor, trace=args.trace,
                      progress=not args.quiet)
    print(f"{sc.name}: {info.episodes_run} episodes run, {info.episodes_resumed} resumed, "
          f"{info.seconds:.1f} s -> {out}")
    write_summaries(out)
    print_report(out, "table")
    return 0


def cmd_report(args) -> int:
    from netsim.report import print_report

    print_report(Path(args.dir), args.format)
    return 0


def cmd_trace(args) -> int:
    from netsim.report import print_trace

    print_trace(Path(args.dir), lane=args.lane, subnet=args.subnet, kind=args.kind, frames=args.frames,
                protocol=args.protocol, fmt=args.format, limit=args.limit)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="netsim", description="Protocol simulator for interference coordination "
                                "in 6G in-factory subnetworks (SimPy, batch-first).")
    sub = p.add_subparsers(dest="verb", required=True, metavar="VERB")

    def scenario_args(sp, with_run_flags: bool = True) -> None:
        sp.add_argument("scenario", help="scenario YAML file (see scenarios/)")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="override a dotted scenario key, e.g. --set protocol.cadic.k0=0.4 (repeatable)")
        sp.add_argument("--set-file", action="append", metavar="YAML",
                        help="a flat mapping of dotted keys to values (e.g. best.yaml from netsim tune)")
        if with_run_flags:
            sp.add_argument("--episodes", type=_positive_int, help="number of episodes")
            sp.add_argument("--protocols", help="comma-separated protocol names")
            sp.add_argument("--seed", type=int, help="base seed")
            sp.add_argument("--batch", type=_positive_int, help="lanes per batch (episodes run in lockstep)")

    sp = sub.add_parser("validate", help="check a scenario and print the resolved one")
    scenario_args(sp)
    sp.set_defaults(fn=cmd_validate)

    sp = sub.add_parser("run", help="run a scenario and print the comparison tables")
    scenario_args(sp)
    sp.add_argument("--out", help="run directory (default runs/NAME); an existing partial run is resumed")
    sp.add_argument("--workers", type=_positive_int, help="local worker processes (default: all cores)")
    sp.add_argument("--executor", default="local", help="'local' (default) or dask://HOST:PORT")
    sp.add_argument("--trace", action="store_true", help="also write per-event rows of the trace lanes")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.set_defaults(fn=cmd_run)

    sp = sub.add_parser("report", help="print the control-cost and overhead tables of a finished run")
    sp.add_argument("dir", help="run directory")
    sp.add_argument("--format", choices=("table", "csv", "markdown"), default="table")
    sp.set_defaults(fn=cmd_report)

    sp = sub.add_parser("trace", help="show the per-message trace of a run (run it with --trace)")
    sp.add_argument("dir", help="run directory")
    sp.add_argument("--lane", type=int, help="episode index of the lane")
    sp.add_argument("--subnet", type=int, help="subnetwork index")
    sp.add_argument("--kind", help="message kind, e.g. UL_DATA (comma-separated for several)")
    sp.add_argument("--protocol", help="protocol name")
    sp.add_argument("--frames", help="frame range A:B (B excluded)")
    sp.add_argument("--limit", type=_positive_int, default=None, help="at most this many rows")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
    sp.set_defaults(fn=cmd_trace)

    import importlib

    for extra in ("netsim.tune", "netsim.ablate", "netsim.reproduce"):
        try:
            module = importlib.import_module(extra)
        except ModuleNotFoundError as exc:
            if exc.name != extra:  # a missing dependency, not a missing verb
                raise
            continue
        module.add_parser(sub, scenario_args)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.fn(args)
    except UserError as exc:
        print(f"netsim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("netsim: interrupted; finished batches are kept, run the same command again to resume",
              file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
