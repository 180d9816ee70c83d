"""``netsim tune``: CADIC parameter tuning with the multi-objective tree-structured Parzen estimator.

Paper: "Proposed Solution using Bayesian Optimization" (the two objectives, the tree-structured
search space), "CADIC parameter tuning" (Algorithm "CADIC Parameter Tuning using MOTPE BO", the
choice of the parameter set that minimises both objectives) and "Bayesian optimization
configurations" (Optuna, 400 trials, S = 100 start-up trials, C = 24 candidates, E = 20 episodes,
K0 = [0, 1], K1 = (0, 100], Z1 = (k1, 200], Z2 = (z1, 300]); DESIGN.md §5 (CADIC), §7.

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
    atomically (temporary file + rename).

Choice rule (the paper selects "the parameters set that minimizes both objectives")
    If one finished trial attains the minimum of both objectives, it is chosen. Otherwise the
    Pareto trial with the smallest sum of its objectives min-max normalised over the Pareto set.
    The rule that applied is printed and written as a comment in best.yaml.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import os
import socket
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from netsim.argtypes import nonnegative_int as _nonnegative_int, positive_int as _positive_int
from netsim import config, runner
from netsim import memory
from netsim.errors import UserError

PROTOCOL_CHOICES = ("cadic", "cadic_m")
K0_RANGE = (0.0, 1.0)
K1_HIGH = 100.0
OWNER_ATTR = "netsim_owner"
SETUP_ATTR = "netsim_setup"
STARTUP_BATCH = 64  # start-up (random) trials are asked up to this many at a time
STAT_KEYS = ("mean_cost", "max_cost", "mean_log10_cost", "max_log10_cost", "failed_fraction")
MAX_LANES_PER_TASK = 1024  # trials x episodes of one worker task (memory ~ 1 MB per lane at N = 15)


# ---- the search space -------------------------------------------------------------------------
def threshold_high(i: int) -> float:
    """Upper end of z_i (1-based): Z1 = (k1, 200], Z2 = (z1, 300], ..., Z_i = (z_{i-1}, 100 (i + 1)]."""
    return 100.0 * (i + 1)


def open_low(low: float) -> float:
    """The smallest float above ``low``: [open_low(a), b] is the half-open interval (a, b] in floats."""
    return float(np.nextafter(float(low), math.inf))


def suggest_params(trial, n_thresholds: int) -> dict:
    """Define-by-run: k0 in [0, 1], k1 in (0, 100], z1 in (k1, 200], z_i in (z_{i-1}, 100 (i + 1)]."""
    k0 = trial.suggest_float("k0", *K0_RANGE)
    k1 = trial.suggest_float("k1", open_low(0.0), K1_HIGH)
    thresholds, low = [], k1
    for i in range(1, n_thresholds + 1):
        z = trial.suggest_float(f"z{i}", open_low(low), threshold_high(i))
        thresholds.append(z)
        low = z
    return {"k0": k0, "k1": k1, "thresholds": thresholds}


def params_of(trial, n_thresholds: int) -> dict:
    """The parameter dict of a finished (frozen) trial."""
    p = trial.params
    return {"k0": float(p["k0"]), "k1": float(p["k1"]),
            "thresholds": [float(p[f"z{i}"]) for i in range(1, n_thresholds + 1)]}


def overrides_of(params: dict) -> dict:
    """Dotted scenario keys of a parameter set (what best.yaml holds)."""
    return {"protocol.cadic.k0": float(params["k0"]), "protocol.cadic.k1": float(params["k1"]),
            "protocol.cadic.thresholds": [float(z) for z in params["thresholds"]]}


# ---- CADIC with one parameter set per lane ----------------------------------------------------
def _lane_protocol(name: str, scenario, k0: np.ndarray, k1: np.ndarray, thresholds: np.ndarray):
    """The registered CADIC (or CADIC-M) whose PARAMS carry k0, k1 (R,) and thresholds (R, L-1) per
    lane: its policy functions take per-lane parameters, so everything else (the PARAMS message,
    sensing, ranking, the random initial sub-band, CADIC-M's gate, the protocol name that keys its
    random streams) is the protocol's own."""
    from protocols import PROTOCOLS

    protocol = PROTOCOLS.get(name)(scenario)
    protocol.params = {"k0": np.asarray(k0, float), "k1": np.asarray(k1, float),
                       "thresholds": np.asarray(thresholds, float)}
    return protocol


