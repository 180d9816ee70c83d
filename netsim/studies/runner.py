"""Runs a scenario: episodes split into batches of R lanes, spread over local worker processes or a
Dask cluster, each finished batch committed to the run directory as it completes (atomic rename), so
an interrupted run resumes where it stopped and gives the same results as an uninterrupted one."""

from __future__ import annotations

import contextlib
import gc
import json
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from netsim.core import files, results
from netsim.core.errors import UserError
from netsim.engine.message import RADIO, Kind
from netsim.scenario import config, plugins
from netsim.studies.identity import identity

# the run directory's files and schemas are defined in netsim/core/results.py (named here for the tests' use)
PLANTS_SCHEMA, COSTS_SCHEMA, USAGE_SCHEMA = results.PLANTS_SCHEMA, results.COSTS_SCHEMA, results.USAGE_SCHEMA
PARTS, TABLES, SORT_KEYS = results.PARTS, results.TABLES, results.SORT_KEYS


def plan_batches(episodes: Sequence[int], batch: int) -> list[list[int]]:
    """Sorted episode indices in batches of at most ``batch`` consecutive episodes."""
    out: list[list[int]] = []
    for e in sorted(episodes):
        if out and len(out[-1]) < batch and out[-1][-1] == e - 1:
            out[-1].append(e)
        else:
            out.append([e])
    return out


