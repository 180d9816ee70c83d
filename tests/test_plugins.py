"""Protocols from outside the repository (netsim/scenario/plugins.py, docs/PROTOCOLS.md): the example of
examples/netsim-lbt copied outside the repository and given with ``--plugin`` to every verb, loaded by
spawned worker processes, installed as a package of its own in a fresh virtual environment and found
through its entry point; bad plugin files and broken entry points are one line."""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from netsim.cli import main
from netsim.core.errors import UserError
from netsim.protocols import PROTOCOLS
from netsim.scenario import plugins

ROOT = Path(__file__).parents[1]
EXAMPLE = ROOT / "examples" / "netsim-lbt"
SCENARIO = ROOT / "scenarios" / "quickstart.yaml"
TINY = ["--episodes", "4", "--batch", "2", "--set", "frames=30", "--set", "deployment.n_subnets=4", "--quiet"]
CADIC_VARIANT = '''
from netsim.protocols.cadic import Cadic
from netsim.protocols.base import PROTOCOLS


@PROTOCOLS.register("cadic_x")
class CadicX(Cadic):
    """A plugin's variant of CADIC: reads protocol.cadic and takes k0, k1, thresholds per lane."""

    name, display_name, short_name, in_paper = "cadic_x", "CADIC (plugin)", "CADIC-X", False
'''


@pytest.fixture
def lbt_copy(tmp_path) -> Path:
    """The example protocol's file, copied outside the repository."""
    dst = tmp_path / "elsewhere" / "my_lbt.py"
    dst.parent.mkdir()
    shutil.copy(EXAMPLE / "netsim_lbt.py", dst)
    return dst


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err.strip()


