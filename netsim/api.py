"""netsim from Python: load a scenario, run it, open a run and read its tables.

    import netsim

    sc = netsim.load_scenario("quickstart", episodes=4, **{"deployment.n_subnets": 5})
    run = netsim.run(sc, out="runs/qs")          # what `netsim run` does, without the printing
    run.plants.to_pandas()                       # pyarrow tables: .plants .costs .usage .trace
    run.summary()["control"]                     # the rows `netsim report` prints, as data
    netsim.open_run("runs/qs").scenario.frames   # a finished run, read back

Overrides are dotted scenario keys, as ``--set`` takes them: a plain keyword for a top-level key
(``episodes=4``, ``protocols=["cadic", "sisa"]``), a mapping unpacked for a nested one
(``**{"protocol.cadic.k0": 0.4}``); their values are Python values (not YAML text). Bad input raises
:class:`netsim.core.errors.UserError` with the one line the command would print.
"""

from __future__ import annotations

import tempfile
import weakref
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa

from netsim.core import results
from netsim.core.errors import UserError
from netsim.scenario import BUILTIN, config

SCENARIOS = BUILTIN  # the built-in scenarios, by name (package data)


def scenario_path(scenario: str | Path) -> Path:
    """The file of ``scenario``: a path, or the name of a built-in scenario (``"quickstart"`` is
    scenarios/quickstart.yaml); UserError if it is neither."""
    path = Path(scenario)
    if path.exists():
        return path
    builtin = SCENARIOS / f"{scenario}.yaml"
    if builtin.is_file() and Path(str(scenario)).name == str(scenario):
        return builtin
    raise UserError(f"scenario {scenario}: no such file, nor a scenario in {SCENARIOS}")


def load_scenario(scenario: str | Path | Mapping | config.Scenario, **overrides: Any) -> config.Scenario:
    """The validated scenario of ``scenario`` (a YAML path, a built-in scenario's name, a mapping or
    a :class:`~netsim.scenario.config.Scenario`) with the dotted-key ``overrides`` applied."""
    if isinstance(scenario, config.Scenario):
        if not overrides:
            return scenario
        return config.build(config.apply_overrides(scenario.model_dump(mode="json"), overrides), scenario.name)
    if isinstance(scenario, Mapping):
        return config.build(config.apply_overrides(dict(scenario), overrides), "scenario")
    return config.load(scenario_path(scenario), overrides)


