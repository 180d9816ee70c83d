"""The arguments several verbs share, defined once: the scenario and its overrides, the bootstrap
intervals. Nothing heavy is imported here (netsim.scenario.config is imported when the overrides are read)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from netsim.core.argtypes import nonnegative_int, open_unit_interval, positive_int, protocol_list

if TYPE_CHECKING:
    from netsim.scenario.config import Scenario

# the flags of add_scenario_arguments(run_flags=True) that override the scenario key of their name
RUN_FLAGS = ("episodes", "seed", "batch")


def add_set_arguments(parser: argparse.ArgumentParser, *, both: bool = False) -> None:
    """``--set KEY=VALUE`` and ``--set-file YAML`` (``both``: applied to the two scenarios of ``ablate``)."""
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a dotted key in both scenarios, e.g. --set frames=200 (repeatable)"
        if both
        else "override a dotted scenario key, e.g. --set protocol.cadic.k0=0.4 (repeatable)",
    )
    parser.add_argument(
        "--set-file",
        action="append",
        metavar="YAML",
        help="a flat mapping of dotted keys to values, applied to both scenarios"
        if both
        else "a flat mapping of dotted keys to values (e.g. best.yaml from netsim tune)",
    )


def add_scenario_arguments(parser: argparse.ArgumentParser, run_flags: bool = True) -> None:
    """The scenario file, ``--set``, ``--set-file``, ``--force`` and (``run_flags``) ``--episodes``,
    ``--protocols``, ``--seed`` and ``--batch``, which :func:`overrides` turns into scenario keys."""
    parser.add_argument("scenario", help="scenario YAML file (see scenarios/)")
    add_set_arguments(parser)
    parser.add_argument(
        "--force", action="store_true", help="run even if the estimated peak memory exceeds the memory available"
    )
    if run_flags:
        parser.add_argument("--episodes", type=positive_int, help="number of episodes")
        parser.add_argument("--protocols", type=protocol_list, help="comma-separated protocol names")
        parser.add_argument("--seed", type=nonnegative_int, help="base seed (>= 0)")
        parser.add_argument("--batch", type=positive_int, help="lanes per batch (episodes run in lockstep)")


def add_interval_arguments(parser: argparse.ArgumentParser) -> None:
    """``--confidence`` and ``--resamples`` of the verbs that report bootstrap intervals."""
    parser.add_argument(
        "--confidence",
        type=open_unit_interval,
        default=0.95,
        help="confidence level of the bootstrap intervals (default 0.95)",
    )
    parser.add_argument("--resamples", type=positive_int, default=2000, help="bootstrap resamples (default 2000)")


def set_overrides(args: argparse.Namespace) -> dict:
    """The dotted scenario keys of ``--set-file`` and ``--set`` (the later wins)."""
    from netsim.scenario import config

    return config.command_line_overrides(args.set, args.set_file)


def overrides(args: argparse.Namespace) -> dict:
    """:func:`set_overrides` plus the run flags of a verb that took ``add_scenario_arguments(run_flags=True)``."""
    out = set_overrides(args)
    for flag in RUN_FLAGS:
        if getattr(args, flag) is not None:
            out[flag] = getattr(args, flag)
    if args.protocols is not None:
        out["protocols"] = args.protocols.split(",")
    return out


def load_scenario(args: argparse.Namespace) -> Scenario:
    """The validated scenario of ``args``, refused if its estimated peak memory does not fit."""
    from netsim.scenario import config, memory

    sc = config.load(args.scenario, overrides(args))
    memory.check(sc, workers=getattr(args, "workers", None), force=args.force)
    return sc
