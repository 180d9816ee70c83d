"""``netsim tune``: the study loop (ask a batch, evaluate it, tell it); its arguments are in
netsim/commands/tune.py."""

from __future__ import annotations

import math
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

from netsim.commands.common import set_overrides
from netsim.core import files, results
from netsim.core.errors import UserError
from netsim.scenario import config, memory
from netsim.studies import runner
from netsim.studies.tune.lanes import Evaluator, objective_values, trial_statistics
from netsim.studies.tune.outputs import objective_columns, params_of_row, write_outputs, write_validation
from netsim.studies.tune.space import describe, describe_space, per_lane_fields, protocol_space, suggest
from netsim.studies.tune.storage import (
    OWNER_ATTR,
    fail_stale_trials,
    make_sampler,
    one_line,
    open_storage,
    settle_setup,
    setup_fingerprint,
)

# the repository's tunable protocols (their Params declare a search space; a plugin's may too)
PROTOCOL_CHOICES = ("cadic", "cadic_m", "sisa", "sisa_pc", "seq_greedy", "cadic_dchi", "pair_guard")
TUNED_PARAMS = ("k0", "k1", "thresholds")  # CADIC's search space (netsim.studies.tune.space), per lane
STARTUP_BATCH = 64  # start-up (random) trials are asked up to this many at a time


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


def check_tunable(name: str, scenario=None) -> str:
    """``name`` if netsim tune can tune it: a registered protocol whose ``Params`` declare a search space
    (``search_space(scenario)``, netsim.protocols.space; under the default scenario when none is given); a
    one-line UserError saying why not otherwise."""
    from netsim.protocols import PROTOCOLS

    if name not in PROTOCOLS:
        known = ", ".join(PROTOCOLS.names())
        raise UserError(f"--protocol {name}: unknown protocol (known: {known}; a plugin's needs --plugin FILE)")
    cls = PROTOCOLS.get(name)
    if scenario is None:
        scenario = config.build({"protocols": [name]})
    if not protocol_space(name, scenario):
        reads = f"protocol.{cls.section}" if cls.section else "no parameter section"
        raise UserError(
            f"--protocol {name}: nothing to tune: {name} reads {reads}, whose Params declare no search space "
            f"(a search_space() classmethod returning netsim.protocols.space.Dim's; docs/TUNING.md)"
        )
    return name


def cmd_tune(args) -> int:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sc = config.load(args.scenario, set_overrides(args))
    check_tunable(args.protocol, sc)
    config.build({**sc.model_dump(mode="json"), "protocols": [args.protocol]}, str(args.scenario))  # its section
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
    protocol, E = args.protocol, args.episodes
    dims = protocol_space(protocol, sc)
    objectives = objectives_of(args)
    objective = objective_label(objectives)
    storage, storage_desc = open_storage(args.storage, out)
    try:
        study = optuna.create_study(
            study_name=study_name, storage=storage, load_if_exists=True, directions=["minimize"] * len(objectives)
        )
    except Exception as exc:
        raise UserError(f"--storage {storage_desc}: cannot open study {study_name} ({one_line(exc)})") from None
    if len(study.directions) != len(objectives) or any(
        d != optuna.study.StudyDirection.MINIMIZE for d in study.directions
    ):
        raise UserError(
            f"study {study_name} in {storage_desc} is not a {len(objectives)}-objective minimisation study "
            f"(objectives {', '.join(objectives)}); use another --study / --out"
        )
    settle_setup(study, setup_fingerprint(sc, E, protocol, objective), f"study {study_name} in {storage_desc}")
    files.atomic_write(out / results.SCENARIO_YAML, sc.to_yaml())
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
        "search_space": describe_space(dims).splitlines(),
        "per_lane": list(per_lane_fields(protocol, dims)),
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
                params.append(suggest(trial, dims))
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
        chosen = write_outputs(out, study, sc, dims, objectives, protocol, meta, log)

    total = n_complete()
    print(f"{study_name}: {total} finished trials ({resumed} resumed, {evaluated} run now) -> {out}")
    if chosen is not None:
        from netsim.analysis.tables import render

        cols = (
            ["number", *(d.name for d in dims)]
            + objective_columns(objectives)
            + [
                c
                for c in ("mean_cost", "max_cost", "failed_fraction")
                if f"objective_{c}" not in objective_columns(objectives)
            ]
        )
        print(f"Pareto set ({len(chosen['pareto_rows'])} trials, objective {objective}):")
        print(render(chosen["pareto_rows"], cols), end="")
        p = params_of_row(chosen, dims)
        print(
            f"chosen: trial {chosen['number']} ({chosen['rule']}): {describe(p)}; mean cost "
            f"{chosen['mean_cost']:.4g}, max cost {chosen['max_cost']:.4g} -> {out / 'best.yaml'}"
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

    from netsim.analysis.tables import render
    from netsim.protocols import PROTOCOLS

    dims = protocol_space(args.protocol, sc)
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
        return json.dumps(params_of_row(r, dims), sort_keys=True)

    unique: dict[str, dict] = {}  # trials of equal parameters are validated once
    for r in rows:
        unique.setdefault(cache_key(r), r)
    todo = [r for k, r in unique.items() if k not in cache]
    vsc = sc.model_copy(update={"seed": seed})
    evaluator = Evaluator(vsc, args.protocol, E2, workers, args.engine)
    bar = tqdm(total=len(unique), initial=len(unique) - len(todo), unit="trial", desc=f"validate {name}",
               disable=args.quiet, dynamic_ncols=True, file=sys.stderr)  # fmt: skip
    try:
        for i in range(0, len(todo), args.trial_batch):
            batch = todo[i : i + args.trial_batch]
            cost, failed = evaluator([params_of_row(r, dims) for r in batch])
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
    section = PROTOCOLS.get(args.protocol).section
    pick = write_validation(out, rows, validated, objectives, chosen, meta, settings, dims, section)
    show = ["number", *[f"train_{c}" for c in cols], *[f"validated_{c}" for c in cols]]
    show += ["validated_failed_fraction", "validated_p99_cost", "validated_pareto"]
    print(f"validation: {len(rows)} Pareto trials on {E2} episodes of seed {seed}:")
    print(render(pick["rows"], show), end="")
    print(
        f"validated pick: trial {pick['number']} ({pick['rule']}): {describe(params_of_row(pick, dims))} -> "
        f"{out / 'best.yaml'} (the training pick, trial {chosen['number']}: {out / 'best_train.yaml'})"
    )


def _ranked_pareto(rows: list[dict], cols: list[str]) -> list[dict]:
    """Pareto rows by the sum of their objectives min-max normalised over the set (the pick rule's
    score), smallest first; ties by trial number."""
    from netsim.studies.tune.pareto import normalised_scores

    score = normalised_scores(np.array([[r[c] for c in cols] for r in rows], float))
    order = sorted(range(len(rows)), key=lambda i: (score[i], rows[i]["number"]))
    return [rows[i] for i in order]