class _TiledWorld:
    """The world of e episodes seen as B*e lanes (B copies, trial-major): every array whose first
    axis is the lane axis, and every dataclass made of such arrays (the plants), is tiled B times;
    everything else is the inner world's. Tiled values are cached until the next ``advance``."""

    def __init__(self, inner, copies: int):
        self._inner, self._copies, self._cache = inner, int(copies), {}
        self.episodes = list(inner.episodes) * self._copies
        self.R = inner.R * self._copies

    def _tile(self, v):
        r, b = self._inner.R, self._copies
        if isinstance(v, np.ndarray):
            if v.ndim >= 1 and v.shape[0] == r:
                return np.tile(v, (b,) + (1,) * (v.ndim - 1))
            return v
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            arrays = {f.name: getattr(v, f.name) for f in dataclasses.fields(v)
                      if isinstance(getattr(v, f.name), np.ndarray)}
            if arrays and all(a.ndim >= 1 and a.shape[0] == r for a in arrays.values()):
                return dataclasses.replace(v, **{k: self._tile(a) for k, a in arrays.items()})
        return v

    def advance(self) -> None:
        self._inner.advance()
        self._cache.clear()

    def __getattr__(self, name):
        if name.startswith("__") or name in ("_inner", "_copies", "_cache"):
            raise AttributeError(name)
        cache = self._cache
        if name not in cache:
            cache[name] = self._tile(getattr(self._inner, name))
        return cache[name]


def _lanes_simulation(scenario, episodes: Sequence[int], copies: int, protocol):
    """A Simulation whose only network is ``protocol`` over the tiled world of ``episodes``."""
    from netsim.engine.simulation import Simulation
    from netsim.world.world import World

    world = _TiledWorld(World(scenario, episodes), copies)
    return Simulation(scenario, world.episodes, protocols=[], variants=[(protocol.name, protocol, scenario)],
                      world=world)


def _with_params(data: dict, params: dict):
    return config.build(config.apply_overrides(data, overrides_of(params)), "tune trial")


def evaluate_chunk(scenario_data: dict, protocol: str, episodes: list[int], params: list[dict],
                   engine: str = "lanes") -> tuple[list[int], np.ndarray, np.ndarray]:
    """Run trials ``params`` on ``episodes`` in this process. Returns (episodes, cost (B, e, N),
    failed (B, e, N))."""
    from netsim.engine.simulation import Simulation

    sc = config.build(scenario_data)
    B, e, N = len(params), len(episodes), sc.deployment.n_subnets
    if engine == "lanes":
        k0 = np.repeat([p["k0"] for p in params], e)
        k1 = np.repeat([p["k1"] for p in params], e)
        thr = np.repeat(np.array([p["thresholds"] for p in params], float).reshape(B, -1), e, axis=0)
        proto = _lane_protocol(protocol, sc, k0, k1, thr)
        res = _lanes_simulation(sc, episodes, B, proto).run()[0]
        return episodes, res.cost.reshape(B, e, N), res.failed.reshape(B, e, N)
    if engine == "variants":
        variants = [(f"trial{i}", protocol, _with_params(scenario_data, p)) for i, p in enumerate(params)]
        results = Simulation(sc, episodes, variants=variants).run()
        return episodes, np.stack([r.cost for r in results]), np.stack([r.failed for r in results])
    raise ValueError(f"unknown engine {engine!r}")


def _timed_chunk(*args) -> tuple[tuple, float]:
    """evaluate_chunk and the CPU seconds it took in its process."""
    t = time.process_time()
    out = evaluate_chunk(*args)
    return out, time.process_time() - t


