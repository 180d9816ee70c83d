"""netsim.studies.runner and netsim.core.files as units: batches, committed parts and resume, the identity check,
merging the parts, the executor choice, and output directories left behind (or not) on errors.
The simulation is replaced by a fake batch function (the real one is tested end to end in
tests/test_cli.py and tests/test_reference.py)."""

from __future__ import annotations

import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from netsim.core import files
from netsim.core.errors import UserError
from netsim.scenario import config
from netsim.studies import runner

N = 3  # subnetworks


BASE_COSTS = ("protocol", "episode", "kind", "count", "bits")


def _scenario(**kw):
    data = {
        "name": "unit",
        "episodes": 7,
        "frames": 20,
        "batch": 3,
        "protocols": ["fp"],
        "deployment": {"n_subnets": N},
    }
    data.update(kw)
    return config.build(data, "test")


def _tables(episodes: list[int], protocol: str = "fp") -> dict[str, bytes]:
    """Plants, costs and usage tables of a batch; cost = 10 * episode + subnet (recognisable)."""
    R = len(episodes)
    ep = np.repeat(np.asarray(episodes, np.int64), N)
    sub = np.tile(np.arange(N, dtype=np.int32), R)
    ints = np.zeros(R * N, np.int64)
    plants = pa.table(
        {
            "protocol": [protocol] * (R * N),
            "episode": ep,
            "subnet": sub,
            "plant_type": np.ones(R * N, np.int8),
            "cost": 10.0 * ep + sub,
            "ul_attempts": ints,
            "ul_failures": ints,
            "dl_attempts": ints,
            "dl_failures": ints,
            "failed": np.zeros(R * N, bool),
            "tx_frames": ints,
            "held_samples": ints,
            "device": np.zeros(R * N, np.int32),
        },
        schema=runner.PLANTS_SCHEMA,
    )
    costs = pa.table(
        {
            "protocol": [protocol] * R,
            "episode": np.asarray(episodes, np.int64),
            "kind": ["UL_DATA"] * R,
            "count": np.ones(R, np.int64),
            "bits": np.ones(R, np.int64),
            **{f.name: np.zeros(R, f.type.to_pandas_dtype()) for f in runner.COSTS_SCHEMA if f.name not in BASE_COSTS},
        },
        schema=runner.COSTS_SCHEMA,
    )
    usage = pa.table(
        {
            "protocol": [protocol] * R,
            "episode": np.asarray(episodes, np.int64),
            "subband": np.zeros(R, np.int32),
            "ul_tx": np.ones(R, np.int64),
        },
        schema=runner.USAGE_SCHEMA,
    )
    return {"plants": runner._to_ipc(plants), "costs": runner._to_ipc(costs), "usage": runner._to_ipc(usage)}


@pytest.fixture
def fake_batches(monkeypatch):
    """Replace the simulation by :func:`_tables`; returns the list of batches asked for."""
    calls: list[list[int]] = []

    def fake(data, episodes, protocols=None, trace=False):
        calls.append(list(episodes))
        return episodes, _tables(episodes)

    monkeypatch.setattr(runner, "run_batch", fake)
    return calls


def _costs(out) -> list[float]:
    t = pq.read_table(out / "plants.parquet")
    return t.column("cost").to_pylist()


# ---- plan_batches ------------------------------------------------------------------------------
def test_plan_batches_groups_consecutive_episodes():
    assert runner.plan_batches(range(7), 3) == [[0, 1, 2], [3, 4, 5], [6]]
    assert runner.plan_batches([5, 0, 1, 3, 4, 9], 4) == [[0, 1], [3, 4, 5], [9]]  # sorted, gaps split
    assert runner.plan_batches([], 4) == []
    assert runner.plan_batches([2, 3], 1) == [[2], [3]]


