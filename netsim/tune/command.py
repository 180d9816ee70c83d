"""``netsim tune``: the command line and the study loop (ask a batch, evaluate it, tell it)."""

from __future__ import annotations

import argparse
import math
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

from netsim import config, files, memory, runner
from netsim.argtypes import nonnegative_int as _nonnegative_int
from netsim.argtypes import positive_int as _positive_int
from netsim.errors import UserError
from netsim.tune.lanes import OBJECTIVES, Evaluator, objective_values, trial_statistics
from netsim.tune.outputs import objective_columns, write_outputs, write_validation
from netsim.tune.space import suggest_params
from netsim.tune.storage import (
    OWNER_ATTR,
    SETUP_ATTR,
    _diff_keys,
    _one_line,
    fail_stale_trials,
    make_sampler,
    open_storage,
    setup_fingerprint,
)

PROTOCOL_CHOICES = ("cadic", "cadic_m")  # the repository's tunable protocols (a plugin may add a variant)
TUNED_PARAMS = ("k0", "k1", "thresholds")  # the search space (netsim.tune.space), per lane
STARTUP_BATCH = 64  # start-up (random) trials are asked up to this many at a time


DESCRIPTION = """\
Tune CADIC's k0, k1 and sub-band thresholds z1 < z2 < ... with Optuna's multi-objective TPE
(paper: "CADIC parameter tuning"; defaults: its 400 trials, 100 start-up trials, 24 candidates,
20 episodes). The objectives, all minimised, are over all plants of episodes 0..E-1 of the scenario's
seed (the same episodes for every trial): by default the paper's two, the mean and the maximum
finite-horizon cost (--objectives chooses others). With --validate E2, the Pareto set is re-run on E2
fresh episodes of another seed and the pick is made on those.
Search space: k0 in [0,1], k1 in (0,100], z1 in (k1,200], z_i in (z_{i-1},100(i+1)].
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


def add_parser(sub, scenario_args) -> None:
    sp = sub.add_parser(
        "tune",
        help="tune CADIC's parameters with multi-objective TPE (Optuna)",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    scenario_args(sp, with_run_flags=False)
    sp.add_argument(
        "--trials", type=_positive_int, default=400, help="finished trials the study should hold in total (default 400)"
    )
    sp.add_argument(
        "--startup", type=_nonnegative_int, default=100, help="random start-up trials before TPE (default 100)"
    )
    sp.add_argument(
        "--candidates",
        type=_positive_int,
        default=24,
        help="TPE candidates per suggestion, n_ei_candidates (default 24)",
    )
    sp.add_argument(
        "--episodes",
        type=_positive_int,
        default=20,
        help="episodes 0..E-1 per trial, the same for every trial (default 20)",
    )
    sp.add_argument(
        "--seed",
        type=_nonnegative_int,
        default=None,
        help="TPE sampler seed (default: the scenario's seed; the episodes always use the "
        "scenario's seed, change it with --set seed=...)",
    )
    sp.add_argument(
        "--storage",
        metavar="URL",
        help="Optuna RDB URL (sqlite:///tune.db, postgresql://user@host/db, ...) or a "
        "*.journal file (default: DIR/study.journal)",
    )
    sp.add_argument("--study", metavar="NAME", help="study name (default tune-NAME[-cadic_m])")
    sp.add_argument("--out", metavar="DIR", help="output directory (default runs/<study name>)")
    sp.add_argument("--workers", type=_positive_int, help="local worker processes (default: all cores)")
    sp.add_argument(
        "--objective",
        choices=("raw", "log"),
        default="raw",
        help="statistics of the cost (raw, the paper's) or of log10(cost); see below",
    )
    sp.add_argument(
        "--objectives",
        type=_objective_list,
        metavar="NAMES",
        help=f"objectives by name, comma-separated ({', '.join(OBJECTIVES)}; default mean,max); see below",
    )
    sp.add_argument(
        "--validate",
        type=_positive_int,
        metavar="E2",
        help="re-run the Pareto set on E2 episodes of another seed and pick on those (see below)",
    )
    sp.add_argument(
        "--validate-top",
        type=_positive_int,
        metavar="K",
        help="validate only the K Pareto trials of smallest normalised objectives (default: all)",
    )
    sp.add_argument(
        "--validate-seed",
        type=_nonnegative_int,
        metavar="S",
        help="seed of the validation episodes (default: the scenario's seed + 1)",
    )
    sp.add_argument(
        "--protocol",
        default="cadic",
        help="the policy tuned: cadic (default), cadic_m, or a plugin's protocol that reads protocol.cadic "
        "and takes k0, k1 and thresholds per lane",
    )
    sp.add_argument(
        "--trial-batch",
        type=_positive_int,
        default=16,
        metavar="B",
        help="trials asked and evaluated together over one world (default 16; the random "
        "start-up trials max(B, 64) at a time)",
    )
    sp.add_argument(
        "--engine",
        choices=("lanes", "variants"),
        default="lanes",
        help="lanes: the batch's trials as lanes of one network (fast, default); "
        "variants: one network per trial (reference)",
    )
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.set_defaults(fn=cmd_tune)


def _overrides(args) -> dict:
    return config.command_line_overrides(getattr(args, "set", None), getattr(args, "set_file", None))


def _objective_list(text: str) -> tuple[str, ...]:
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


def objectives_of(args) -> tuple[str, ...]:
    """The study's objectives: --objectives, else the pair --objective names (raw: mean, max; log:
    log_mean, log_max)."""
    if getattr(args, "objectives", None):
        if args.objective != "raw":
            raise UserError("--objectives and --objective: give one of them")
        return tuple(args.objectives)
    return ("log_mean", "log_max") if args.objective == "log" else ("mean", "max")


def objective_label(objectives: tuple[str, ...]) -> str:
    """How the study's setup names its objectives (``raw`` and ``log`` for the two pairs of --objective,
    so studies made before --objectives resume)."""
    pairs: dict[tuple[str, ...], str] = {("mean", "max"): "raw", ("log_mean", "log_max"): "log"}
    return pairs.get(objectives, ",".join(objectives))


def check_tunable(name: str) -> str:
    """``name`` if netsim tune can tune it: a registered protocol that reads ``protocol.cadic`` and takes
    k0, k1 and thresholds per lane (``lane_param_shapes``: CADIC, CADIC (Modified), a plugin's variant of
    them); a one-line UserError saying why not otherwise."""
    from protocols import PROTOCOLS

    if name not in PROTOCOLS:
        known = ", ".join(PROTOCOLS.names())
        raise UserError(f"--protocol {name}: unknown protocol (known: {known}; a plugin's needs --plugin FILE)")
    cls = PROTOCOLS.get(name)
    if cls.section != "cadic" or any(k not in cls.lane_param_shapes for k in TUNED_PARAMS):
        reads = f"protocol.{cls.section}" if cls.section else "no parameter section"
        per_lane = ", ".join(cls.lane_param_shapes) or "none"
        raise UserError(
            f"--protocol {name}: nothing to tune: netsim tune searches CADIC's k0, k1 and thresholds "
            f"(protocol.cadic, given per lane); {name} reads {reads} and takes per lane: {per_lane}"
        )
    return name


def cmd_tune(args) -> int:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    check_tunable(args.protocol)
    sc = config.load(args.scenario, _overrides(args))
    objectives_of(args)  # refuse a conflict before anything is made
    if args.validate_seed is not None and args.validate_seed == sc.seed:
        raise UserError(
            f"--validate-seed {args.validate_seed}: the validation episodes need another seed than the scenario's"
        )
    if (args.validate_top is not None or args.validate_seed is not None) and args.validate is None:
        raise UserError("--validate-top and --validate-seed need --validate E2")
    memory.check(
        sc, args.workers, args.force, lanes=args.episodes, protocols=[args.protocol]
    )  # refuse before any output
    protocol = args.protocol
    study_name = args.study or f"tune-{sc.name}" + ("" if protocol == "cadic" else f"-{protocol}")
    out = Path(args.out or f"runs/{study_name}")
    with files.output_dir(out, verb="tune") as made:  # stopped before a trial is told: nothing made here is left
        return _tune(args, sc, made, study_name)


def _tune(args, sc, made: files.OutputDir, study_name: str) -> int:
    """The study loop of ``cmd_tune`` in the prepared directory ``made.path``."""
    import optuna
    from optuna.trial import TrialState
    from tqdm import tqdm

    out = made.path
    L1 = sc.radio.n_subbands - 1
    protocol, E = args.protocol, args.episodes
    objectives = objectives_of(args)
    objective = objective_label(objectives)
    storage, storage_desc = open_storage(args.storage, out)
    try:
        study = optuna.create_study(
            study_name=study_name, storage=storage, load_if_exists=True, directions=["minimize"] * len(objectives)
        )
    except Exception as exc:
        raise UserError(f"--storage {storage_desc}: cannot open study {study_name} ({_one_line(exc)})") from None
    if len(study.directions) != len(objectives) or any(
        d != optuna.study.StudyDirection.MINIMIZE for d in study.directions
    ):
        raise UserError(
            f"study {study_name} in {storage_desc} is not a {len(objectives)}-objective minimisation study "
            f"(objectives {', '.join(objectives)}); use another --study / --out"
        )
    setup = setup_fingerprint(sc, E, protocol, objective)
    old = study.user_attrs.get(SETUP_ATTR)
    if old is None:
        if study.get_trials(deepcopy=False):
            raise UserError(f"study {study_name} in {storage_desc} was not made by netsim tune; use another --study")
        study.set_user_attr(SETUP_ATTR, setup)
    elif old != setup:
        keys = ", ".join(_diff_keys(old, setup)[:4])
        raise UserError(
            f"study {study_name} in {storage_desc} was made with other settings ({keys}); "
            f"use the same ones, or another --study / --out"
        )
    files.atomic_write(out / "scenario.yaml", sc.to_yaml())
    stale = fail_stale_trials(study, storage)

    seed = sc.seed if args.seed is None else args.seed
    workers = args.workers or os.cpu_count() or 1
    owner = f"{socket.gethostname()}:{os.getpid()}"
    meta = {
        "study": study_name,
        "storage": storage_desc,
        "scenario": str(args.scenario),
        "scenario_name": sc.name,
        "seed": sc.seed,
        "episodes": E,
        "frames": sc.frames,
        "n_subnets": sc.deployment.n_subnets,
        "protocol": protocol,
        "objective": objective,
        "objectives": list(objectives),
        "trials_target": args.trials,
        "sampler": {
            "name": "TPESampler",
            "seed": seed,
            "n_startup_trials": args.startup,
            "n_ei_candidates": args.candidates,
            "multivariate": False,
            "constant_liar": True,
            "reseeded": "per batch from (seed, finished trials)",
        },
        "trial_batch": args.trial_batch,
        "workers": workers,
        "engine": args.engine,
    }

    def n_complete() -> int:
        return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))

    def best_so_far() -> dict:
        vals = [t.values for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
        if not vals:
            return {}
        v = np.array(vals, float)
        return {name: f"{v[:, i].min():.4g}" for i, name in enumerate(objectives)}

    resumed = n_complete()
    evaluator = Evaluator(sc, protocol, E, workers, args.engine)
    bar = tqdm(
        total=args.trials,
        initial=min(resumed, args.trials),
        unit="trial",
        desc=study_name,
        disable=args.quiet,
        dynamic_ncols=True,
        file=sys.stderr,
    )
    bar.set_postfix(best_so_far())
    evaluated, t_eval = 0, 0.0
    pending: list[optuna.trial.Trial] = []
    t0 = time.perf_counter()
    interrupted = False
    try:
        while True:
            done = n_complete()
            if done >= args.trials:
                break
            n = min(args.trial_batch, args.trials - done)
            if done < args.startup:  # random trials do not depend on results: larger batches
                n = min(max(args.trial_batch, STARTUP_BATCH), args.trials - done, args.startup - done)
            study.sampler = make_sampler(seed, done, args.startup, args.candidates)
            pending, params = [], []
            for _ in range(n):
                trial = study.ask()
                pending.append(trial)
                trial.set_user_attr(OWNER_ATTR, owner)
                params.append(suggest_params(trial, L1))
            t1 = time.perf_counter()
            cost, failed = evaluator(params)
            t_eval += time.perf_counter() - t1
            for b, trial in enumerate(pending):
                stats = trial_statistics(cost[b], failed[b])
                for k, v in stats.items():
                    trial.set_user_attr(k, v)
                study.tell(trial, objective_values(stats, objectives))
            made.keep()
            evaluated += len(pending)
            pending = []
            bar.update(n)
            bar.set_postfix(best_so_far())
    except KeyboardInterrupt:
        interrupted = True
        evaluator.close(abort=True)
        for trial in pending:
            try:
                study.tell(trial, state=TrialState.FAIL)
            except Exception:
                pass
        raise
    finally:
        bar.close()
        evaluator.close()
        seconds = time.perf_counter() - t0
        speed = evaluated * E / t_eval if t_eval > 0 else float("nan")
        meta.update(
            {
                "trials_evaluated_now": evaluated,
                "trials_resumed": resumed,
                "stale_trials_failed": stale,
                "seconds_last_invocation": round(seconds, 3),
                "seconds_evaluating": round(t_eval, 3),
                "trial_episodes_per_second": None if math.isnan(speed) else round(speed, 3),
                "worker_cpu_seconds": round(evaluator.cpu_seconds, 3),
                "interrupted": interrupted,
                "versions": runner.versions(),
            }
        )
        log = (lambda s: print(s, file=sys.stderr)) if interrupted else print
        chosen = write_outputs(out, study, sc, L1, objectives, protocol, meta, log)

    total = n_complete()
    print(f"{study_name}: {total} finished trials ({resumed} resumed, {evaluated} run now) -> {out}")
    if chosen is not None:
        from analysis.tables import render

        cols = (
            ["number", "k0", "k1"]
            + [f"z{i}" for i in range(1, L1 + 1)]
            + objective_columns(objectives)
            + [
                c
                for c in ("mean_cost", "max_cost", "failed_fraction")
                if f"objective_{c}" not in objective_columns(objectives)
            ]
        )
        print(f"Pareto set ({len(chosen['pareto_rows'])} trials, objective {objective}):")
        print(render(chosen["pareto_rows"], cols), end="")
        p = {"k0": chosen["k0"], "k1": chosen["k1"], "thresholds": [chosen[f"z{i}"] for i in range(1, L1 + 1)]}
        thr = ", ".join(f"{z:.4g}" for z in p["thresholds"])
        print(
            f"chosen: trial {chosen['number']} ({chosen['rule']}): k0 = {p['k0']:.4g}, k1 = {p['k1']:.4g}, "
            f"thresholds = [{thr}]; mean cost {chosen['mean_cost']:.4g}, max cost {chosen['max_cost']:.4g}"
            f" -> {out / 'best.yaml'}"
        )
    if evaluated:
        print(
            f"speed: {evaluated} trials x {E} episodes in {t_eval:.1f} s ({seconds:.1f} s with sampling and "
            f"storage) = {evaluated * E / t_eval:.2f} "
            f"trial-episodes/s ({sc.frames} frames, N = {sc.deployment.n_subnets}, {evaluator.workers} "
            f"workers, trial batch {args.trial_batch}, engine {args.engine}); worker CPU "
            f"{evaluator.cpu_seconds:.1f} s = {evaluated * E / max(evaluator.cpu_seconds, 1e-9):.2f} "
            f"trial-episodes per CPU second"
        )
    else:
        print("speed: no trial run in this invocation (the study already holds --trials finished trials)")
    if chosen is not None and args.validate:
        _validate(args, sc, out, objectives, chosen, meta, workers, study_name)
    return 0


def _validate(args, sc, out: Path, objectives: tuple[str, ...], chosen: dict, meta: dict, workers: int, name: str):
    """Re-run the Pareto trials (or the best --validate-top of them) on --validate episodes of the
    validation seed, and pick on the validated objectives (write_validation)."""
    import json

    from tqdm import tqdm

    from analysis.tables import render
    from netsim.tune.outputs import _params_of_row

    seed = sc.seed + 1 if args.validate_seed is None else args.validate_seed
    E2 = args.validate
    cols = objective_columns(objectives)
    rows = _ranked_pareto(chosen["pareto_rows"], cols)[: args.validate_top or None]
    cache_path = out / "validation-cache.json"
    key = f"seed {seed}, episodes {E2}"
    cache: dict = {}
    if cache_path.exists():
        cache = json.loads(cache_path.read_text()).get(key, {})

    def cache_key(r: dict) -> str:
        return json.dumps(_params_of_row(r), sort_keys=True)

    todo = [r for r in rows if cache_key(r) not in cache]
    vsc = sc.model_copy(update={"seed": seed})
    evaluator = Evaluator(vsc, args.protocol, E2, workers, args.engine)
    bar = tqdm(total=len(rows), initial=len(rows) - len(todo), unit="trial", desc=f"validate {name}",
               disable=args.quiet, dynamic_ncols=True, file=sys.stderr)  # fmt: skip
    try:
        for i in range(0, len(todo), args.trial_batch):
            batch = todo[i : i + args.trial_batch]
            cost, failed = evaluator([_params_of_row(r) for r in batch])
            for b, r in enumerate(batch):
                st = trial_statistics(cost[b], failed[b])
                cache[cache_key(r)] = {**st, **dict(zip(cols, objective_values(st, objectives)))}
            files.atomic_write(cache_path, json.dumps({key: cache}, indent=1))  # finished work is kept
            bar.update(len(batch))
    finally:
        bar.close()
        evaluator.close()
    validated = [cache[cache_key(r)] for r in rows]
    settings = {"episodes": E2, "seed": seed, "candidates": len(rows), "pareto_trials": len(chosen["pareto_rows"])}
    pick = write_validation(out, rows, validated, objectives, chosen, meta, settings)
    show = ["number", *[f"train_{c}" for c in cols], *[f"validated_{c}" for c in cols]]
    show += ["validated_failed_fraction", "validated_p99_cost", "validated_pareto"]
    print(f"validation: {len(rows)} Pareto trials on {E2} episodes of seed {seed}:")
    print(render(pick["rows"], show), end="")
    p = _params_of_row(pick)
    thr = ", ".join(f"{z:.4g}" for z in p["thresholds"])
    print(
        f"validated pick: trial {pick['number']} ({pick['rule']}): k0 = {p['k0']:.4g}, k1 = {p['k1']:.4g}, "
        f"thresholds = [{thr}] -> {out / 'best.yaml'} (the training pick, trial {chosen['number']}: "
        f"{out / 'best_train.yaml'})"
    )


def _ranked_pareto(rows: list[dict], cols: list[str]) -> list[dict]:
    """Pareto rows by the sum of their objectives min-max normalised over the set (the pick rule's
    score), smallest first; ties by trial number."""
    from netsim.tune.pareto import normalised_scores

    score = normalised_scores(np.array([[r[c] for c in cols] for r in rows], float))
    order = sorted(range(len(rows)), key=lambda i: (score[i], rows[i]["number"]))
    return [rows[i] for i in order]
