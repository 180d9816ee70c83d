"""The point runs of a study: ordinary run directories ``OUT/<label>/`` (netsim/core/results.py), each
refused if it holds another run, reused when finished, resumed where its runner stopped."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from netsim.core.errors import UserError
from netsim.studies.identity import RUN, SETUP, _drop, identity, keys


def check_point(out: str | Path, label: str, sc: Any) -> None:
    """One-line UserError if ``OUT/label`` holds a run other than the validated scenario ``sc`` (its
    scenario.yaml has another :func:`~netsim.studies.identity.identity`); nothing if it holds none."""
    from netsim.core import results  # pyarrow: only when a study runs (netsim --help stays light)
    from netsim.scenario import config

    d = Path(out) / label
    if not (d / results.SCENARIO_YAML).exists():
        return
    old = config.build(results.read_scenario(d), str(d / results.SCENARIO_YAML))
    if identity(old, RUN) != identity(sc, RUN):
        raise UserError(f"--out {out}: {label} holds a different run (its scenario.yaml differs)")


def run_point(
    out: str | Path,
    label: str,
    sc: Any,
    *,
    reuse: bool = True,
    workers: int | None = None,
    executor: str = "local",
    progress: bool = True,
):
    """Run (or resume) the point ``OUT/label`` of scenario ``sc``: checked (:func:`check_point`), then
    None if ``reuse`` and it is finished, else the runner's :class:`~netsim.studies.runner.RunInfo` (a finished
    run given to the runner is resumed with nothing left to simulate)."""
    from netsim.core import results
    from netsim.studies import runner

    check_point(out, label, sc)
    d = Path(out) / label
    if reuse and results.is_finished(d, sc.episodes):
        return None
    return runner.run(sc, d, workers=workers, executor=executor, trace=False, progress=progress)


def _same_setup(source: dict, sc: Any, protocols: Sequence[str]) -> bool:
    """Whether the run of scenario.yaml ``source`` holds what ``sc`` would run for ``protocols``: the
    same model and seed (:data:`~netsim.studies.identity.SETUP`; of the protocol sections only those
    ``protocols`` read)."""
    from netsim.core import files
    from netsim.protocols import PROTOCOLS

    mine = files.load_yaml(sc.to_yaml())  # the form scenario.yaml holds
    theirs = dict(source)
    for key in keys(SETUP):  # the seed stays
        _drop(mine, key)
        _drop(theirs, key)
    sections = {PROTOCOLS.get(p).section for p in protocols} - {None}
    mine_p, theirs_p = mine.pop("protocol", {}) or {}, theirs.pop("protocol", {}) or {}
    return mine == theirs and all(s in theirs_p and theirs_p[s] == mine_p.get(s) for s in sections)


def holds(source: str | Path, sc: Any, protocols: Sequence[str] | None = None) -> bool:
    """Whether the finished run ``source`` holds the rows of ``protocols`` (default all of ``sc``'s) in
    a run of ``sc``: the same model and seed, at least ``sc.episodes`` episodes and those protocols (an
    episode's rows depend only on its index, each protocol's only on the world and its own section)."""
    from netsim.core import results

    src = Path(source)
    protocols = list(sc.protocols if protocols is None else protocols)
    if not results.is_finished(src):
        return False
    info = results.read_info(src)
    if int(info.get("episodes", 0)) < sc.episodes or not set(protocols) <= set(info.get("protocols") or []):
        return False
    return _same_setup(results.read_scenario(src), sc, protocols)


def seed_point(out: str | Path, label: str, sc: Any, *sources: str | Path | tuple[str | Path, Sequence[str]]) -> bool:
    """Fill the new point ``OUT/label`` of scenario ``sc`` from finished runs that hold its rows
    (:func:`holds`): each source a run holding every protocol of ``sc``, or (run, the protocols taken
    from it). Writes scenario.yaml and one committed part (the rows of episodes 0..E-1), which
    :func:`run_point` then finalises with nothing left to simulate. False (nothing written) when the
    sources do not hold every protocol's rows or ``OUT/label`` is not empty."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from netsim.core import files, results
    from netsim.studies import runner

    d = Path(out) / label
    if d.exists() and any(d.iterdir()):
        return False
    plan = [(Path(s), list(sc.protocols)) if isinstance(s, (str, Path)) else (Path(s[0]), list(s[1])) for s in sources]
    taken = [p for _, ps in plan for p in ps]
    if sorted(taken) != sorted(sc.protocols) or not all(holds(src, sc, ps) for src, ps in plan):
        return False
    d.mkdir(parents=True, exist_ok=True)
    files.atomic_write(d / results.SCENARIO_YAML, sc.to_yaml())
    with files.atomic_path(runner._part_dir(d, [0, sc.episodes - 1])) as tmp:
        tmp.mkdir(parents=True)
        for name in results.TABLES:
            f = results.table_file(name)
            if name in results.TRACE_TABLES or not all((src / f).is_file() for src, _ in plan):
                continue
            rows = [
                pq.read_table(src / f, filters=[("episode", "<", sc.episodes), ("protocol", "in", ps)])
                for src, ps in plan
            ]
            pq.write_table(pa.concat_tables(rows), tmp / f)
        files.record_sums(tmp)
    return True
