"""Faults of a distributed run: a Dask worker SIGKILLed mid-run (its batches rerun on the other worker),
the client process itself SIGKILLed (the same command resumes, running only the missing batches), a
kill in the middle of writing a part or a final table (nothing half-written is trusted). Every run
must end with plants and costs equal to a clean local run, each batch committed exactly once."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from netsim.cli import main
from netsim.core import files
from netsim.studies import runner

SCENARIO = """\
name: faults
episodes: 8
frames: 20
batch: 1
protocols: [ideal, fp, random, seq_greedy, sisa, sisa_pc, cadic, cadic_m]
deployment: {n_subnets: 4}
"""
EPISODES, BATCHES = 8, [[e] for e in range(8)]
DEADLINE_S = 180  # a stuck run fails the test instead of hanging the suite


def _tables(out: Path) -> dict:
    """plants and costs as sorted rows (NaN delays made comparable)."""
    rows = {}
    for name in ("plants", "costs"):
        t = pq.read_table(out / f"{name}.parquet").to_pylist()
        rows[name] = sorted(tuple("nan" if v != v else v for v in r.values()) for r in t)
    return rows


def _parts(out: Path) -> tuple[list[Path], list[Path]]:
    """(committed part directories, temporary ones) of run directory ``out``."""
    found = sorted((out / runner.PARTS).glob("episodes-*")) if (out / runner.PARTS).exists() else []
    return [p for p in found if files.TMP_MARK not in p.name], [p for p in found if files.TMP_MARK in p.name]


def _check_committed(out: Path) -> list[int]:
    """Every committed part is whole: its plants, costs and usage tables read back and hold exactly the
    episodes its name says, for every protocol. Returns the episodes committed."""
    episodes: list[int] = []
    for part in _parts(out)[0]:
        _, a, b = part.name.split("-")
        want = set(range(int(a), int(b) + 1))
        for name in ("plants", "costs", "usage"):
            t = pq.read_table(part / f"{name}.parquet")
            assert set(t.column("episode").to_pylist()) == want, part
            assert len(set(t.column("protocol").to_pylist())) == 8, part
        episodes += sorted(want)
    return episodes


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("faults") / "faults.yaml"
    p.write_text(SCENARIO)
    return p


@pytest.fixture(scope="module")
def reference(scenario, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("faults-ref") / "run"
    assert (
        main(["run", str(scenario), "--out", str(out), "--batch", "64", "--workers", "1", "--quiet", "--no-figures"])
        == 0
    )
    return _tables(out)


@pytest.fixture
def commits(monkeypatch) -> list[list[int]]:
    """The batches this process commits, in order (runner._commit counted)."""
    seen: list[list[int]] = []
    commit = runner._commit

    def counted(out, episodes, tables):
        commit(out, episodes, tables)
        seen.append(list(episodes))

    monkeypatch.setattr(runner, "_commit", counted)
    return seen


@pytest.fixture
def cluster():
    """Two Dask worker processes of one thread each, of the test that kills one of them (the others
    use the session's ``dask_cluster``)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


def _wait_for(condition, what: str, timeout_s: float = DEADLINE_S) -> None:
    deadline = time.time() + timeout_s
    while not condition():
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def _start(scenario: Path, out: Path, flags: list[str]) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "netsim.cli", "run", str(scenario), "--out", str(out), "--quiet", "--no-figures"]
    cmd += flags
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(c) for c in (task / "children").read_text().split()]
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")  # a zombie has ended (only its parent has not reaped it yet)


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_a_killed_client_resumes_with_only_the_missing_batches(
    scenario, reference, commits, request, tmp_path, executor
):
    """SIGKILL ``netsim run`` itself (two local worker processes, or a Dask client) after two batches
    were committed: what it leaves is whole or temporary, its local workers end with it, and the same
    command resumes, running only the missing batches, to the clean run's numbers."""
    out = tmp_path / "run"
    flags = ["--workers", "2"]
    if executor == "dask":
        address = request.getfixturevalue("dask_cluster").scheduler_address
        flags = ["--executor", address.replace("tcp://", "dask://")]
    proc = _start(scenario, out, flags)
    workers: list[int] = []
    try:
        _wait_for(lambda: len(_parts(out)[0]) >= 2 or proc.poll() is not None, "two committed batches")
        workers = _children(proc.pid) if executor == "local" else []
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert not (out / "plants.parquet").exists(), "the run finished before it could be killed"
        assert len(workers) >= 2 or executor == "dask", workers
        _wait_for(lambda: not any(_alive(w) for w in workers), "the killed runner's workers to end", 20)
    finally:
        proc.kill()
        proc.wait()
        for w in filter(_alive, workers):  # a failed test leaves no worker behind
            with contextlib.suppress(ProcessLookupError):
                os.kill(w, signal.SIGKILL)

    done = _check_committed(out)
    assert 2 <= len(done) < EPISODES
    assert main(["run", str(scenario), "--out", str(out), "--quiet", "--no-figures", *flags]) == 0
    assert sorted(commits) == [b for b in BATCHES if b[0] not in done], "the resume reran a committed batch"
    assert json.loads((out / "run.json").read_text())["episodes_resumed"] == len(done)
    assert _parts(out)[1] == [] and _check_committed(out) == list(range(EPISODES))
    assert _tables(out) == reference