def results_to_tables(results) -> dict[str, pa.Table]:
    """NetworkResults of one batch -> Arrow tables, by the names of TABLES."""
    plants, costs, rows, usage, plant_rows = [], [], [], [], []
    for res in results:
        R, N = res.cost.shape  # N: the devices, N M (d = n M + m)
        M = res.devices
        ep = np.repeat(np.asarray(res.episodes, np.int64), N)
        device = np.arange(N, dtype=np.int32)
        cols = {
            "protocol": [res.protocol] * (R * N),
            "episode": ep,
            "subnet": np.tile(device // M, R),
            "plant_type": res.plant_type.astype(np.int8).ravel(),
            "cost": res.cost.ravel(),
            "ul_attempts": res.count[Kind.UL_DATA].ravel(),
            "ul_failures": res.fail[Kind.UL_DATA].ravel(),
            "dl_attempts": res.count[Kind.DL_CONTROL].ravel(),
            "dl_failures": res.fail[Kind.DL_CONTROL].ravel(),
            "failed": res.failed.ravel(),
            "tx_frames": res.tx_frames.ravel(),
            "held_samples": (np.zeros((R, N), np.int64) if res.held is None else res.held).ravel(),
            "device": np.tile(device % M, R),
        }
        plants.append(pa.table(cols, schema=PLANTS_SCHEMA))
        kinds = list(Kind)
        costs.append(
            pa.table(
                {
                    "protocol": [res.protocol] * (R * len(kinds)),
                    "episode": np.repeat(np.asarray(res.episodes, np.int64), len(kinds)),
                    "kind": [k.value for k in kinds] * R,
                    "count": np.stack([res.count[k].sum(axis=1) for k in kinds], axis=1).ravel(),
                    "bits": np.stack([res.bits[k].sum(axis=1) for k in kinds], axis=1).ravel(),
                    **_delivery_columns(res, kinds),
                    **_value_columns(res, kinds),
                },
                schema=COSTS_SCHEMA,
            )
        )
        L = res.subband_tx.shape[1]
        usage.append(
            pa.table(
                {
                    "protocol": [res.protocol] * (R * L),
                    "episode": np.repeat(np.asarray(res.episodes, np.int64), L),
                    "subband": np.tile(np.arange(L, dtype=np.int32), R),
                    "ul_tx": res.subband_tx.ravel(),
                },
                schema=USAGE_SCHEMA,
            )
        )
        rows.append(res.rows)
        plant_rows.append(res.plant_rows)
    tables = (plants, costs, usage, rows, plant_rows)
    return {name: pa.concat_tables(t) for name, t in zip(TABLES, tables)}


def _delivery_columns(res, kinds: list[Kind]) -> dict[str, np.ndarray]:
    """costs' delivery columns, (R * kinds,) lane-major (docs/MODEL.md §8). Transported kinds
    (CHANNEL_REPORT, ALLOCATION, PARAMS): lane-deliveries, lanes lost, delay from posting to the
    delivering frame start (mean and maximum, NaN where nothing was delivered) and airtime (0 off the
    air). Radio kinds (UL_DATA, DL_CONTROL, ACK): delivered = count - failures, lost = failures, delay NaN,
    airtime 0. Other kinds: whatever the trace was told (0, NaN delays) unless a transport counts them."""
    cols: dict[str, list[np.ndarray]] = {c: [] for c in results.DELIVERY_COLUMNS}
    for k in kinds:
        t = res.transport[k]
        dlv, lost = t["delivered"].astype(np.int64), t["lost"].astype(np.int64)
        if k in RADIO:
            fail = res.fail[k].sum(axis=1)
            dlv, lost = res.count[k].sum(axis=1) - fail, fail
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(t["delivered"] > 0, t["delay_sum_us"] / np.maximum(t["delivered"], 1), np.nan)
        cols["delivered"].append(dlv)
        cols["lost"].append(lost)
        cols["delay_us_mean"].append(mean)
        cols["delay_us_max"].append(np.where(t["delay_max_us"] >= 0, t["delay_max_us"], np.nan).astype(float))
        cols["airtime_us"].append(np.asarray(t["airtime_us"], float))
    return {c: np.stack(v, axis=1).ravel() for c, v in cols.items()}


def _value_columns(res, kinds: list[Kind]) -> dict[str, np.ndarray]:
    """costs.parquet's ``values`` (the paper's count of signalling messages: one per message, the L N
    gains of a packed CHANNEL_REPORT) and, on the ALLOCATION rows, the age in frames of the gains the
    parent allocated from (mean over its allocations of each one's mean age, and the maximum; NaN on
    the other rows and where the parent never allocated), (R * kinds,) lane-major."""
    R = len(res.episodes)
    values = np.stack([res.count[k].sum(axis=1) + res.transport[k]["extra_values"] for k in kinds], axis=1)
    age_mean, age_max = res.gain_age if res.gain_age is not None else (np.full(R, np.nan), np.full(R, np.nan))
    is_alloc = np.array([k is Kind.ALLOCATION for k in kinds])
    mean = np.where(is_alloc[None, :], np.asarray(age_mean, float)[:, None], np.nan)
    mx = np.where(is_alloc[None, :], np.asarray(age_max, float)[:, None], np.nan)
    return {"values": values.ravel(), "gain_age_frames_mean": mean.ravel(), "gain_age_frames_max": mx.ravel()}


def run_batch(
    scenario_data: dict,
    episodes: list[int],
    protocols: Sequence[str] | None = None,
    trace: bool = False,
    export_gains: str | None = None,
    plugin_files: Sequence[str] = (),
) -> tuple[list[int], dict[str, bytes]]:
    """Simulate one batch in this process. Returns the episodes and the tables as Arrow IPC bytes
    (cheap to send between processes and machines). ``export_gains``: a directory prepared by
    :func:`netsim.physics.gains_export.prepare` that gets the batch's gains (one file per episode).
    ``plugin_files``: the plugin files the command loaded (netsim.scenario.plugins), loaded here first with the
    installed entry points (a no-op where they are loaded already)."""
    from netsim.engine.simulation import Simulation

    gc.collect()  # the last batch's simulation (reference cycles, its arrays) goes before this one allocates
    plugins.load(plugin_files)
    sc = config.build(scenario_data)
    if export_gains is None:
        sim = Simulation(sc, episodes, protocols, trace=trace)
        return episodes, {name: _to_ipc(t) for name, t in results_to_tables(sim.run()).items()}
    from netsim.physics.gains_export import GainWriter

    writer = GainWriter(export_gains, sc, episodes)
    try:
        sim = Simulation(sc, episodes, protocols, trace=trace, observers=[writer])
        results = sim.run()
    except BaseException:
        writer.abort()
        raise
    writer.close()
    return episodes, {name: _to_ipc(t) for name, t in results_to_tables(results).items()}


def _to_ipc(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as w:
        w.write_table(table)
    return sink.getvalue().to_pybytes()


def _from_ipc(data: bytes) -> pa.Table:
    return pa.ipc.open_stream(data).read_all()


@dataclass
class RunInfo:
    out: Path
    scenario: object
    seconds: float
    episodes_run: int
    episodes_resumed: int


def _part_dir(out: Path, episodes: list[int]) -> Path:
    return out / PARTS / f"episodes-{episodes[0]:07d}-{episodes[-1]:07d}"


def _commit(out: Path, episodes: list[int], tables: dict[str, bytes]) -> None:
    """Write one batch's tables as a new part directory (atomically: a reader sees all or none), with
    the size and SHA-256 of each file (files.record_sums) for the resume to check."""
    with files.atomic_path(_part_dir(out, episodes)) as tmp:
        tmp.mkdir(parents=True)
        for name, data in tables.items():
            table = _from_ipc(data)
            if name in results.TRACE_TABLES and table.num_rows == 0:
                continue
            pq.write_table(table, tmp / results.table_file(name))
        files.record_sums(tmp)


def _damaged(part: Path) -> str | None:
    """Why committed part directory ``part`` cannot be used (None: it is whole). Against its recorded
    sums; a part committed before they were recorded: its tables and their Parquet footers."""
    why = files.check_sums(part)
    if why is not None or (part / files.SUMS_FILE).exists():
        return why
    for name in results.TABLES:
        p = part / results.table_file(name)
        if not p.exists():
            if name not in results.TRACE_TABLES:
                return f"{p.name} is missing"
            continue
        try:
            pq.read_metadata(p)
        except (OSError, pa.ArrowException) as exc:
            return f"{p.name} is not readable Parquet ({' '.join(str(exc).split())})"
    return None


def _drop_damaged(out: Path, say: Callable[[str], object]) -> None:
    """Remove each committed part of ``out`` that is damaged, saying so in one line: its batch runs again."""
    for a, b in _committed(out):
        part = _part_dir(out, [a, b])
        why = _damaged(part)
        if why is not None:
            say(f"netsim: {part}: damaged ({why}); its episodes {a}-{b} are run again\n")
            shutil.rmtree(part)


def _prepare_dir(out: Path, sc) -> None:
    """Check that ``out`` (already created) is empty or holds part of the same run; record the run's
    scenario; remove the parts and tables a killed process left half-written (under temporary names)."""
    files.prepare_dir(out / PARTS)
    existing = out / results.SCENARIO_YAML
    if existing.exists():
        old = config.build(files.load_yaml(existing.read_text()) or {}, str(existing))
        if identity(old) != identity(sc):  # the same run however the work is split
            raise UserError(f"--out {out}: holds a different run (its scenario.yaml differs); choose another --out")
    files.atomic_write(existing, sc.to_yaml())
    for stale in [*(out / PARTS).glob(f"*{files.TMP_MARK}*"), *out.glob(f"*{files.TMP_MARK}*")]:
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            stale.unlink(missing_ok=True)


def _committed(out: Path) -> list[tuple[int, int]]:
    """Episode ranges (first, last) of the batches already committed to ``out``."""
    done = []
    for p in (out / PARTS).glob("episodes-*"):
        if files.TMP_MARK in p.name:
            continue
        _, a, b = p.name.split("-")
        done.append((int(a), int(b)))
    return sorted(done)


def _executor(kind: str, workers: int) -> Callable:
    """A function mapping (fn, list of arg tuples) -> iterator of results as they complete."""
    if kind.startswith("dask://") or kind.startswith("tcp://"):
        address = "tcp://" + kind.split("://", 1)[1]

        def dask_map(fn, arglist) -> Iterator:
            try:
                from distributed import Client
                from distributed import as_completed as dask_completed
            except ImportError:
                raise UserError("--executor dask://: install the [dask] extra (pip install 'netsim[dask]')") from None
            try:
                client = Client(address, timeout="10s")
            except OSError as exc:
                raise UserError(f"--executor {kind}: cannot reach the Dask scheduler ({exc})") from None
            try:
                futures = {client.submit(fn, *args, pure=False) for args in arglist}
                for fut in dask_completed(futures):
                    futures.discard(fut)  # released once committed: a worker holds no finished batch
                    yield fut.result()
            finally:
                client.close()

        return dask_map
    if kind != "local":
        raise UserError(f"--executor {kind}: use 'local' or dask://HOST:PORT")
    if workers <= 1:
        return lambda fn, arglist: (fn(*args) for args in arglist)

    def pool_map(fn, arglist) -> Iterator:
        with ProcessPoolExecutor(max_workers=workers, initializer=exit_with, initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(fn, *args) for args in arglist}
            try:
                for fut in as_completed(futures):
                    futures.discard(fut)  # its result is freed once committed (no finished batch kept)
                    yield fut.result()
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise

    return pool_map


def exit_with(parent: int, period_s: float = 1.0) -> None:
    """Pool worker initializer: a daemon thread ends this worker within ``period_s`` of the death of
    ``parent`` (the runner), which would otherwise leave it waiting for work forever (a SIGKILLed
    ``netsim run``). Watches its own parent too (the runner, or a fork server that dies with it)."""
    import threading

    first = os.getppid()

    def watch() -> None:
        with contextlib.suppress(ProcessLookupError):
            while os.getppid() == first:
                os.kill(parent, 0)  # raises once the runner is gone
                time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, name="netsim-exit-with-parent", daemon=True).start()


def run(
    sc,
    out: str | Path,
    workers: int | None = None,
    executor: str = "local",
    trace: bool = False,
    progress: bool = True,
    export_gains: str | Path | None = None,
) -> RunInfo:
    """Run (or resume) every protocol of ``sc`` over its episodes, writing the run directory; with
    ``export_gains`` also the gains of the episodes it simulates (netsim/physics/gains_export.py)."""
    from tqdm import tqdm

    out = Path(out)
    with files.output_dir(out, verb="run") as made:  # a run stopped before its first batch leaves nothing made
        _prepare_dir(out, sc)
        _drop_damaged(out, sys.stderr.write)
        t0 = time.perf_counter()
        done = {e for a, b in _committed(out) for e in range(a, b + 1)}
        made.kept = _kept(out, sc)
        remaining = [e for e in range(sc.episodes) if e not in done]
        todo = plan_batches(remaining, sc.batch)
        resumed = sc.episodes - len(remaining)
        workers = workers or os.cpu_count() or 1
        data = sc.model_dump(mode="json")
        plugin = (plugins.loaded_files(),) if plugins.loaded_files() else ()  # workers load them first
        mapper = _executor(executor, min(workers, max(len(todo), 1)))
        args: list[tuple] = [(data, b, None, trace) for b in todo]
        if export_gains is not None:
            from netsim.physics import gains_export

            gains_export.prepare(export_gains, sc)
            args = [(*a, str(export_gains)) for a in args]
        if plugin:  # after export_gains (None when there is none): the sixth argument
            args = [(*a, None, *plugin) if len(a) == 4 else (*a, *plugin) for a in args]
        bar = tqdm(
            total=sc.episodes,
            initial=resumed,
            unit="ep",
            desc=sc.name,
            disable=not progress,
            dynamic_ncols=True,
            smoothing=0.1,
        )
        try:
            for episodes, tables in mapper(run_batch, args):
                _commit(out, episodes, tables)
                made.keep()
                made.kept = _kept(out, sc)
                bar.update(len(episodes))
        finally:
            bar.close()
        seconds = time.perf_counter() - t0
        gc.collect()  # the last batch's simulation, if it ran in this process
        _finalise(out, sc, seconds, resumed)
    return RunInfo(out, sc, seconds, sc.episodes - resumed, resumed)


def _kept(out: Path, sc) -> str:
    """What the committed batches of ``out`` hold, as a disk fault's line says it."""
    done = _committed(out)
    n = len(done)
    return f"{n} batch{'' if n == 1 else 'es'} ({sum(b - a + 1 for a, b in done)} of {sc.episodes} episodes)"


def _finalise(out: Path, sc, seconds: float, resumed: int) -> None:
    """Merge the committed batches into the run's tables (results.TABLES), then write run.json."""
    ranges = [r for r in _committed(out) if r[0] < sc.episodes]
    for name in TABLES:
        parts = [_part_dir(out, list(r)) / results.table_file(name) for r in ranges]
        parts = [p for p in parts if p.exists()]
        if not parts:
            continue
        with files.atomic_path(out / results.table_file(name)) as tmp:
            if SORT_KEYS[name][:2] == ["protocol", "episode"]:
                _merge_by_protocol(parts, SORT_KEYS[name], tmp)
            else:  # the trace tables, sorted by lane (which every batch has)
                table = pa.concat_tables([pq.read_table(p) for p in parts])
                pq.write_table(table.sort_by([(k, "ascending") for k in SORT_KEYS[name]]), tmp)
    used = plugins.loaded_files() or plugins.loaded_entry_points()  # where the protocols from outside came from
    extra = {"files": plugins.loaded_files(), "entry_points": plugins.loaded_entry_points()} if used else None
    info = results.info_record(sc, seconds, resumed, versions(), extra)
    files.atomic_write(out / results.RUN_JSON, json.dumps(info, indent=2))


def _merge_by_protocol(parts: list[Path], keys: list[str], dest: Path) -> None:
    """Write the rows of ``parts`` (consecutive episode ranges, in order) to ``dest`` sorted by ``keys``
    (protocol, episode, ...) with one part's rows of one protocol in memory at a time: protocol by
    protocol, each part's rows of it, sorted, in part order (bounded however many episodes)."""
    names: set[str] = set()
    for p in parts:
        names.update(pq.read_table(p, columns=["protocol"]).column(0).unique().to_pylist())
    order = [(k, "ascending") for k in keys]
    with pq.ParquetWriter(dest, pq.read_schema(parts[0])) as writer:
        for protocol in sorted(names):  # code-point order: Arrow's order of UTF-8 strings
            for p in parts:
                writer.write_table(pq.read_table(p, filters=[("protocol", "==", protocol)]).sort_by(order))


VERSIONED = ("netsim", "numpy", "scipy", "simpy", "control", "pyarrow", "optuna", "matplotlib", "pydantic", "pyyaml")


def versions() -> dict:
    """Python and package versions, recorded with every result (run.json, tune.json, report.md)."""
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in VERSIONED:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out
