"""Output directories are owned (issue #27 items 1 and 8): one command at a time holds a directory's
lock, a lock left by a killed process is taken over, another verb's directory is refused, scenario
names are safe file names, nothing is left by a command stopped before its first result, a full disk
is one line saying what is kept and how to resume, and a damaged committed part is run again."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from netsim.cli import main
from netsim.core import files, ownership
from netsim.core.errors import UserError
from netsim.studies import runner

SMALL = """\
name: small
episodes: 6
frames: 40
batch: 2
protocols: [ideal, fp, random]
deployment: {n_subnets: 4}
"""
TABLES = ("plants", "costs", "usage")


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(SMALL)
    return p


def _run(scenario: Path, out: Path, *extra: str) -> int:
    return main(["run", str(scenario), "--out", str(out), "--workers", "1", "--quiet", "--no-figures", *extra])


def _tables(out: Path) -> dict[str, list]:
    return {name: sorted(map(repr, pq.read_table(out / f"{name}.parquet").to_pylist())) for name in TABLES}


def _files(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob("*"))


def _error_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def lone(tmp_path_factory) -> Path:
    """A lone, uninterrupted run of SMALL (what every other run must equal)."""
    d = tmp_path_factory.mktemp("lone")
    (d / "small.yaml").write_text(SMALL)
    assert _run(d / "small.yaml", d / "run") == 0
    return d / "run"


# ---- the lock ----------------------------------------------------------------------------------
def test_a_held_directory_is_refused_with_its_holder(tmp_path, scenario, capsys):
    out = tmp_path / "run"
    out.mkdir()
    lock = ownership.acquire(out, "run")  # as another process would hold it (its own open lock file)
    assert lock is not None
    try:
        assert _run(scenario, out) == 2
        (line,) = _error_lines(capsys)
        assert line.startswith(f"netsim: error: --out {out}: in use by `netsim run` (pid {os.getpid()} on ")
        assert "started" in line and "choose another --out" in line
        assert out.is_dir()  # the refused command removed nothing
    finally:
        lock.release()
    assert (out / ownership.LOCK_FILE).read_text() == ""  # released: the lock file names no one
    assert _run(scenario, out) == 0


HOLD = """\
import sys, time
from pathlib import Path
from netsim.core import ownership
lock = ownership.acquire(Path(sys.argv[1]), "sweep")
print("held", flush=True)
time.sleep(60)
"""


def test_a_lock_left_by_a_killed_process_is_taken_over(tmp_path, scenario, capsys):
    out = tmp_path / "run"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
        with pytest.raises(UserError, match=rf"in use by `netsim sweep` \(pid {proc.pid} on "):
            ownership.acquire(out, "run")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert str(proc.pid) in (out / ownership.LOCK_FILE).read_text()  # a killed holder cannot clear it
    lock = ownership.acquire(out, "run")
    assert lock is not None
    line = capsys.readouterr().err.strip()
    assert f"taking over the lock of `netsim sweep` (pid {proc.pid} on " in line and "\n" not in line
    lock.release()


def test_two_runs_started_together_one_runs_the_other_refuses(tmp_path, scenario, lone):
    out = tmp_path / "run"
    argv = ["run", str(scenario), "--out", str(out), "--workers", "1", "--quiet", "--no-figures"]
    cmd = [sys.executable, "-m", "netsim.cli", *argv]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    done = [p.communicate(timeout=600) for p in procs]
    codes = [p.returncode for p in procs]
    assert sorted(codes) == [0, 2], done
    err = done[codes.index(2)][1].strip()
    assert err.startswith(f"netsim: error: --out {out}: in use by `netsim run` (pid {procs[codes.index(0)].pid} on ")
    assert "\n" not in err
    assert _tables(out) == _tables(lone)
    assert _files(out) == _files(lone)


# ---- the verb that made a directory ------------------------------------------------------------
def test_run_into_another_verbs_directory_is_refused(tmp_path, scenario, capsys):
    sweep = tmp_path / "sweep"
    with files.output_dir(sweep, verb="sweep"):
        pass
    assert (sweep / ownership.VERB_FILE).read_text() == "sweep\n"
    before = _files(sweep)
    assert _run(scenario, sweep) == 2
    (line,) = _error_lines(capsys)
    assert line == (
        f"netsim: error: --out {sweep}: holds the output of `netsim sweep`; `netsim run` does not write into it, "
        "choose another --out"
    )
    assert _files(sweep) == before  # nothing written into it
    legacy = tmp_path / "old-sweep"  # made before directories were marked: told by its manifest
    legacy.mkdir()
    (legacy / "sweep.yaml").write_text("scenario: x\n")
    assert _run(scenario, legacy) == 2
    assert "holds the output of `netsim sweep`" in _error_lines(capsys)[0]
    assert _run(scenario, tmp_path / "run") == 0  # and a run directory is refused by the other verbs
    with pytest.raises(UserError, match=r"holds the output of `netsim run`; `netsim capacity` does not write"):
        with files.output_dir(tmp_path / "run", verb="capacity"):
            pass


@pytest.mark.parametrize("name", ["../x", "", "a/b", "..", "a\\b", "tab\there"])
def test_unsafe_scenario_names_are_refused_by_validate_and_run(name, tmp_path, monkeypatch, capsys):
    import json

    monkeypatch.chdir(tmp_path)
    p = tmp_path / "bad.yaml"
    p.write_text(SMALL.replace("name: small", f"name: {json.dumps(name)}"))
    for verb in (["validate", str(p)], ["run", str(p), "--workers", "1", "--quiet"]):
        assert main(verb) == 2
        (line,) = _error_lines(capsys)
        assert line.startswith(f"netsim: error: {p}: name: ") and "not a safe file name" in line
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.yaml"]  # no runs/ and nothing beside it


# ---- nothing half-made -------------------------------------------------------------------------
def test_interrupted_before_the_first_commit_leaves_nothing(tmp_path, scenario, monkeypatch):
    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_batch", interrupted)
    out = tmp_path / "new" / "run"
    assert _run(scenario, out) == 130
    assert not (tmp_path / "new").exists()


def test_a_point_that_committed_a_batch_keeps_the_enclosing_directory(tmp_path):
    outer = tmp_path / "sweep"
    with pytest.raises(KeyboardInterrupt):
        with files.output_dir(outer, verb="sweep"):
            with files.output_dir(outer / "point", verb="run") as inner:
                (outer / "point" / "batch").write_text("x")
                inner.keep()
                raise KeyboardInterrupt
    assert (outer / "point" / "batch").exists()  # the sweep resumes from it
    with pytest.raises(KeyboardInterrupt):
        with files.output_dir(tmp_path / "s2", verb="sweep"):
            with files.output_dir(tmp_path / "s2" / "point", verb="run"):
                raise KeyboardInterrupt
    assert not (tmp_path / "s2").exists()


# ---- faults of the disk ------------------------------------------------------------------------
def _disk_fills_after(monkeypatch, writes: int) -> None:
    """Parquet writes fail with ENOSPC (as pyarrow says it) after ``writes`` of them succeeded."""
    real = pq.write_table
    count = {"n": 0}

    def write(*args, **kw):
        count["n"] += 1
        if count["n"] > writes:
            raise OSError(errno.ENOSPC, "Error writing bytes to file. Detail: [errno 28] No space left on device")
        return real(*args, **kw)

    monkeypatch.setattr(pq, "write_table", write)


def test_a_full_disk_is_one_line_and_the_resumed_run_equals_a_lone_one(tmp_path, scenario, monkeypatch, capsys, lone):
    out = tmp_path / "run"
    _disk_fills_after(monkeypatch, 4)  # the first batch's three tables, then one of the second's
    assert _run(scenario, out) == 1
    (line,) = _error_lines(capsys)
    resume = f"`netsim run {scenario} --out {out} --workers 1 --quiet --no-figures` again to resume"
    assert line == (
        f"netsim: error: writing {out} failed: No space left on device; 1 batch (2 of 6 episodes) kept there; "
        f"make room, then run {resume}"
    )
    assert runner._committed(out) == [(0, 1)]
    assert not list(out.rglob(f"*{files.TMP_MARK}*"))  # no half-written part
    monkeypatch.undo()  # a larger disk
    assert _run(scenario, out) == 0
    assert "4 episodes run, 2 resumed" in capsys.readouterr().out
    assert _tables(out) == _tables(lone)
    assert _files(out) == _files(lone)


def test_a_full_disk_before_the_first_commit_leaves_nothing(tmp_path, scenario, monkeypatch, capsys):
    out = tmp_path / "run"
    _disk_fills_after(monkeypatch, 0)
    assert _run(scenario, out) == 1
    (line,) = _error_lines(capsys)
    assert line.startswith(f"netsim: error: writing {out} failed: No space left on device; nothing was kept;")
    assert not out.exists()


def test_a_damaged_part_is_run_again(tmp_path, scenario, capsys, lone):
    out = tmp_path / "run"
    assert _run(scenario, out) == 0
    capsys.readouterr()
    truncated = runner._part_dir(out, [2, 3]) / "plants.parquet"
    truncated.write_bytes(truncated.read_bytes()[:100])
    not_parquet = runner._part_dir(out, [4, 5]) / "costs.parquet"  # and one committed before sums existed
    (not_parquet.parent / files.SUMS_FILE).unlink()
    not_parquet.write_text("not parquet")
    assert _run(scenario, out) == 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    size = (runner._part_dir(lone, [2, 3]) / "plants.parquet").stat().st_size
    assert lines[0] == (
        f"netsim: {truncated.parent}: damaged (plants.parquet has 100 bytes, {size} were committed); "
        "its episodes 2-3 are run again"
    )
    assert lines[1].startswith(f"netsim: {not_parquet.parent}: damaged (costs.parquet is not readable Parquet (")
    assert lines[1].endswith("); its episodes 4-5 are run again") and len(lines) == 2
    assert "4 episodes run, 2 resumed" in captured.out
    assert _tables(out) == _tables(lone)
    assert files.check_sums(not_parquet.parent) is None and (not_parquet.parent / files.SUMS_FILE).exists()


def test_sums_catch_a_change_of_the_same_size(tmp_path):
    d = tmp_path / "part"
    d.mkdir()
    (d / "a.parquet").write_bytes(b"12345")
    files.record_sums(d)
    assert files.check_sums(d) is None
    (d / "a.parquet").write_bytes(b"12346")
    assert files.check_sums(d) == "a.parquet differs from what was committed (SHA-256)"
    (d / "a.parquet").unlink()
    assert files.check_sums(d) == "a.parquet is missing"
    (d / files.SUMS_FILE).write_text("{")
    assert files.check_sums(d) == f"{files.SUMS_FILE} is not readable"


def test_a_forked_worker_does_not_hold_the_lock(tmp_path):
    """The run's pool workers are forked from it: the lock is theirs neither while the runner lives nor
    after it is killed (a worker ends up to a second after its runner)."""
    out = tmp_path / "run"
    out.mkdir()
    lock = ownership.acquire(out, "run")
    assert lock is not None
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: running (past the fork), then sleeping as a worker would
        os.write(w, b"x")
        time.sleep(5)
        os._exit(0)
    try:
        assert os.read(r, 1) == b"x"
        lock.release()  # the runner ends (as if killed), its worker lives on
        again = ownership.acquire(out, "run")
        assert again is not None
        again.release()
    finally:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