def episode_chunks(n_episodes: int, n_trials: int, workers: int) -> list[list[int]]:
    """Episodes 0..E-1 in contiguous chunks: one per worker, more if a task would exceed
    MAX_LANES_PER_TASK lanes."""
    per_task = max(1, MAX_LANES_PER_TASK // max(1, n_trials))
    parts = max(1, min(max(workers, math.ceil(n_episodes / per_task)), n_episodes))
    return [list(map(int, c)) for c in np.array_split(np.arange(n_episodes), parts)]


def trial_statistics(cost: np.ndarray, failed: np.ndarray) -> dict:
    """Statistics of one trial's (E, N) finite-horizon costs (NaN, a diverged plant, as +inf)."""
    c = np.where(np.isnan(cost), np.inf, np.asarray(cost, float))
    with np.errstate(divide="ignore"):
        lg = np.log10(np.maximum(c, np.finfo(float).tiny))
    return {"mean_cost": float(c.mean()), "max_cost": float(c.max()),
            "mean_log10_cost": float(lg.mean()), "max_log10_cost": float(lg.max()),
            "failed_fraction": float(np.mean(failed))}


def objective_values(stats: dict, objective: str) -> tuple[float, float]:
    if objective == "log":
        return stats["mean_log10_cost"], stats["max_log10_cost"]
    return stats["mean_cost"], stats["max_cost"]


class Evaluator:
    """Evaluates batches of trials on episodes 0..E-1, over a persistent process pool."""

    def __init__(self, sc, protocol: str, episodes: int, workers: int, engine: str):
        self.data = sc.model_dump(mode="json")
        self.protocol, self.episodes, self.engine = protocol, int(episodes), engine
        self.workers = max(1, min(int(workers), self.episodes))
        self.N = sc.deployment.n_subnets
        self.cpu_seconds = 0.0  # summed over the worker tasks
        self._pool = None

    def _get_pool(self):
        if self._pool is None and self.workers > 1:
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init)
        return self._pool

    def __call__(self, params: list[dict]) -> tuple[np.ndarray, np.ndarray]:
        """Costs and failure flags (B, E, N) of the trials ``params``."""
        B, E = len(params), self.episodes
        cost = np.full((B, E, self.N), np.nan)
        failed = np.zeros((B, E, self.N), bool)
        chunks = episode_chunks(E, B, self.workers)
        args = [(self.data, self.protocol, chunk, params, self.engine) for chunk in chunks]
        pool = self._get_pool()
        if pool is None:
            outs = (_timed_chunk(*a) for a in args)
        else:
            futures = [pool.submit(_timed_chunk, *a) for a in args]
            outs = (f.result() for f in futures)
        for (eps, c, f), cpu in outs:
            cost[:, eps] = c
            failed[:, eps] = f
            self.cpu_seconds += cpu
        return cost, failed

    def close(self, abort: bool = False) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if abort:  # do not wait for the running chunks of an abandoned batch
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        pool.shutdown(wait=not abort, cancel_futures=True)


def _worker_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


# ---- Pareto set and the choice rule -------------------------------------------------------------
def pareto_mask(f: np.ndarray) -> np.ndarray:
    """(n,) bool: rows of ``f`` (n, 2) not dominated (<= in both, < in one) by another row."""
    f = np.asarray(f, float)
    n = len(f)
    mask = np.ones(n, bool)
    for i in range(n):
        le = np.all(f <= f[i], axis=1)
        lt = np.any(f < f[i], axis=1)
        if np.any(le & lt):
            mask[i] = False
    return mask


def choose(f: np.ndarray, mask: np.ndarray) -> tuple[int, str]:
    """Index of the chosen row and the rule that applied (the paper's: minimise both objectives;
    else the smallest sum of objectives min-max normalised over the Pareto set). Ties: first row."""
    f = np.asarray(f, float)
    best = np.all(f == f.min(axis=0), axis=1)
    if best.any():
        return int(np.flatnonzero(best)[0]), "minimises both objectives"
    idx = np.flatnonzero(mask)
    p = f[idx]
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    with np.errstate(invalid="ignore"):
        score = np.nan_to_num(((p - lo) / span).sum(axis=1), nan=np.inf)
    k = int(np.argmin(score))
    return int(idx[k]), (f"no trial minimises both objectives; smallest sum of min-max-normalised "
                         f"objectives over the Pareto set ({len(idx)} trials, score {score[k]:.4g})")


