"""The Python API (netsim/api.py, README "From Python"): netsim.run, open_run, load_scenario, Run."""

from __future__ import annotations

import gc
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import netsim
from netsim.cli import main
from netsim.core import results
from netsim.core.errors import UserError

ROOT = Path(__file__).parents[1]
TINY = {"episodes": 2, "frames": 20, "protocols": ["ideal", "cadic"], "deployment.n_subnets": 3, "trace.lanes": [1]}


@pytest.fixture(scope="module")
def traced(tmp_path_factory) -> netsim.Run:
    return netsim.run("quickstart", out=tmp_path_factory.mktemp("api") / "run", workers=1, trace=True, **TINY)


def _same(a, b) -> bool:
    """Equal tables, NaN equal to NaN (the costs' delays where nothing was delivered)."""
    return a.schema == b.schema and json.dumps(a.to_pylist()) == json.dumps(b.to_pylist())


def test_load_scenario_by_name_path_mapping_and_scenario():
    by_name = netsim.load_scenario("quickstart", **{"deployment.n_subnets": 4, "protocol.cadic.k0": 0.4})
    by_path = netsim.load_scenario(ROOT / "scenarios" / "quickstart.yaml", **{"deployment.n_subnets": 4})
    assert by_name.deployment.n_subnets == by_path.deployment.n_subnets == 4
    assert by_name.protocol.section("cadic").k0 == 0.4 and by_path.protocol.section("cadic").k0 != 0.4
    again = netsim.load_scenario(by_path, episodes=3)
    assert again.episodes == 3 and again.deployment.n_subnets == 4 and by_path.episodes != 3
    assert netsim.load_scenario(by_path) is by_path
    assert netsim.load_scenario({"name": "m", "episodes": 2}, seed=5).seed == 5


def test_load_scenario_refuses_bad_input_in_one_line():
    with pytest.raises(UserError, match="scenario no-such-scenario: no such file, nor a scenario in"):
        netsim.load_scenario("no-such-scenario")
    with pytest.raises(UserError, match="episodes"):
        netsim.load_scenario("quickstart", episodes=0)
    with pytest.raises(UserError, match="nonsense"):
        netsim.load_scenario("quickstart", **{"deployment.nonsense": 1})


def test_run_gives_its_tables_scenario_and_summary(traced):
    assert traced.finished and traced.format_version == results.FORMAT_VERSION
    assert traced.scenario.frames == 20 and traced.protocols == ["ideal", "cadic"]
    assert traced.last.episodes_run == 2 and traced.last.episodes_resumed == 0
    for name in results.TABLES:
        assert getattr(traced, name).schema == results.SCHEMAS[name], name
    assert traced.plants.num_rows == 2 * 2 * 3 and set(traced.trace["lane"].to_pylist()) == {1}
    for name in ("summary.md", "control.csv", "overhead.csv"):  # the summaries `netsim run` writes
        assert (traced.path / name).is_file()
    summary = traced.summary()
    assert [r["protocol"] for r in summary["control"]] == ["ideal", "cadic"]
    assert [r["protocol"] for r in summary["overhead"]] == ["ideal", "cadic"]
    assert isinstance(summary["control"][0]["mean"], float)


def test_summary_is_what_report_prints(traced, capsys):
    assert main(["report", str(traced.path), "--format", "json"]) == 0
    printed = json.loads(capsys.readouterr().out)

    def same(a, b):
        return (a is None and isinstance(b, float) and math.isnan(b)) or a == b

    for name, rows in traced.summary().items():
        assert [list(r) for r in rows] == [list(r) for r in printed[name]]
        for got, want in zip(rows, printed[name]):
            assert all(same(want[k], got[k]) for k in got), name


def test_open_run_reads_the_same_run(traced, tmp_path):
    again = netsim.open_run(traced.path)
    assert _same(again.plants, traced.plants) and _same(again.costs, traced.costs)
    assert again.last is None and again.info == traced.info
    with pytest.raises(UserError, match="no such run directory"):
        netsim.open_run(tmp_path / "nowhere")
    with pytest.raises(UserError, match=r"not a run directory \(no scenario.yaml\)"):
        netsim.open_run(tmp_path)


def test_cli_run_makes_what_netsim_run_makes(tmp_path):
    a, b = tmp_path / "cli", tmp_path / "api"
    sc = netsim.load_scenario("quickstart", **TINY)
    (tmp_path / "tiny.yaml").write_text(sc.to_yaml())
    assert main(["run", str(tmp_path / "tiny.yaml"), "--out", str(a), "--workers", "1", "--quiet", "--no-figures"]) == 0
    run = netsim.run(tmp_path / "tiny.yaml", out=b, workers=1)
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    for name in ("plants", "costs", "usage"):
        assert _same(pq.read_table(a / results.table_file(name)), getattr(run, name)), name
    assert (a / "control.csv").read_text() == (b / "control.csv").read_text()


def test_without_out_the_run_lives_in_a_temporary_directory():
    run = netsim.run("quickstart", workers=1, **{**TINY, "protocols": ["ideal"], "episodes": 1, "trace.lanes": [0]})
    path = run.path
    assert results.is_finished(path, 1) and run.plants.num_rows == 3
    del run
    gc.collect()
    assert not path.exists()


def test_a_run_without_trace_says_so(tmp_path):
    run = netsim.run(
        "quickstart",
        out=tmp_path / "r",
        workers=1,
        **{**TINY, "protocols": ["ideal"], "episodes": 1, "trace.lanes": [0]},
    )
    with pytest.raises(UserError, match=r"no trace.parquet \(run with --trace\)"):
        run.trace  # noqa: B018


def test_import_netsim_is_cheap_and_the_example_runs(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    code = "import sys, netsim; print(sorted(m for m in sys.modules if m.startswith(('netsim', 'pyarrow', 'numpy'))))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.strip() == "['netsim']"
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python_api.py"), str(tmp_path / "ex")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "reopened" in done.stdout and "cadic" in done.stdout
    assert results.is_finished(tmp_path / "ex", 2)
