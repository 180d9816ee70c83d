"""``netsim tune``: CADIC parameter tuning with the multi-objective tree-structured Parzen estimator,
and (``--protocol NAME``) any protocol whose ``Params`` declare a search space (docs/TUNING.md).

Paper: "Proposed Solution using Bayesian Optimization" (the two objectives, the tree-structured
search space), "CADIC parameter tuning" (Algorithm "CADIC Parameter Tuning using MOTPE BO", the
choice of the parameter set that minimises both objectives) and "Bayesian optimization
configurations" (Optuna, 400 trials, S = 100 start-up trials, C = 24 candidates, E = 20 episodes,
K0 = [0, 1], K1 = (0, 100], Z1 = (k1, 200], Z2 = (z1, 300]); docs/MODEL.md §7.5 (CADIC), §10.

The study
    An Optuna study with directions (minimise, minimise): the mean and the maximum, over all plants
    (episodes x subnetworks), of the finite-horizon cost (``--objective raw``, the paper's), or the
    same two statistics of log10 of the cost (``--objective log``). Every trial is evaluated on the
    same episodes 0..E-1 of the scenario's seed (common random numbers), so two trials differ only
    by their parameters.

The sampler
    ``TPESampler(n_startup_trials=S, n_ei_candidates=C, multivariate=False, constant_liar=True)``.
    Independent (per-parameter) TPE is Optuna's multi-objective default (MOTPE, as in the paper)
    and the variant that handles a define-by-run space whose bounds move from trial to trial
    (z1's lower bound is the trial's k1): the multivariate TPE models only parameters whose
    distribution is the same in every trial, so it would drop z1, z2, ... from its joint model.
    ``constant_liar`` makes the trials of one batch differ (the running ones count as bad
    observations). The sampler is re-seeded before every batch from (``--seed``, number of
    finished trials), so a study interrupted between batches and resumed asks the same trials as
    an uninterrupted one. Batches stop at the start-up count, so exactly S trials are random
    ones; as they do not depend on any result, they are asked max(B, 64) at a time (more lanes
    per network, faster).

Batched evaluation (the world once per batch)
    ``--trial-batch`` B trials are asked together. Episodes 0..E-1 are split into one contiguous
    chunk per worker; each worker computes the world of its episodes once and runs all B trials
    over it. By default (``--engine lanes``) the B trials share one protocol network whose lane
    axis is trial-major (lane b*e + j = trial b, episode j): the world of the e episodes is computed
    once per frame and tiled B times, and CADIC runs with one parameter set per lane. That amortises
    the per-network Python and SimPy cost over B*e lanes and is about 4x faster than one network per
    trial. ``--engine variants`` runs one network per trial (``Simulation(variants=...)``) with the
    registered protocol unchanged; both give the same numbers (tested), as does ``netsim run`` with
    the trial's parameters. Per-lane results do not depend on how lanes are batched, so the
    objectives do not depend on ``--workers``.

Storage and resume
    Default: an Optuna journal file ``DIR/study.journal``; ``--storage URL``: any Optuna RDB URL
    (sqlite:///path.db, postgresql://..., mysql://...), shareable by several machines. Trials are
    told as soon as their batch finishes, so Ctrl-C or a kill loses at most the running batch
    (its trials are marked FAIL; trials left RUNNING by a dead process of this host are failed on
    the next start). Re-running the same command continues to ``--trials`` finished trials; a
    finished study only rewrites the outputs. The study records the settings that define its
    objectives (resolved scenario without the tuned keys, episodes, protocol, objective) and
    refuses to continue with different ones.

Outputs in DIR (default runs/tune-NAME, NAME the scenario's name; -cadic_m appended for CADIC-M)
    trials.csv (every finished trial: number, parameters, both objectives, raw and log10
    statistics, failure fraction, Pareto flag), pareto.csv (the non-dominated trials), pareto.png,
    best.yaml (the chosen parameters as dotted scenario keys for ``netsim run --set-file``),
    tune.json (settings, timings, speed), scenario.yaml (the resolved scenario). All written
    atomically (temporary file + rename, :mod:`netsim.core.files`).

Choice rule (netsim's: the paper reports its values as the ones "which minimizes both objectives"
and names no rule for a front without such a trial)
    If one finished trial attains the minimum of both objectives, it is chosen. Otherwise the
    Pareto trial with the smallest sum of its objectives min-max normalised over the Pareto set.
    The rule that applied is printed and written as a comment in best.yaml.

Modules: :mod:`~netsim.studies.tune.space` (the search space), :mod:`~netsim.studies.tune.lanes` (evaluating
trials), :mod:`~netsim.studies.tune.pareto` (the Pareto set and the choice rule),
:mod:`~netsim.studies.tune.storage` (study storage, setup fingerprint, sampler), :mod:`~netsim.studies.tune.outputs`
(the files of DIR), :mod:`~netsim.studies.tune.objectives` (what can be minimised) and
:mod:`~netsim.studies.tune.command`
(the study loop of ``netsim tune``; its arguments: :mod:`netsim.commands.tune`). The names below are
imported from their modules on first use, so that ``import netsim.studies.tune.objectives`` stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

# module of this package -> the names it exports here
_EXPORTS = {
    "command": ("PROTOCOL_CHOICES", "STARTUP_BATCH", "cmd_tune"),
    "lanes": (
        "MAX_LANES_PER_TASK",
        "Evaluator",
        "episode_chunks",
        "evaluate_chunk",
        "objective_values",
        "trial_statistics",
    ),
    "objectives": ("OBJECTIVES", "STAT_KEYS"),
    "outputs": ("trial_rows", "write_outputs"),
    "pareto": ("choose", "pareto_mask"),
    "space": (
        "K0_RANGE",
        "K1_HIGH",
        "open_low",
        "overrides",
        "overrides_of",
        "params_from",
        "params_of",
        "protocol_space",
        "suggest",
        "suggest_params",
        "threshold_high",
    ),
    "storage": ("OWNER_ATTR", "SETUP_ATTR", "fail_stale_trials", "make_sampler", "open_storage", "setup_fingerprint"),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = list(_HOME)


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