# ---- storage and study ---------------------------------------------------------------------------
def _redact(url: str) -> str:
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        return url


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    msg = text[0] if text else ""
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def open_storage(url: str | None, out: Path):
    """(storage, description). Default: a journal file DIR/study.journal."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if url is None or ("://" not in url and url.endswith((".journal", ".log"))):
        path = out / "study.journal" if url is None else Path(url)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(str(path))), f"journal file {path}"
        except Exception as exc:
            raise UserError(f"--storage {path}: cannot open the journal file ({_one_line(exc)})") from None
    try:
        storage = optuna.storages.RDBStorage(url)
    except Exception as exc:
        raise UserError(f"--storage {_redact(url)}: cannot open ({_one_line(exc)})") from None
    return storage, _redact(url)


def setup_fingerprint(sc, episodes: int, protocol: str, objective: str) -> dict:
    """What defines a study's objectives: the resolved scenario without the tuned keys and the
    work-splitting ones, plus episodes, protocol and objective."""
    data = sc.model_dump(mode="json")
    for key in ("name", "episodes", "batch", "protocols", "trace"):
        data.pop(key, None)
    cadic = dict(data["protocol"]["cadic"])
    for key in ("k0", "k1", "thresholds"):
        cadic.pop(key, None)
    data["protocol"] = {**data["protocol"], "cadic": cadic}
    return {"scenario": data, "episodes": int(episodes), "protocol": protocol, "objective": objective}


def _diff_keys(a, b, prefix="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _diff_keys(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fail_stale_trials(study, storage) -> int:
    """Mark FAIL the RUNNING trials left by a dead ``netsim tune`` process of this host."""
    from optuna.trial import TrialState

    host, n = socket.gethostname(), 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = t.user_attrs.get(OWNER_ATTR, "")
        h, _, pid = owner.rpartition(":")
        if h == host and pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
            n += 1
    return n


def make_sampler(seed: int, finished: int, startup: int, candidates: int):
    """The TPE sampler for the batch asked after ``finished`` finished trials (see module doc)."""
    import optuna

    batch_seed = int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(finished)]).generate_state(1)[0])
    return optuna.samplers.TPESampler(seed=batch_seed, n_startup_trials=startup, n_ei_candidates=candidates,
                                      multivariate=False, constant_liar=True)


# ---- outputs ----------------------------------------------------------------------------------------
def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def trial_rows(trials, n_thresholds: int) -> list[dict]:
    rows = []
    for t in trials:
        p = params_of(t, n_thresholds)
        row = {"number": t.number, "k0": p["k0"], "k1": p["k1"]}
        row.update({f"z{i + 1}": z for i, z in enumerate(p["thresholds"])})
        row["objective_mean"], row["objective_max"] = (float(v) for v in t.values)
        row.update({k: t.user_attrs.get(k) for k in STAT_KEYS})
        rows.append(row)
    return rows


def _csv_text(rows: list[dict], columns: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([repr(v) if isinstance(v, float) else v for v in (r.get(c) for c in columns)])
    return buf.getvalue()


def write_outputs(out: Path, study, sc, n_thresholds: int, objective: str, protocol: str,
                  meta: dict, log: Callable[[str], None]) -> dict | None:
    """trials.csv, pareto.csv, pareto.png, best.yaml, tune.json. Returns the chosen row (or None)."""
    import yaml
    from optuna.trial import TrialState

    trials = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    meta = {**meta, "complete_trials": len(trials)}
    if not trials:
        _atomic_write_text(out / "tune.json", json.dumps(meta, indent=2))
        log("no finished trial yet: nothing to choose")
        return None
    rows = trial_rows(trials, n_thresholds)
    f = np.array([[r["objective_mean"], r["objective_max"]] for r in rows])
    mask = pareto_mask(f)
    ci, rule = choose(f, mask)
    for r, m in zip(rows, mask):
        r["pareto"] = bool(m)
    columns = list(rows[0].keys())
    _atomic_write_text(out / "trials.csv", _csv_text(rows, columns))
    pareto_rows = sorted((r for r in rows if r["pareto"]), key=lambda r: (r["objective_mean"], r["number"]))
    _atomic_write_text(out / "pareto.csv", _csv_text(pareto_rows, columns))

    chosen = rows[ci]
    params = params_of(trials[ci], n_thresholds)
    kind = "log10 cost" if objective == "log" else "cost"
    head = [
        f"# netsim tune: study {meta['study']} ({meta['storage']}), {len(rows)} finished trials,",
        f"# protocol {protocol}, {meta['episodes']} episodes of seed {sc.seed}, objectives: mean and max {kind}",
        f"# chosen trial {chosen['number']}: rule: {rule}",
        f"# trial {chosen['number']}: mean cost {chosen['mean_cost']:.6g}, max cost {chosen['max_cost']:.6g}, "
        f"mean log10 cost {chosen['mean_log10_cost']:.6g}, max log10 cost {chosen['max_log10_cost']:.6g}",
        f"# use: netsim run SCENARIO.yaml --set-file {out / 'best.yaml'}",
    ]
    body = yaml.safe_dump(overrides_of(params), sort_keys=False, default_flow_style=None)
    _atomic_write_text(out / "best.yaml", "\n".join(head) + "\n" + body)

    try:
        from analysis.plots import plot_pareto

        # indexed by trial number (NaN for unfinished ones), so the legend names the trial
        numbers = np.array([r["number"] for r in rows])
        xm, xM = np.full((2, numbers.max() + 1), np.nan)
        xm[numbers], xM[numbers] = f[:, 0], f[:, 1]
        pm = np.zeros(numbers.max() + 1, bool)
        pm[numbers] = mask
        if objective == "log":  # plot costs: 10**mean log10 is the geometric mean
            xm, xM = 10.0 ** xm, 10.0 ** xM
        tmp = out / f".pareto.tmp{os.getpid()}.png"
        title = (f"{meta['study']}: {len(rows)} trials, objective {objective}"
                 + (" (x: geometric mean cost)" if objective == "log" else ""))
        plot_pareto(xm, xM, pm, int(chosen["number"]), tmp, title=title,
                    log=True if objective == "log" else None)
        os.replace(tmp, out / "pareto.png")
    except Exception as exc:  # a plot must not lose the tables
        log(f"warning: pareto.png not written ({_one_line(exc)})")

    meta["chosen"] = {"trial": chosen["number"], "rule": rule, "params": params,
                      **{k: chosen[k] for k in ("objective_mean", "objective_max", *STAT_KEYS)}}
    meta["pareto_trials"] = int(mask.sum())
    _atomic_write_text(out / "tune.json", json.dumps(meta, indent=2))
    chosen["rule"] = rule
    chosen["pareto_rows"] = pareto_rows
    return chosen


# ---- the command ----------------------------------------------------------------------------------
DESCRIPTION = """\
Tune CADIC's k0, k1 and sub-band thresholds z1 < z2 < ... with Optuna's multi-objective TPE
(paper: "CADIC parameter tuning"; defaults: its 400 trials, 100 start-up trials, 24 candidates,
20 episodes). Two objectives, both minimised, over all plants of episodes 0..E-1 of the scenario's
seed (the same episodes for every trial): the mean and the maximum finite-horizon cost.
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