# ---- committing, resuming, merging -------------------------------------------------------------
def test_run_commits_every_batch_and_merges_them_in_order(tmp_path, fake_batches):
    out = tmp_path / "run"
    info = runner.run(_scenario(), out, workers=1, progress=False)
    assert fake_batches == [[0, 1, 2], [3, 4, 5], [6]]
    assert (info.episodes_run, info.episodes_resumed) == (7, 0)
    assert runner._committed(out) == [(0, 2), (3, 5), (6, 6)]
    assert _costs(out) == [10.0 * e + n for e in range(7) for n in range(N)]
    assert not list(out.rglob(f"*{files.TMP_MARK}*"))  # nothing half-written is left


def test_finalise_sorts_parts_committed_in_any_order(tmp_path):
    sc = _scenario(episodes=4)
    out = tmp_path / "run"
    files.prepare_dir(out)
    runner._prepare_dir(out, sc)
    runner._commit(out, [2, 3], _tables([2, 3]))
    runner._commit(out, [0, 1], _tables([0, 1]))
    runner._finalise(out, sc, seconds=0.0, resumed=0)
    t = pq.read_table(out / "plants.parquet")
    assert t.column("episode").to_pylist() == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    assert t.schema == runner.PLANTS_SCHEMA
    assert pq.read_table(out / "costs.parquet").column("episode").to_pylist() == [0, 1, 2, 3]
    assert not (out / "trace.parquet").exists()  # no part has a trace


def test_resume_runs_only_the_missing_batches(tmp_path, fake_batches):
    out = tmp_path / "run"
    runner.run(_scenario(), out, workers=1, progress=False)
    first = _costs(out)
    # lose the middle part and leave a half-written one, as a killed process would
    part = runner._part_dir(out, [3, 4, 5])
    for f in part.iterdir():
        f.unlink()
    part.rmdir()
    stale = files.temporary_name(runner._part_dir(out, [3, 4, 5]))
    stale.mkdir()
    fake_batches.clear()
    info = runner.run(_scenario(), out, workers=1, progress=False)
    assert fake_batches == [[3, 4, 5]]
    assert (info.episodes_run, info.episodes_resumed) == (3, 4)
    assert _costs(out) == first
    assert not stale.exists()
    # a different batch size is the same run: everything is resumed
    fake_batches.clear()
    info = runner.run(_scenario(batch=2), out, workers=1, progress=False)
    assert fake_batches == [] and info.episodes_resumed == 7


def test_a_different_run_in_the_same_directory_is_refused(tmp_path, fake_batches):
    out = tmp_path / "run"
    runner.run(_scenario(), out, workers=1, progress=False)
    before = (out / "scenario.yaml").read_text()
    with pytest.raises(UserError, match=r"--out .*holds a different run"):
        runner.run(_scenario(seed=123), out, workers=1, progress=False)
    assert (out / "scenario.yaml").read_text() == before  # the first run is untouched
    assert (out / "plants.parquet").exists()


def test_another_episode_count_is_another_run(tmp_path, fake_batches):
    out = tmp_path / "run"
    runner.run(_scenario(episodes=6), out, workers=1, progress=False)
    with pytest.raises(UserError, match="holds a different run"):
        runner.run(_scenario(episodes=3), out, workers=1, progress=False)


# ---- the executor ------------------------------------------------------------------------------
def test_executor_choice():
    serial = runner._executor("local", 1)
    assert sorted(serial(lambda a, b: a + b, [(1, 2), (3, 4)])) == [3, 7]
    with pytest.raises(UserError, match=r"^--executor bogus: use 'local' or dask://HOST:PORT$"):
        runner._executor("bogus", 1)
    dask = runner._executor("dask://127.0.0.1:1", 1)  # errors come when the work is mapped
    assert callable(dask)


def test_dask_without_the_extra_is_one_line(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_distributed(name, *args, **kw):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError(name)
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_distributed)
    with pytest.raises(UserError, match=r"--executor dask://: install the \[dask\] extra"):
        list(runner._executor("dask://127.0.0.1:1", 1)(lambda: None, [()]))


