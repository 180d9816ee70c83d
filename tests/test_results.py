"""The run directory's contract (netsim/core/results.py): its version, what a finished run is, and that no
other module names a result file by string."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from netsim.core import results
from netsim.core.errors import UserError

ROOT = Path(__file__).parents[1]
NAMES = {
    results.RUN_JSON,
    results.SCENARIO_YAML,
    results.SUMMARY_MD,
    results.PAGE,
    *map(results.table_file, results.TABLES),
    *map(results.csv_file, results.REPORT_TABLES),
}


def _fake_run(d: Path, info: dict | None) -> Path:
    d.mkdir()
    (d / results.SCENARIO_YAML).write_text("name: fake\n")
    for name in ("plants", "costs"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.Table.from_pylist([], schema=results.SCHEMAS[name]), d / results.table_file(name))
    if info is not None:
        (d / results.RUN_JSON).write_text(json.dumps(info))
    return d


def test_every_table_has_a_schema_and_a_row_order():
    assert set(results.SCHEMAS) == set(results.TABLES) == set(results.SORT_KEYS)
    for name, keys in results.SORT_KEYS.items():
        assert set(keys) <= set(results.SCHEMAS[name].names)
    assert set(results.DELIVERY_COLUMNS) <= set(results.COSTS_SCHEMA.names)
    with pytest.raises(ValueError):
        results.table_file("plant")


def test_kind_groups_are_message_kinds():
    from netsim.engine.message import SENSING, SIGNALLING, Kind

    assert [k.value for k in SENSING] == list(results.SENSING_KINDS)
    assert [k.value for k in SIGNALLING] == list(results.SIGNALLING_KINDS)
    assert {Kind(k) for k in results.SENSING_KINDS + results.SIGNALLING_KINDS}


def test_finished_and_versions(tmp_path):
    unfinished = _fake_run(tmp_path / "half", None)
    assert not results.is_finished(unfinished)
    with pytest.raises(UserError, match=r"half: not a finished run directory \(no run.json\)"):
        results.require(unfinished)
    old = _fake_run(tmp_path / "old", {"episodes": 3})  # written before format_version: version 1
    assert results.is_finished(old) and results.is_finished(old, 3) and not results.is_finished(old, 4)
    assert results.RunDir(old).format_version == 1
    new = _fake_run(tmp_path / "new", {"episodes": 3, "format_version": results.FORMAT_VERSION + 1})
    with pytest.raises(UserError, match="newer netsim"):
        results.read_info(new)
    with pytest.raises(UserError, match="no such run directory"):
        results.RunDir(tmp_path / "nowhere")
    with pytest.raises(UserError, match=r"no trace.parquet \(run with --trace\)"):
        results.RunDir(old).table("trace")
    assert results.RunDir(old).columns("plants")["cost"].size == 0


def test_runs_record_the_format_version(tmp_path):
    from netsim.scenario import config
    from netsim.studies import runner

    sc = config.build({"name": "v", "episodes": 1, "frames": 5, "protocols": ["ideal"], "deployment": {"n_subnets": 2}})
    runner.run(sc, tmp_path / "v", workers=1, progress=False)
    info = results.read_info(tmp_path / "v")
    assert info["format_version"] == results.FORMAT_VERSION and results.is_finished(tmp_path / "v", 1)


def _named_files(path: Path) -> list[str]:
    """String constants of ``path`` that are a result file's name (or a path ending in one)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            if node.value in NAMES or any(node.value.endswith("/" + n) for n in NAMES):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value!r}")
    return found


def test_only_results_names_the_result_files():
    found = []
    for package in ("netsim", "analysis", "protocols"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if path != ROOT / "netsim" / "core" / "results.py":
                found += _named_files(path)
    assert found == []