KILL_WHILE_WRITING = """\
import os, signal, sys
import pyarrow.parquet as pq
from netsim.physics import gains_export
from netsim.cli import main

target, nth = sys.argv[1], int(sys.argv[2])  # die at the nth frame of gains, or in the nth costs table
write, observe, seen = pq.write_table, gains_export.GainWriter.__call__, {"costs": 0, "frame": 0}

def write_then_die(table, where, *args, **kwargs):
    if target == "costs" and os.path.basename(str(where)).startswith("costs"):
        seen["costs"] += 1
        if seen["costs"] == nth:
            with open(where, "wb") as f:
                f.write(b"PAR1" + b"half a file")
            os.kill(os.getpid(), signal.SIGKILL)
    return write(table, where, *args, **kwargs)

def observe_then_die(writer, sim):
    observe(writer, sim)
    seen["frame"] += 1
    if target == "frame" and seen["frame"] == nth:
        os.kill(os.getpid(), signal.SIGKILL)

class DieWriting(pq.ParquetWriter):  # the merged tables: die after the first row group
    def __init__(self, where, *args, **kwargs):
        super().__init__(where, *args, **kwargs)
        self.die = False
        if os.path.basename(str(where)).startswith("costs"):
            seen["costs"] += 1
            self.die = target == "costs" and seen["costs"] == nth

    def write_table(self, *args, **kwargs):
        super().write_table(*args, **kwargs)
        if self.die:
            os.kill(os.getpid(), signal.SIGKILL)

pq.write_table, pq.ParquetWriter, gains_export.GainWriter.__call__ = write_then_die, DieWriting, observe_then_die
sys.exit(main(sys.argv[3:]))
"""


def test_kills_while_writing_leave_nothing_a_resume_trusts(scenario, reference, commits, tmp_path):
    """With --export-gains, SIGKILL in the middle of the third batch (its gains half-written), then,
    resuming, while writing the fourth batch's costs table, then, resuming again, while writing the
    merged costs.parquet: each half-written file has a temporary name (never trusted), the next resume
    removes it, and the last one ends with the clean run's numbers and every episode's gains."""
    out, gains = tmp_path / "run", tmp_path / "gains"
    script = tmp_path / "kill_while_writing.py"
    script.write_text(KILL_WHILE_WRITING)
    run = ["run", str(scenario), "--out", str(out), "--workers", "1", "--no-figures", "--export-gains", str(gains)]

    def killed(target: str, nth: int) -> list[Path]:
        """Run until the kill; the temporary files left in --out and in the gains directory."""
        cmd = [sys.executable, str(script), target, str(nth), *run]
        assert subprocess.run(cmd, capture_output=True, timeout=DEADLINE_S).returncode == -signal.SIGKILL
        return sorted(out.rglob(f"*{files.TMP_MARK}*")) + sorted(gains.glob(f"*{files.TMP_MARK}*"))

    frames = 20
    left = killed("frame", 2 * frames + 5)  # batch 3 (episode 2), frame 5
    assert [p.name.split(files.TMP_MARK)[0] for p in left] == ["episode-0000002.npy"]
    assert _check_committed(out) == [0, 1] and len(list(gains.glob("episode-*.npy"))) == 2

    left = killed("costs", 2)  # resumed: batch 3 again, then batch 4 dies committing
    assert [p.name for p in left] == [_parts(out)[1][0].name], "the gains of the killed batch are not removed"
    assert (left[0] / "plants.parquet").exists() and (left[0] / "costs.parquet").exists()
    assert _check_committed(out) == [0, 1, 2] and not (out / "plants.parquet").exists()

    left = killed("costs", EPISODES - 3 + 1)  # resumed: five batches, then the merged table
    assert [p.name.split(files.TMP_MARK)[0] for p in left] == ["costs.parquet"]
    assert _check_committed(out) == list(range(EPISODES)) and not (out / "run.json").exists()

    assert main([*run, "--quiet"]) == 0
    assert commits == [], "the resume reran a committed batch"
    assert json.loads((out / "run.json").read_text())["episodes_resumed"] == EPISODES
    assert not list(out.rglob(f"*{files.TMP_MARK}*")) and not list(gains.glob(f"*{files.TMP_MARK}*"))
    assert sorted(p.name for p in gains.glob("episode-*.npy")) == [f"episode-{e:07d}.npy" for e in range(EPISODES)]
    assert _tables(out) == reference


def test_a_worker_killed_mid_run_is_replaced_by_the_other(scenario, reference, cluster, tmp_path):
    """SIGKILL one of two worker processes after a batch was committed while it has batches to run:
    the scheduler runs them on the survivor, and ``netsim run`` (its own process, as on a real
    cluster) ends with the local numbers, each batch committed once (a second commit of a batch
    fails the run: its part exists)."""
    from distributed import Client

    out = tmp_path / "run"
    with Client(cluster) as client:
        pids = client.run(os.getpid)  # worker address -> pid
        proc = _start(scenario, out, ["--executor", cluster.scheduler_address.replace("tcp://", "dask://")])
        try:
            deadline = time.time() + DEADLINE_S
            while True:
                assert time.time() < deadline and proc.poll() is None, "the run ended before a worker was killed"
                processing = client.processing()  # worker address -> the keys of the tasks it has
                busy = [w for w, keys in processing.items() if keys]
                committed = len(_parts(out)[0])
                if committed and busy:
                    break
                time.sleep(0.02)
            victim = busy[0]
            nanny = next(n for n in cluster.workers.values() if n.worker_address == victim)
            nanny.close_gracefully()  # no restart: the run must finish on the other worker
            os.kill(pids[victim], signal.SIGKILL)
            assert proc.wait(DEADLINE_S) == 0
        finally:
            proc.kill()
            proc.wait()
        _wait_for(lambda: list(client.scheduler_info()["workers"]) != list(pids), "the scheduler to drop the victim")
        survivors = list(client.scheduler_info()["workers"])

    assert 1 <= committed < EPISODES and len(processing[victim]) >= 1
    assert survivors == [w for w in pids if w != victim]
    assert _parts(out)[1] == [] and _check_committed(out) == list(range(EPISODES))
    assert _tables(out) == reference  # no batch lost or doubled
