"""Evaluating trials: batches of parameter sets run over one world per episode chunk, either as the
lanes of one network (``engine="lanes"``: lane b*e + j = trial b, episode j) or as one network per
trial (``engine="variants"``), in a persistent pool of worker processes.

A parameter set is a dict section field -> value (``netsim.studies.tune.space``). With ``engine="lanes"`` the
fields the protocol takes per lane (``lane_param_shapes``: CADIC's k0, k1, thresholds) vary within a
network; the others (a period, SISA's sweeps and ratio) cannot, so the trials are grouped by them: a
group of trials that differ only in per-lane fields is one tiled network, and a protocol with no
per-lane field runs one network per distinct trial over the chunk's one world (as ``variants``)."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence

import numpy as np

from netsim.scenario import config, plugins
from netsim.studies.tune.objectives import OBJECTIVES
from netsim.studies.tune.space import overrides, per_lane_fields, protocol_space

MAX_LANES_PER_TASK = 1024  # trials x episodes of one worker task (memory ~ 1 MB per lane at N = 15)


def _lanes_simulation(scenario, episodes: Sequence[int], copies: int, protocol: str, lane_params: dict):
    """A Simulation whose only network is ``protocol`` with one parameter set per lane
    (``lane_params``: k0, k1 (R,), thresholds (R, L-1), R = copies x len(episodes)), over the
    world of ``episodes`` tiled ``copies`` times (netsim.physics.tiled.TiledWorld)."""
    from netsim.engine.simulation import Simulation
    from netsim.physics.tiled import TiledWorld
    from netsim.physics.world import World
    from netsim.protocols import PROTOCOLS

    world = TiledWorld(World(scenario, episodes), copies)
    proto = PROTOCOLS.get(protocol)(scenario, lane_params=lane_params)
    return Simulation(scenario, world.episodes, protocols=[], variants=[(proto.name, proto, scenario)], world=world)


def _with_params(data: dict, params: dict, section: str):
    return config.build(config.apply_overrides(data, overrides(section, params)), "tune trial")


def _stack_lanes(params: list[dict], fields: Sequence[str], e: int) -> dict:
    """Per-lane arrays of ``fields``: trial b's value repeated over its e lanes, (B*e,) or (B*e, L-1)."""
    return {f: np.repeat(np.array([p[f] for p in params], float), e, axis=0) for f in fields}


def _groups(params: list[dict], fixed: Sequence[str]) -> list[list[int]]:
    """Trial indices grouped by their values of the ``fixed`` fields (first-seen order)."""
    import json

    out: dict[str, list[int]] = {}
    for i, p in enumerate(params):
        out.setdefault(json.dumps([p[f] for f in fixed]), []).append(i)
    return list(out.values())