class Run(results.RunDir):
    """A run directory, read lazily (netsim/core/results.py for the files): ``path``, ``info`` (run.json),
    ``finished``, ``scenario``, the tables ``plants``, ``costs``, ``usage``, ``trace`` and
    ``plant_trace`` (pyarrow Tables, read once; ``.to_pandas()`` where pandas is installed) and
    :meth:`summary`. A table the run does not have (``trace`` without ``trace=True``) raises UserError.

    ``last``: the :class:`netsim.studies.runner.RunInfo` of the invocation that made it (``netsim.run``
    only): episodes run and resumed, seconds."""

    def __init__(self, path: str | Path, *, last: Any = None, _tmp: tempfile.TemporaryDirectory | None = None):
        super().__init__(path)
        self.last = last
        self._tables: dict[str, pa.Table] = {}
        self._scenario: config.Scenario | None = None
        self._summary: dict[str, list[dict]] | None = None
        if _tmp is not None:  # the temporary directory goes with the last reference to this Run
            weakref.finalize(self, _tmp.cleanup)

    def _table(self, name: str) -> pa.Table:
        if name not in self._tables:
            self._tables[name] = self.table(name)
        return self._tables[name]

    @property
    def plants(self) -> pa.Table:
        """One row per (protocol, episode, subnet): :data:`netsim.core.results.PLANTS_SCHEMA`."""
        return self._table("plants")

    @property
    def costs(self) -> pa.Table:
        """One row per (protocol, episode, message kind): :data:`netsim.core.results.COSTS_SCHEMA`."""
        return self._table("costs")

    @property
    def usage(self) -> pa.Table:
        """One row per (protocol, episode, sub-band): :data:`netsim.core.results.USAGE_SCHEMA`."""
        return self._table("usage")

    @property
    def trace(self) -> pa.Table:
        """One row per event of the traced lanes (a run with ``trace=True``): ``TRACE_SCHEMA``."""
        return self._table("trace")

    @property
    def plant_trace(self) -> pa.Table:
        """Each traced plant every frame (a run with ``trace=True``): ``PLANT_TRACE_SCHEMA``."""
        return self._table("plant_trace")

    @property
    def scenario(self) -> config.Scenario:
        """The run's resolved scenario (scenario.yaml, validated)."""
        if self._scenario is None:
            self._scenario = config.build(self.scenario_data(), str(self.path / results.SCENARIO_YAML))
        return self._scenario

    def summary(self) -> dict[str, list[dict]]:
        """The tables ``netsim report`` prints, as data: ``{"control": [row, ...], "overhead":
        [row, ...]}``, one dict per protocol with the columns of ``netsim report --format json``
        (full precision; NaN where a value does not exist). ``pandas.DataFrame(rows)`` takes either."""
        from netsim.analysis.tables import plain_value
        from netsim.analysis.verbs import report

        if self._summary is None:
            rows = report.report_rows(self.path)
            self._summary = {
                name: [{k: plain_value(r.get(k)) for k in report.column_keys(name)} for r in rows[name]]
                for name in results.REPORT_TABLES
            }
        return self._summary


def open_run(path: str | Path) -> Run:
    """The run in the directory ``path`` (finished or not: :attr:`Run.finished`); UserError if it
    is not a run directory (no scenario.yaml) or was written by a newer netsim."""
    run = Run(path)
    if results.missing(run.path, [results.SCENARIO_YAML]):
        raise UserError(f"{run.path}: not a run directory (no {results.SCENARIO_YAML})")
    run.info  # noqa: B018 - refuses a run.json of a newer format now, not at the first table
    return run


def run(
    scenario: str | Path | Mapping | config.Scenario,
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    executor: str = "local",
    trace: bool = False,
    progress: bool = False,
    export_gains: str | Path | None = None,
    figures: bool = False,
    force: bool = False,
    **overrides: Any,
) -> Run:
    """Run (or resume) ``scenario`` (as :func:`load_scenario` takes it, with ``overrides``) into the
    run directory ``out`` and write its summaries (summary.md, control.csv, overhead.csv), as
    ``netsim run`` does; ``figures=True`` also draws RUN/figures/.

    ``out=None``: a new temporary directory, removed when the returned :class:`Run` is garbage
    collected (or at exit); pass ``out`` to keep the files. ``workers`` (default all cores),
    ``executor`` ("local" or "dask://HOST:PORT"), ``trace``, ``progress`` (a progress bar on
    stderr), ``export_gains`` and ``force`` (run even if the memory estimate does not fit) are the
    command's flags. UserError for bad input, a scenario that does not fit in memory, or an ``out``
    holding another run."""
    from netsim.analysis.verbs import report
    from netsim.scenario import memory
    from netsim.studies import runner

    sc = load_scenario(scenario, **overrides)
    memory.check(sc, workers=workers, force=force)
    tmp = tempfile.TemporaryDirectory(prefix=f"netsim-{sc.name}-") if out is None else None
    path = Path(tmp.name if tmp is not None else out)  # type: ignore[arg-type]
    try:
        last = runner.run(
            sc, path, workers=workers, executor=executor, trace=trace, progress=progress, export_gains=export_gains
        )
        report.write_summaries(path)
    except BaseException:
        if tmp is not None:
            tmp.cleanup()
        raise
    if figures:
        from netsim.analysis.verbs import plot

        plot.after_run(path)  # a failure is a warning line on stderr, never a failed run
    return Run(path, last=last, _tmp=tmp)