# ---- no half-made run directory ----------------------------------------------------------------
def test_a_run_stopped_by_bad_input_leaves_no_directory_it_made(tmp_path, fake_batches):
    out = tmp_path / "new" / "deeper" / "run"
    with pytest.raises(UserError, match="--executor bogus"):
        runner.run(_scenario(), out, workers=1, executor="bogus", progress=False)
    assert not (tmp_path / "new").exists() and tmp_path.is_dir()
    assert fake_batches == []


def test_an_existing_directory_is_never_removed(tmp_path, fake_batches):
    out = tmp_path / "run"
    runner.run(_scenario(), out, workers=1, progress=False)
    with pytest.raises(UserError):
        runner.run(_scenario(), out, workers=1, executor="bogus", progress=False)
    assert (out / "plants.parquet").exists() and runner._committed(out) == [(0, 2), (3, 5), (6, 6)]


def test_a_failure_after_the_first_batch_keeps_what_was_committed(tmp_path, monkeypatch):
    def failing(data, episodes, protocols=None, trace=False):
        if episodes[0] > 0:
            raise UserError("batch failed")
        return episodes, _tables(episodes)

    monkeypatch.setattr(runner, "run_batch", failing)
    out = tmp_path / "run"
    with pytest.raises(UserError, match="batch failed"):
        runner.run(_scenario(), out, workers=1, progress=False)
    assert runner._committed(out) == [(0, 2)]  # resumable: the committed batch stays


def test_out_that_is_a_file_is_one_line(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(UserError, match=r"^--out .*file: exists and is not a directory$"):
        runner.run(_scenario(), f, workers=1, progress=False)
    with pytest.raises(UserError, match=r"^--out .*cannot create the directory \(Not a directory\)$"):
        files.prepare_dir(f / "sub")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_out_is_one_line(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(UserError, match=r"^--out .*ro/x: cannot create the directory \(Permission denied\)$"):
            files.prepare_dir(ro / "x")
        with pytest.raises(UserError, match="not writable"):
            files.prepare_dir(ro)
    finally:
        ro.chmod(0o700)


# ---- netsim.core.files ------------------------------------------------------------------------------
def test_atomic_write_and_atomic_path(tmp_path):
    p = tmp_path / "a.txt"
    assert files.atomic_write(p, "one") == p and p.read_text() == "one"
    files.atomic_write(p, b"two")
    assert p.read_bytes() == b"two"
    with pytest.raises(RuntimeError):
        with files.atomic_path(p) as tmp:
            tmp.write_text("half")
            raise RuntimeError("writer failed")
    assert p.read_text() == "two"  # the old file is untouched, the temporary one gone
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]
    with files.atomic_path(tmp_path / "d") as tmp:  # a directory made whole
        tmp.mkdir()
        (tmp / "f").write_text("x")
    assert (tmp_path / "d" / "f").read_text() == "x"


def test_output_dir_removes_only_what_it_made_and_only_before_keep(tmp_path):
    with pytest.raises(UserError):
        with files.output_dir(tmp_path / "a" / "b") as made:
            assert made.created == tmp_path / "a" and made.path.is_dir()
            raise UserError("bad input")
    assert not (tmp_path / "a").exists()
    with pytest.raises(UserError):
        with files.output_dir(tmp_path / "k") as made:
            made.keep()
            raise UserError("bad input after results")
    assert (tmp_path / "k").is_dir()
    with pytest.raises(KeyboardInterrupt):
        with files.output_dir(tmp_path / "i"):
            raise KeyboardInterrupt
    assert not (tmp_path / "i").exists()  # interrupted before its first result: nothing is left (issue #27)
    with pytest.raises(KeyboardInterrupt):
        with files.output_dir(tmp_path / "c") as made:
            made.keep()
            raise KeyboardInterrupt
    assert (tmp_path / "c").is_dir()  # resumable once something is kept
    with pytest.raises(UserError):
        with files.output_dir(tmp_path / "c") as made:  # existed before
            assert made.created is None
            raise UserError("bad input")
    assert (tmp_path / "c").is_dir()