# ------------------------------------------------------------------------------- --plugin FILE
def test_run_report_and_list_a_plugin_outside_the_repository(isolated, lbt_copy, tmp_path, capsys):
    assert "lbt" not in PROTOCOLS
    out = tmp_path / "run"
    argv = ["run", str(SCENARIO), "--plugin", str(lbt_copy), "--protocols", "lbt,fp", "--out", str(out)]
    assert main([*argv, *TINY, "--workers", "2", "--no-figures"]) == 0  # a process pool of 2 workers runs the 2 batches
    plants = pq.read_table(out / "plants.parquet").to_pylist()
    assert {r["protocol"] for r in plants} == {"lbt", "fp"} and len(plants) == 2 * 4 * 4
    costs = [r for r in pq.read_table(out / "costs.parquet").to_pylist() if r["protocol"] == "lbt"]
    # L = 3 sensing operations per AP per period of 5 frames: 30 // 5 periods x N = 4 APs, no signalling
    assert {r["count"] for r in costs if r["kind"] == "RSSI_SENSE"} == {3 * (30 // 5) * 4}
    assert all(r["count"] == 0 for r in costs if r["kind"] in ("CHANNEL_REPORT", "ALLOCATION", "PARAMS"))
    assert json.loads((out / "run.json").read_text())["plugins"]["files"] == [str(lbt_copy.resolve())]
    capsys.readouterr()

    assert main(["report", str(out), "--plugin", str(lbt_copy), "--format", "json", "--table", "overhead"]) == 0
    row = next(r for r in json.loads(capsys.readouterr().out)["overhead"] if r["protocol"] == "lbt")
    # the period and the formula come from the plugin's class: L = 3 per period of 5 frames, as counted
    assert (row["period"], row["paper_sensing"], row["sensing_per_subnet_period"]) == (5, 3, 3.0)
    assert main(["list", "protocols", "--plugin", str(lbt_copy), "--format", "csv"]) == 0
    assert "lbt,LBT (example),Listen before talk" in capsys.readouterr().out
    assert main(["list", "keys", "--plugin", str(lbt_copy)]) == 0
    assert "protocol.lbt.threshold_dbm" in capsys.readouterr().out  # its Params section is in the schema
    assert main(["validate", str(SCENARIO), "--plugin", str(lbt_copy), "--set", "protocol.lbt.period_frames=0"]) == 2
    assert "protocol.lbt.period_frames" in _one_error_line(capsys)


def _forget(name: str) -> None:
    """As a new process sees it: ``name`` unregistered and no plugin file loaded."""
    PROTOCOLS.unregister(name)
    plugins._files.clear()
    for mod in [m for m in sys.modules if m.startswith("netsim_plugin_")]:
        del sys.modules[mod]


def test_report_and_view_load_the_recorded_plugin_or_warn_in_one_line(isolated, lbt_copy, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", str(SCENARIO), "--plugin", str(lbt_copy), "--protocols", "lbt,fp", "--out", str(out)]
    assert main([*argv, *TINY, "--workers", "1", "--no-figures"]) == 0
    report = ["report", str(out), "--format", "json", "--table", "overhead"]

    def lbt_row() -> tuple[dict, list[str]]:
        """The overhead row of lbt that ``netsim report`` printed, and its stderr lines."""
        text, err = capsys.readouterr()
        return next(r for r in json.loads(text)["overhead"] if r["protocol"] == "lbt"), err.strip().splitlines()

    _forget("lbt")
    capsys.readouterr()
    assert main(report) == 0  # the file run.json records is there: loaded, no warning
    row, err = lbt_row()
    assert row["period"] == 5 and err == []
    _forget("lbt")
    assert main(["view", str(out)]) == 0
    assert capsys.readouterr().err == "" and "lbt" in PROTOCOLS

    lbt_copy.rename(lbt_copy.with_suffix(".moved"))
    _forget("lbt")
    assert main(report) == 0
    row, err = lbt_row()
    assert row["period"] == 1  # placeholders, and the user is told so in one line
    assert len(err) == 1 and "protocol lbt not loaded" in err[0] and f"{lbt_copy.resolve()}, not found" in err[0]
    assert "--plugin" in err[0] and "placeholders" in err[0], err
    assert main(["view", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "protocol lbt not loaded" in err[0], err


def test_every_verb_takes_plugin():
    import argparse

    from netsim.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert {"run", "validate", "report", "trace", "list", "tune", "ablate", "sweep", "reproduce"} <= set(sub.choices)
    for verb, parser in sub.choices.items():
        assert any("--plugin" in a.option_strings for a in parser._actions), verb


def test_without_the_plugin_the_protocol_is_unknown(tmp_path, capsys):
    assert main(["validate", str(SCENARIO), "--protocols", "lbt"]) == 2
    assert "unknown protocol 'lbt'" in _one_error_line(capsys)


def test_ablate_and_sweep_a_plugin(isolated, lbt_copy, tmp_path, capsys):
    tiny = ["--episodes", "2", "--set", "frames=20", "--set", "deployment.n_subnets=3", "--quiet", "--workers", "1"]
    paper, authors = ROOT / "scenarios" / "paper-n15.yaml", ROOT / "scenarios" / "authors-n15.yaml"
    argv = ["ablate", str(paper), str(authors), "--plugin", str(lbt_copy), "--protocols", "lbt,sisa"]
    assert main([*argv, *tiny, "--resamples", "20", "--out", str(tmp_path / "ab")]) == 0
    rows = (tmp_path / "ab" / "ablation.csv").read_text()
    assert rows.count(",lbt,") >= 2  # the baseline A and at least one switched variant
    argv = ["sweep", str(SCENARIO), "--plugin", str(lbt_copy), "--protocols", "lbt"]
    argv += ["--grid", "protocol.lbt.period_frames=2,10", "--out", str(tmp_path / "sw")]
    assert main([*argv, *tiny]) == 0
    assert (tmp_path / "sw" / "protocol.lbt.period_frames=10" / "plants.parquet").exists()


def test_tune_a_plugins_variant_of_cadic_and_say_why_not_another(isolated, lbt_copy, tmp_path, capsys):
    variant = tmp_path / "cadic_x.py"
    variant.write_text(CADIC_VARIANT)
    argv = ["tune", str(SCENARIO), "--plugin", str(variant), "--protocol", "cadic_x", "--trials", "2"]
    argv += ["--startup", "2", "--trial-batch", "2", "--episodes", "2", "--workers", "1", "--quiet"]
    argv += ["--set", "frames=20", "--set", "deployment.n_subnets=3", "--out", str(tmp_path / "tune")]
    assert main(argv) == 0
    assert "protocol.cadic.k0" in (tmp_path / "tune" / "best.yaml").read_text()
    capsys.readouterr()
    assert main(["tune", str(SCENARIO), "--plugin", str(lbt_copy), "--protocol", "lbt"]) == 2
    line = _one_error_line(capsys)
    assert "--protocol lbt: nothing to tune" in line and "protocol.lbt" in line
    assert main(["tune", str(SCENARIO), "--protocol", "nope"]) == 2
    assert "--protocol nope: unknown protocol" in _one_error_line(capsys)
    assert not (tmp_path / "runs").exists()


def test_spawned_workers_load_the_plugin_files_they_are_given(isolated, lbt_copy, tmp_path):
    """A spawned process (as a Dask worker) knows only what its task loads: without the plugin files
    the batch fails on the unknown protocol, with them the runner's and the tuner's tasks run."""
    from netsim.scenario import config
    from netsim.studies import runner
    from netsim.studies.tune.lanes import evaluate_chunk

    variant = tmp_path / "cadic_x.py"
    variant.write_text(CADIC_VARIANT)
    plugins.load([lbt_copy, variant])
    files = plugins.loaded_files()
    assert files == [str(lbt_copy.resolve()), str(variant.resolve())]
    base = {"frames": 10, "deployment": {"n_subnets": 3}, "episodes": 2}
    data = config.build({**base, "protocols": ["lbt"]}).model_dump(mode="json")
    tune_data = config.build({**base, "protocols": ["cadic_x"]}).model_dump(mode="json")
    params = [{"k0": 0.5, "k1": 10.0, "thresholds": [100.0, 186.0]}]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        bare = pool.submit(runner.run_batch, data, [0, 1], None, False, None, [])
        with pytest.raises(Exception, match="lbt"):
            bare.result()
        episodes, tables = pool.submit(runner.run_batch, data, [0, 1], None, False, None, files).result()
        eps, cost, failed = pool.submit(evaluate_chunk, tune_data, "cadic_x", [0, 1], params, "lanes", files).result()
    assert episodes == [0, 1] and set(tables) >= {"plants", "costs"}
    assert eps == [0, 1] and cost.shape == failed.shape == (1, 2, 3)


@pytest.mark.slow  # about 15 s for the cluster; the spawned-pool test above checks the same mechanism
def test_dask_workers_load_the_plugin(isolated, lbt_copy, tmp_path):
    """Dask's worker processes are spawned (they inherit no registry): the batches carry the file
    (without it they fail on the unknown protocol)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        address = cl.scheduler_address.replace("tcp://", "dask://")
        argv = ["run", str(SCENARIO), "--plugin", str(lbt_copy), "--protocols", "lbt", "--executor", address]
        assert main([*argv, *TINY, "--out", str(tmp_path / "run")]) == 0
    assert len(pq.read_table(tmp_path / "run" / "plants.parquet")) == 4 * 4


# ------------------------------------------------------------------------------- bad plugin files
@pytest.mark.parametrize(
    "name, text, words",
    [
        ("missing.py", None, "no such file"),
        ("notes.txt", "x = 1", "not a Python file (.py)"),
        ("adir.py", "DIR", "not a file"),
        ("nothing.py", "x = 1\n", "registers no protocol"),
        ("boom.py", "import numpy\n1 / 0\n", "import failed: ZeroDivisionError: division by zero"),
        ("broken.py", "def f(:\n", "import failed: SyntaxError"),
        ("deps.py", "import no_such_module_zz\n", "import failed: ModuleNotFoundError: No module named"),
    ],
)
@pytest.mark.parametrize("verb", [["list", "protocols"], ["validate", str(SCENARIO)]])
def test_a_bad_plugin_file_is_one_line_and_exit_2(isolated, tmp_path, capsys, name, text, words, verb):
    path = tmp_path / name
    if text == "DIR":
        path.mkdir()
    elif text is not None:
        path.write_text(text)
    assert main([*verb, "--plugin", str(path)]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"netsim: error: --plugin {path}: ") and words in line, line


def test_plugin_before_the_verb_and_a_name_taken_twice(isolated, lbt_copy, tmp_path, capsys):
    assert main(["--plugin", str(lbt_copy), "list", "protocols", "--format", "csv"]) == 0
    assert "\nlbt,LBT (example)," in capsys.readouterr().out
    twin = tmp_path / "twin.py"
    shutil.copy(lbt_copy, twin)
    assert main(["list", "protocols", "--plugin", str(twin)]) == 2  # lbt_copy is loaded already
    line = _one_error_line(capsys)
    assert f"--plugin {twin}: import failed: ValueError: protocol 'lbt' registered twice (the name is taken" in line
    assert main(["list", "protocols", "--plugin", str(lbt_copy)]) == 0  # the same file again: a no-op


def test_a_file_that_raises_after_registering_leaves_nothing_registered(isolated, tmp_path):
    path = tmp_path / "half.py"
    path.write_text(CADIC_VARIANT + "\nraise RuntimeError('half way')\n")
    with pytest.raises(UserError, match="RuntimeError: half way"):
        plugins.load_file(path)
    assert "cadic_x" not in PROTOCOLS and plugins.loaded_files() == []
    path.write_text(CADIC_VARIANT)
    assert plugins.load_file(path) == ["cadic_x"] and plugins.load_file(path) == []  # once per path


def test_help_loads_no_entry_point(monkeypatch, capsys):
    def refuse():
        raise AssertionError("entry points loaded for --help")

    monkeypatch.setattr(plugins, "load_entry_points", refuse)
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0 and "VERB" in capsys.readouterr().out


# ------------------------------------------------------------------------------- entry points
def _fresh_env(tmp_path: Path) -> Path:
    """A new virtual environment that sees this one's packages (a .pth running site.addsitedir on our
    site-packages, so that netsim's editable install is found too) but has nothing installed."""
    env = tmp_path / "env"
    venv.EnvBuilder(with_pip=False).create(env)
    purelib = subprocess.run(
        [str(env / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    ours = sysconfig.get_paths()["purelib"]
    Path(purelib, "netsim_parent_env.pth").write_text(f"import site; site.addsitedir({ours!r})\n")
    return env


def _netsim(python: Path, *argv: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(python), "-m", "netsim.cli", *argv], capture_output=True, text=True, env=env)


def test_the_example_installed_in_a_fresh_environment_runs_through_its_entry_point(tmp_path):
    env = _fresh_env(tmp_path)
    python = env / "bin" / "python"
    count = [
        str(python),
        "-c",
        "from importlib.metadata import entry_points as e; print(len(e(group='netsim.protocols')))",
    ]
    assert subprocess.run(count, capture_output=True, text=True).stdout.strip() == "0"  # nothing installed yet
    src = tmp_path / "netsim-lbt"  # build outside the repository (setuptools writes build/ beside it)
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    pip = [str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--no-index", str(src)]
    done = subprocess.run(pip, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "run"
    run = ["run", str(SCENARIO), "--protocols", "lbt", "--out", str(out), "--workers", "1", "--no-figures", *TINY]
    # `netsim list protocols` then `netsim run`, in one interpreter of the new environment (one start-up)
    listing = ["list", "protocols", "--format", "csv"]
    script = f"from netsim.cli import main; assert main({listing!r}) == 0; raise SystemExit(main({run!r}))"
    done = subprocess.run([str(python), "-c", script], capture_output=True, text=True)
    assert done.returncode == 0 and "\nlbt,LBT (example)," in done.stdout, done.stderr
    assert {r["protocol"] for r in pq.read_table(out / "plants.parquet").to_pylist()} == {"lbt"}
    assert json.loads((out / "run.json").read_text())["plugins"]["entry_points"] == {"lbt = netsim_lbt": ["lbt"]}


def test_a_broken_entry_point_is_one_warning_line(tmp_path):
    """An installed package whose entry point fails to import, and one that registers nothing: each is
    one line on stderr, skipped, and the command goes on."""
    for dist, value in (("broken_plugin", "no_such_module_zz"), ("empty_plugin", "json")):
        info = tmp_path / f"{dist}-0.1.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
        (info / "entry_points.txt").write_text(f"[netsim.protocols]\n{dist} = {value}\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = _netsim(Path(sys.executable), "list", "protocols", "--format", "csv", env=env)
    assert done.returncode == 0 and "cadic,CADIC (Proposed)," in done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 2 and "Traceback" not in done.stderr, done.stderr
    broken = next(line for line in lines if "broken_plugin" in line)
    assert broken.startswith("netsim: warning: entry point broken_plugin = no_such_module_zz (broken_plugin 0.1")
    assert "ModuleNotFoundError" in broken and "skipped" in broken
    assert any("empty_plugin = json" in line and "registers no protocol" in line for line in lines)


def test_the_tutorials_code_is_the_examples():
    """Every Python block of docs/PROTOCOLS.md is verbatim in examples/netsim-lbt/netsim_lbt.py."""
    doc = (ROOT / "docs" / "PROTOCOLS.md").read_text()
    source = (EXAMPLE / "netsim_lbt.py").read_text()
    blocks = [b.split("```", 1)[0] for b in doc.split("```python\n")[1:]]
    assert len(blocks) == 7  # the section, the class header and its five methods
    for block in blocks:
        assert block in source, block