def evaluate_chunk(
    scenario_data: dict,
    protocol: str,
    episodes: list[int],
    params: list[dict],
    engine: str = "lanes",
    plugin_files: Sequence[str] = (),
) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Run trials ``params`` on ``episodes`` in this process. Returns (episodes, cost (B, e, D),
    failed (B, e, D)), D = N M plants (device d = n M + m). ``plugin_files``: loaded first, with the
    installed entry points (netsim.scenario.plugins)."""
    from netsim.engine.simulation import Simulation
    from netsim.protocols import PROTOCOLS

    plugins.load(plugin_files)
    sc = config.build(scenario_data)
    section = PROTOCOLS.get(protocol).section
    B, e, D = len(params), len(episodes), sc.deployment.n_subnets * sc.deployment.devices_per_subnet  # plants
    if engine not in ("lanes", "variants"):
        raise ValueError(f"unknown engine {engine!r}")
    lane = per_lane_fields(protocol, protocol_space(protocol, sc)) if engine == "lanes" else ()
    fixed = [f for f in params[0] if f not in lane] if params else []
    if engine == "lanes" and not fixed:  # every tuned field per lane: one tiled network (CADIC)
        res = _lanes_simulation(sc, episodes, B, protocol, _stack_lanes(params, lane, e)).run()[0]
        return episodes, res.cost.reshape(B, e, D), res.failed.reshape(B, e, D)
    cost, failed = np.empty((B, e, D)), np.zeros((B, e, D), bool)
    if not lane:  # nothing per lane: one network per distinct trial, over the chunk's one world
        groups = _groups(params, fixed)
        variants = [(f"trial{g[0]}", protocol, _with_params(scenario_data, params[g[0]], section)) for g in groups]
        for g, r in zip(groups, Simulation(sc, episodes, variants=variants).run()):
            cost[g], failed[g] = r.cost, r.failed
        return episodes, cost, failed
    for g in _groups(params, fixed):  # a tiled network per setting of the fixed fields
        gsc = _with_params(scenario_data, {f: params[g[0]][f] for f in fixed}, section)
        sub = [params[i] for i in g]
        res = _lanes_simulation(gsc, episodes, len(g), protocol, _stack_lanes(sub, lane, e)).run()[0]
        cost[g], failed[g] = res.cost.reshape(len(g), e, D), res.failed.reshape(len(g), e, D)
    return episodes, cost, failed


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
    """Statistics of one trial's (E, N) finite-horizon costs (NaN, a diverged plant, as +inf): the mean,
    max and 99th percentile (over all plants) of the cost and of log10(cost), and the failure fraction."""
    c = np.where(np.isnan(cost), np.inf, np.asarray(cost, float))
    with np.errstate(divide="ignore"):
        lg = np.log10(np.maximum(c, np.finfo(float).tiny))
    return {
        "mean_cost": float(c.mean()),
        "max_cost": float(c.max()),
        "mean_log10_cost": float(lg.mean()),
        "max_log10_cost": float(lg.max()),
        "failed_fraction": float(np.mean(failed)),
        "p99_cost": float(np.percentile(np.nan_to_num(c, posinf=np.finfo(float).max), 99.0)),
    }


def objective_values(stats: dict, objectives: Sequence[str]) -> tuple[float, ...]:
    """The values of ``objectives`` (names in :data:`OBJECTIVES`) of a trial's statistics."""
    return tuple(float(stats[OBJECTIVES[name]]) for name in objectives)


class Evaluator:
    """Evaluates batches of trials on episodes 0..E-1, over a persistent process pool."""

    def __init__(self, sc, protocol: str, episodes: int, workers: int, engine: str):
        self.data = sc.model_dump(mode="json")
        self.protocol, self.episodes, self.engine = protocol, int(episodes), engine
        self.workers = max(1, min(int(workers), self.episodes))
        self.D = sc.deployment.n_subnets * sc.deployment.devices_per_subnet  # plants per episode
        self.cpu_seconds = 0.0  # summed over the worker tasks
        self.plugin_files = plugins.loaded_files()  # loaded by each worker task before the protocol is looked up
        self._pool = None

    def _get_pool(self):
        if self._pool is None and self.workers > 1:
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, initializer=_worker_init, initargs=(os.getpid(),)
            )
        return self._pool

    def __call__(self, params: list[dict]) -> tuple[np.ndarray, np.ndarray]:
        """Costs and failure flags (B, E, N M) of the trials ``params``."""
        B, E = len(params), self.episodes
        cost = np.full((B, E, self.D), np.nan)
        failed = np.zeros((B, E, self.D), bool)
        chunks = episode_chunks(E, B, self.workers)
        args = [(self.data, self.protocol, chunk, params, self.engine, self.plugin_files) for chunk in chunks]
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


def _worker_init(parent: int) -> None:
    """Worker initializer: Ctrl-C is the parent's to handle, and the worker ends with the parent (a
    SIGKILLed ``netsim tune`` leaves no worker behind: netsim.studies.runner.exit_with)."""
    import signal

    from netsim.studies.runner import exit_with

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with(parent)
