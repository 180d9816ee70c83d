"""``netsim tune SCENARIO``: tune a protocol's parameters (default CADIC's) with multi-objective TPE
(the study: netsim/studies/tune/)."""

from __future__ import annotations

import argparse

from netsim.commands.common import add_scenario_arguments
from netsim.core.argtypes import nonnegative_int, positive_int
from netsim.studies.tune.objectives import OBJECTIVES

HELP = "tune a protocol's parameters (default CADIC's) with multi-objective TPE (Optuna)"
ORDER = 80  # its place in `netsim --help`
FORMATTER = argparse.RawDescriptionHelpFormatter
DESCRIPTION = """\
Tune CADIC's k0, k1 and sub-band thresholds z1 < z2 < ... with Optuna's multi-objective TPE
(paper: "CADIC parameter tuning"; defaults: its 400 trials, 100 start-up trials, 24 candidates,
20 episodes). The objectives, all minimised, are over all plants of episodes 0..E-1 of the scenario's
seed (the same episodes for every trial): by default the paper's two, the mean and the maximum
finite-horizon cost (--objectives chooses others). With --validate E2, the Pareto set is re-run on E2
fresh episodes of another seed and the pick is made on those.
Search space: k0 in [0,1], k1 in (0,100], z1 in (k1,200], z_i in (z_{i-1},100(i+1)].
--protocol NAME tunes any protocol whose parameters declare a search space (docs/TUNING.md):
sisa, sisa_pc (period, sweeps, ratio), seq_greedy (period), cadic_m, cadic_dchi, pair_guard.
Re-running the same command resumes the study (Ctrl-C keeps every finished trial)."""
EPILOG = """\
--objective raw | log
  raw (default, the paper's): mean and max of the cost. Use it when the plants stay stable
      for most parameter sets (costs of order 1-100): the mean then measures typical control
      quality directly.
  log: mean and max of log10(cost). Use it when some plants diverge (costs of 1e6-1e7): one
      diverged plant then dominates the raw mean, most trials look equally bad and TPE gets
      little signal; log10 keeps ranking them by how many plants diverge and by the typical
      cost (the mean becomes the geometric mean; the max ranks trials as the raw max does).
  In doubt, look at max_cost in trials.csv: if many trials reach 1e6 and the Pareto set is one
  or two points, tune again with --objective log (another --study or --out).

--objectives NAME[,NAME...]  (instead of --objective; default mean,max, the paper's)
  mean, max: the mean and the maximum cost over the trial's plants; p99: their 99th percentile;
  failed: the fraction of plants that failed; log_mean, log_max: of log10(cost) (= --objective log).

--validate E2 [--validate-top K] [--validate-seed S]
  Re-run the Pareto set (or its K trials of smallest normalised objectives) on episodes 0..E2-1 of
  seed S (default: the scenario's seed + 1), pick on the validated objectives with the same rule,
  and write both picks: best.yaml (validated) and best_train.yaml (training episodes only), with
  validation.csv. A pick made on the training episodes alone is tuned to them; the validated one is
  what holds on fresh episodes. Validated trials are kept (validation-cache.json): a re-run resumes.

outputs in --out DIR (default runs/tune-NAME): trials.csv, pareto.csv, pareto.png, best.yaml
(for `netsim run SCENARIO --set-file DIR/best.yaml`), tune.json, scenario.yaml, and the study
journal study.journal unless --storage is given; with --validate also validation.csv and
best_train.yaml.

example:
  netsim tune scenarios/paper-n15.yaml --trials 400 --episodes 20 --workers 2
  netsim run scenarios/paper-n15.yaml --set-file runs/tune-paper-n15/best.yaml --protocols cadic"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, run_flags=False)
    parser.add_argument(
        "--trials", type=positive_int, default=400, help="finished trials the study should hold in total (default 400)"
    )
    parser.add_argument(
        "--startup", type=nonnegative_int, default=100, help="random start-up trials before TPE (default 100)"
    )
    parser.add_argument(
        "--candidates",
        type=positive_int,
        default=24,
        help="TPE candidates per suggestion, n_ei_candidates (default 24)",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=20,
        help="episodes 0..E-1 per trial, the same for every trial (default 20)",
    )
    parser.add_argument(
        "--seed",
        type=nonnegative_int,
        default=None,
        help="TPE sampler seed (default: the scenario's seed; the episodes always use the "
        "scenario's seed, change it with --set seed=...)",
    )
    parser.add_argument(
        "--storage",
        metavar="URL",
        help="Optuna RDB URL (sqlite:///tune.db, postgresql://user@host/db, ...) or a "
        "*.journal file (default: DIR/study.journal)",
    )
    parser.add_argument("--study", metavar="NAME", help="study name (default tune-NAME[-cadic_m])")
    parser.add_argument("--out", metavar="DIR", help="output directory (default runs/<study name>)")
    parser.add_argument("--workers", type=positive_int, help="local worker processes (default: all cores)")
    parser.add_argument(
        "--objective",
        choices=("raw", "log"),
        default="raw",
        help="statistics of the cost (raw, the paper's) or of log10(cost); see below",
    )
    parser.add_argument(
        "--objectives",
        type=objective_list,
        metavar="NAMES",
        help=f"objectives by name, comma-separated ({', '.join(OBJECTIVES)}; default mean,max); see below",
    )
    parser.add_argument(
        "--validate",
        type=positive_int,
        metavar="E2",
        help="re-run the Pareto set on E2 episodes of another seed and pick on those (see below)",
    )
    parser.add_argument(
        "--validate-top",
        type=positive_int,
        metavar="K",
        help="validate only the K Pareto trials of smallest normalised objectives (default: all)",
    )
    parser.add_argument(
        "--validate-seed",
        type=nonnegative_int,
        metavar="S",
        help="seed of the validation episodes (default: the scenario's seed + 1)",
    )
    parser.add_argument(
        "--protocol",
        default="cadic",
        help="the protocol tuned: cadic (default) or any protocol whose Params declare a search space "
        "(sisa, sisa_pc, seq_greedy, cadic_m, cadic_dchi, pair_guard, a plugin's)",
    )
    parser.add_argument(
        "--trial-batch",
        type=positive_int,
        default=16,
        metavar="B",
        help="trials asked and evaluated together over one world (default 16; the random "
        "start-up trials max(B, 64) at a time)",
    )
    parser.add_argument(
        "--engine",
        choices=("lanes", "variants"),
        default="lanes",
        help="lanes: the batch's trials as lanes of one network (fast, default); "
        "variants: one network per trial (reference)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def objective_list(text: str) -> tuple[str, ...]:
    """--objectives: names of :data:`OBJECTIVES`, comma-separated, at least one, none twice."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("give at least one objective")
    for n in names:
        if n not in OBJECTIVES:
            raise argparse.ArgumentTypeError(f"unknown objective {n!r} (known: {', '.join(OBJECTIVES)})")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"an objective is given twice in {text!r}")
    return names


def run(args: argparse.Namespace) -> int:
    from netsim.studies.tune.command import cmd_tune

    return cmd_tune(args)