outputs in --out DIR (default runs/tune-NAME): trials.csv, pareto.csv, pareto.png, best.yaml
(for `netsim run SCENARIO --set-file DIR/best.yaml`), tune.json, scenario.yaml, and the study
journal study.journal unless --storage is given.

example:
  netsim tune scenarios/paper-n15.yaml --trials 400 --episodes 20 --workers 2
  netsim run scenarios/paper-n15.yaml --set-file runs/tune-paper-n15/best.yaml --protocols cadic"""


def add_parser(sub, scenario_args) -> None:
    sp = sub.add_parser("tune", help="tune CADIC's parameters with multi-objective TPE (Optuna)",
                        description=DESCRIPTION, epilog=EPILOG,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    scenario_args(sp, with_run_flags=False)
    sp.add_argument("--trials", type=_positive_int, default=400,
                    help="finished trials the study should hold in total (default 400)")
    sp.add_argument("--startup", type=_nonnegative_int, default=100,
                    help="random start-up trials before TPE (default 100)")
    sp.add_argument("--candidates", type=_positive_int, default=24,
                    help="TPE candidates per suggestion, n_ei_candidates (default 24)")
    sp.add_argument("--episodes", type=_positive_int, default=20,
                    help="episodes 0..E-1 per trial, the same for every trial (default 20)")
    sp.add_argument("--seed", type=_nonnegative_int, default=None,
                    help="TPE sampler seed (default: the scenario's seed; the episodes always use the "
                         "scenario's seed, change it with --set seed=...)")
    sp.add_argument("--storage", metavar="URL",
                    help="Optuna RDB URL (sqlite:///tune.db, postgresql://user@host/db, ...) or a "
                         "*.journal file (default: DIR/study.journal)")
    sp.add_argument("--study", metavar="NAME", help="study name (default tune-NAME[-cadic_m])")
    sp.add_argument("--out", metavar="DIR", help="output directory (default runs/<study name>)")
    sp.add_argument("--workers", type=_positive_int, help="local worker processes (default: all cores)")
    sp.add_argument("--objective", choices=("raw", "log"), default="raw",
                    help="statistics of the cost (raw, the paper's) or of log10(cost); see below")
    sp.add_argument("--protocol", choices=PROTOCOL_CHOICES, default="cadic", help="the policy tuned")
    sp.add_argument("--trial-batch", type=_positive_int, default=16, metavar="B",
                    help="trials asked and evaluated together over one world (default 16; the random "
                         "start-up trials max(B, 64) at a time)")
    sp.add_argument("--engine", choices=("lanes", "variants"), default="lanes",
                    help="lanes: the batch's trials as lanes of one network (fast, default); "
                         "variants: one network per trial (reference)")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.set_defaults(fn=cmd_tune)


def _overrides(args) -> dict:
    return config.command_line_overrides(getattr(args, "set", None), getattr(args, "set_file", None))


def cmd_tune(args) -> int:
    import optuna
    from optuna.trial import TrialState
    from tqdm import tqdm

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sc = config.load(args.scenario, _overrides(args))
    memory.check(sc, args.workers, args.force, lanes=args.episodes, protocols=[args.protocol])  # refuse before any output
    L1 = sc.radio.n_subbands - 1
    protocol, objective, E = args.protocol, args.objective, args.episodes
    study_name = args.study or f"tune-{sc.name}" + ("" if protocol == "cadic" else f"-{protocol}")
    out = Path(args.out or f"runs/{study_name}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot create the directory ({exc.strerror})") from None
    if not os.access(out, os.W_OK):
        raise UserError(f"--out {out}: the directory is not writable")
    storage, storage_desc = open_storage(args.storage, out)
    try:
        study = optuna.create_study(study_name=study_name, storage=storage, load_if_exists=True,
                                    directions=["minimize", "minimize"])
    except Exception as exc:
        raise UserError(f"--storage {storage_desc}: cannot open study {study_name} ({_one_line(exc)})") from None
    if len(study.directions) != 2 or any(d != optuna.study.StudyDirection.MINIMIZE for d in study.directions):
        raise UserError(f"study {study_name} in {storage_desc} is not a two-objective minimisation study")
    setup = setup_fingerprint(sc, E, protocol, objective)
    old = study.user_attrs.get(SETUP_ATTR)
    if old is None:
        if study.get_trials(deepcopy=False):
            raise UserError(f"study {study_name} in {storage_desc} was not made by netsim tune; use another --study")
        study.set_user_attr(SETUP_ATTR, setup)
    elif old != setup:
        keys = ", ".join(_diff_keys(old, setup)[:4])
        raise UserError(f"study {study_name} in {storage_desc} was made with other settings ({keys}); "
                        f"use the same ones, or another --study / --out")
    _atomic_write_text(out / "scenario.yaml", sc.to_yaml())
    stale = fail_stale_trials(study, storage)

    seed = sc.seed if args.seed is None else args.seed
    workers = args.workers or os.cpu_count() or 1
    owner = f"{socket.gethostname()}:{os.getpid()}"
    meta = {"study": study_name, "storage": storage_desc, "scenario": str(args.scenario),
            "scenario_name": sc.name, "seed": sc.seed, "episodes": E, "frames": sc.frames,
            "n_subnets": sc.deployment.n_subnets, "protocol": protocol, "objective": objective,
            "trials_target": args.trials, "sampler": {"name": "TPESampler", "seed": seed,
                                                      "n_startup_trials": args.startup,
                                                      "n_ei_candidates": args.candidates,
                                                      "multivariate": False, "constant_liar": True,
                                                      "reseeded": "per batch from (seed, finished trials)"},
            "trial_batch": args.trial_batch, "workers": workers, "engine": args.engine}

    def n_complete() -> int:
        return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))

    def best_so_far() -> dict:
        vals = [t.values for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
        if not vals:
            return {}
        v = np.array(vals, float)
        return {"mean": f"{v[:, 0].min():.4g}", "max": f"{v[:, 1].min():.4g}"}

    resumed = n_complete()
    evaluator = Evaluator(sc, protocol, E, workers, args.engine)
    bar = tqdm(total=args.trials, initial=min(resumed, args.trials), unit="trial", desc=study_name,
               disable=args.quiet, dynamic_ncols=True, file=sys.stderr)
    bar.set_postfix(best_so_far())
    evaluated, t_eval, pending = 0, 0.0, []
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
                study.tell(trial, objective_values(stats, objective))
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
        meta.update({"trials_evaluated_now": evaluated, "trials_resumed": resumed, "stale_trials_failed": stale,
                     "seconds_last_invocation": round(seconds, 3), "seconds_evaluating": round(t_eval, 3),
                     "trial_episodes_per_second": None if math.isnan(speed) else round(speed, 3),
                     "worker_cpu_seconds": round(evaluator.cpu_seconds, 3),
                     "interrupted": interrupted, "versions": runner.versions()})
        log = (lambda s: print(s, file=sys.stderr)) if interrupted else print
        chosen = write_outputs(out, study, sc, L1, objective, protocol, meta, log)

    total = n_complete()
    print(f"{study_name}: {total} finished trials ({resumed} resumed, {evaluated} run now) -> {out}")
    if chosen is not None:
        from analysis.tables import render

        cols = ["number", "k0", "k1"] + [f"z{i}" for i in range(1, L1 + 1)] + \
               ["objective_mean", "objective_max", "mean_cost", "max_cost", "failed_fraction"]
        print(f"Pareto set ({len(chosen['pareto_rows'])} trials, objective {objective}):")
        print(render(chosen["pareto_rows"], cols), end="")
        p = {"k0": chosen["k0"], "k1": chosen["k1"], "thresholds": [chosen[f"z{i}"] for i in range(1, L1 + 1)]}
        thr = ", ".join(f"{z:.4g}" for z in p["thresholds"])
        print(f"chosen: trial {chosen['number']} ({chosen['rule']}): k0 = {p['k0']:.4g}, k1 = {p['k1']:.4g}, "
              f"thresholds = [{thr}]; mean cost {chosen['mean_cost']:.4g}, max cost {chosen['max_cost']:.4g}"
              f" -> {out / 'best.yaml'}")
    if evaluated:
        print(f"speed: {evaluated} trials x {E} episodes in {t_eval:.1f} s ({seconds:.1f} s with sampling and "
              f"storage) = {evaluated * E / t_eval:.2f} "
              f"trial-episodes/s ({sc.frames} frames, N = {sc.deployment.n_subnets}, {evaluator.workers} "
              f"workers, trial batch {args.trial_batch}, engine {args.engine}); worker CPU "
              f"{evaluator.cpu_seconds:.1f} s = {evaluated * E / max(evaluator.cpu_seconds, 1e-9):.2f} "
              f"trial-episodes per CPU second")
    else:
        print("speed: no trial run in this invocation (the study already holds --trials finished trials)")
    return 0
