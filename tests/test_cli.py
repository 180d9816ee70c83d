"""The netsim command: runs, result files, trace inspection, determinism and bad input."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from netsim.cli import main
from netsim.studies import runner

SMALL = """\
name: small
episodes: 6
frames: 40
batch: 4
protocols: [ideal, fp, random]
deployment: {n_subnets: 4}
"""


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(SMALL)
    return p


def _sorted_rows(path: Path) -> list[dict]:
    t = pq.read_table(path)
    return sorted(t.to_pylist(), key=lambda r: (r["protocol"], r["episode"], r["subnet"]))


def test_run_writes_the_run_directory(scenario, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--workers", "1", "--trace", "--quiet"]) == 0
    printed = capsys.readouterr().out
    for word in ("ideal", "fp", "random", "99.9%", "UL PER", "Sensing"):
        assert word.lower() in printed.lower()
    for name in ("scenario.yaml", "run.json", "plants.parquet", "costs.parquet", "trace.parquet", "summary.md"):
        assert (out / name).is_file(), name
    plants = pq.read_table(out / "plants.parquet")
    assert plants.num_rows == 3 * 6 * 4
    assert set(plants.column_names) == {
        "protocol",
        "episode",
        "subnet",
        "plant_type",
        "cost",
        "ul_attempts",
        "ul_failures",
        "dl_attempts",
        "dl_failures",
        "failed",
        "tx_frames",
        "held_samples",
        "device",
    }
    costs = pq.read_table(out / "costs.parquet")
    assert set(costs.column_names) == {"protocol", "episode", "kind", "count", "bits", "delivered", "lost"} | {
        "delay_us_mean",
        "delay_us_max",
        "airtime_us",
        "values",
        "gain_age_frames_mean",
        "gain_age_frames_max",
    }
    # FP sends every UL on all three sub-bands: usage counts three per attempt
    usage = pq.read_table(out / "usage.parquet").to_pylist()
    fp_attempts = sum(r["ul_attempts"] for r in plants.to_pylist() if r["protocol"] == "fp")
    assert sum(r["ul_tx"] for r in usage if r["protocol"] == "fp") == 3 * fp_attempts
    # per-frame plant rows of the traced lane 0: their mean cost is the finite-horizon cost
    ptrace = pq.read_table(out / "plant_trace.parquet").to_pylist()
    assert len(ptrace) == 3 * 40 * 4
    for row in plants.to_pylist():
        if row["episode"] == 0:
            costs_0 = [r["cost"] for r in ptrace if r["protocol"] == row["protocol"] and r["subnet"] == row["subnet"]]
            assert abs(sum(costs_0) / 40 - row["cost"]) < 1e-9 * max(1.0, row["cost"])
    assert (
        main(
            [
                "trace",
                str(out),
                "--lane",
                "0",
                "--subnet",
                "1",
                "--kind",
                "UL_DATA",
                "--frames",
                "0:3",
                "--format",
                "csv",
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("protocol,tick")
    assert len(lines) > 1 and all(",UL_DATA," in line for line in lines[1:])
    assert main(["report", str(out), "--format", "markdown"]) == 0
    assert "|" in capsys.readouterr().out


def test_same_numbers_for_any_batch_size(scenario, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert (
        main(["run", str(scenario), "--out", str(a), "--batch", "1", "--workers", "1", "--quiet", "--no-figures"]) == 0
    )
    assert (
        main(["run", str(scenario), "--out", str(b), "--batch", "16", "--workers", "1", "--quiet", "--no-figures"]) == 0
    )
    assert _sorted_rows(a / "plants.parquet") == _sorted_rows(b / "plants.parquet")


def test_interrupted_run_leaves_no_result_and_resumes(scenario, tmp_path, monkeypatch):
    out = tmp_path / "run"
    real = runner.run_batch
    calls = {"n": 0}

    def flaky(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(runner, "run_batch", flaky)
    assert main(["run", str(scenario), "--out", str(out), "--workers", "1", "--quiet"]) == 130
    assert not (out / "plants.parquet").exists()
    parts = sorted(p.name for p in (out / "parts").iterdir())
    assert parts == ["episodes-0000000-0000003"]
    monkeypatch.setattr(runner, "run_batch", real)
    assert main(["run", str(scenario), "--out", str(out), "--workers", "1", "--quiet", "--no-figures"]) == 0
    full = tmp_path / "full"
    assert main(["run", str(scenario), "--out", str(full), "--workers", "1", "--quiet", "--no-figures"]) == 0
    assert _sorted_rows(out / "plants.parquet") == _sorted_rows(full / "plants.parquet")


BAD = {
    "malformed": ("episodes: [1, 2\n", "malformed YAML"),
    "unknown key": ("episodez: 3\n", "episodez"),
    "unknown nested key": ("radio: {n_subband: 3}\n", "radio.n_subband"),
    "unknown protocol": ("protocols: [fp, magic]\n", "magic"),
    "wrong type": ("frames: many\n", "frames"),
    "zero count": ("episodes: 0\n", "episodes"),
    "negative count": ("deployment: {n_subnets: -3}\n", "deployment.n_subnets"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_gives_one_line_naming_the_field(case, tmp_path, capsys):
    text, needle = BAD[case]
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_missing_file_and_bad_flags(tmp_path, scenario, capsys):
    assert main(["run", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["run", str(scenario), "--episodes", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--episodes" in err[0]


def test_unwritable_output_directory(scenario, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", str(scenario), "--out", str(blocker / "sub"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]


def test_set_overrides_and_validate_prints_resolved(scenario, capsys):
    assert main(["validate", str(scenario), "--set", "protocol.cadic.k0=0.3", "--set", "radio.ul_bytes=32"]) == 0
    out = capsys.readouterr().out
    assert "k0: 0.3" in out and "ul_bytes: 32" in out


def test_no_traceback_from_the_installed_command(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("episodes: -1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "netsim.cli", "validate", str(p)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


# --- no traceback for any input (issue #12 item 3) -------------------------------------------


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def _exit_code(argv) -> int:
    """main's return code, or argparse's exit code."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


FILES = {
    "binary": (bytes(range(256)) * 4, "not a text file"),
    "empty": (b"", "empty"),
    "blank": (b"\n  \n", "empty"),
    "only comments": (b"# nothing here\n", "no keys"),
    "a list": (b"- 1\n- 2\n", "mapping"),
    "non-string key": (b"1: 2\n", "not a name"),
    "NUL byte": (b"name: a\x00b\n", "malformed YAML"),
}


@pytest.mark.parametrize("verb", ["validate", "run"])
@pytest.mark.parametrize("value", ["float16", "float32 --set channel.dtype=float64"])
def test_a_bad_arithmetic_gives_one_line_naming_the_key(verb, value, scenario, tmp_path, capsys):
    out = tmp_path / "run"
    argv = [verb, str(scenario), "--set", f"radio.arithmetic={value}"]
    argv = " ".join(argv).split() + (["--out", str(out), "--quiet"] if verb == "run" else [])
    assert _exit_code(argv) == 2
    assert "radio.arithmetic" in _one_error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("verb", ["validate", "run"])
@pytest.mark.parametrize("case", sorted(FILES))
def test_a_bad_file_gives_one_line_naming_it(case, verb, tmp_path, capsys):
    content, needle = FILES[case]
    p = tmp_path / "bad.yaml"
    p.write_bytes(content)
    out = tmp_path / "run"
    assert _exit_code([verb, str(p)] + (["--out", str(out), "--quiet"] if verb == "run" else [])) == 2
    line = _one_error_line(capsys)
    assert str(p) in line and needle in line, line
    assert not out.exists()


def test_a_directory_as_scenario(tmp_path, capsys):
    assert main(["validate", str(tmp_path)]) == 2
    assert "is a directory" in _one_error_line(capsys)


def test_a_bad_set_file_names_it(scenario, tmp_path, capsys):
    p = tmp_path / "best.yaml"
    p.write_bytes(b"\xff\xfe\x00")
    assert main(["validate", str(scenario), "--set-file", str(p)]) == 2
    assert str(p) in _one_error_line(capsys)


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--seed", "-1"], "--seed"),
        (["--protocols", ""], "--protocols"),
        (["--protocols", " , "], "--protocols"),
        (["--batch", "x"], "--batch"),
    ],
)
def test_bad_run_flags(argv, flag, scenario, tmp_path, capsys):
    out = tmp_path / "run"
    for verb in ("validate", "run"):
        extra = ["--out", str(out)] if verb == "run" else []
        assert _exit_code([verb, str(scenario), *argv, *extra]) == 2
        assert flag in _one_error_line(capsys)
    assert not out.exists()


def test_bad_executor_leaves_no_run_directory(scenario, tmp_path, capsys):
    out = tmp_path / "run"
    assert _exit_code(["run", str(scenario), "--out", str(out), "--executor", "slurm"]) == 2
    assert "--executor" in _one_error_line(capsys)
    assert not out.exists()


def test_a_run_that_fails_before_its_first_batch_leaves_nothing(scenario, tmp_path, monkeypatch, capsys):
    def broken(*args, **kw):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(runner, "run_batch", broken)
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--workers", "1", "--quiet"]) == 1
    assert "RuntimeError: disk on fire" in _one_error_line(capsys)
    assert not out.exists()


def test_too_big_for_memory_is_refused_by_validate_and_run(tmp_path, capsys):
    p = tmp_path / "big.yaml"
    p.write_text("deployment: {n_subnets: 100000}\n")
    out = tmp_path / "run"
    assert main(["validate", str(p)]) == 2
    line = _one_error_line(capsys)
    assert "n_subnets" in line and "TiB" in line and "available" in line and "--force" in line
    assert main(["run", str(p), "--out", str(out)]) == 2
    assert "n_subnets" in _one_error_line(capsys)
    assert not out.exists()
    assert main(["validate", str(p), "--force"]) == 0
    assert "n_subnets: 100000" in capsys.readouterr().out


def test_internal_errors_are_one_line_unless_debug(scenario, monkeypatch, capsys):
    from netsim.scenario import config

    def broken(*args, **kw):
        raise ZeroDivisionError("deep\ninside")

    monkeypatch.setattr(config, "load", broken)
    assert main(["validate", str(scenario)]) == 1
    line = _one_error_line(capsys)
    assert line.startswith("netsim: internal error: ZeroDivisionError: deep inside") and "--debug" in line
    for argv in (["--debug", "validate", str(scenario)], ["validate", str(scenario), "--debug"]):
        with pytest.raises(ZeroDivisionError):
            main(argv)


def test_version(capsys):
    import importlib.metadata as md

    assert _exit_code(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"netsim {md.version('netsim')}"


def test_every_verb_is_one_module_of_the_command_table():
    """netsim/commands/VERB.py for every verb, each in COMMANDS, each parser running its module's run."""
    import argparse

    from netsim import commands
    from netsim.cli import build_parser

    files = {p.stem for p in Path(commands.__file__).parent.glob("*.py")} - {"__init__", "common"}
    assert files == set(commands.COMMANDS)
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert list(sub.choices) == list(commands.COMMANDS)
    for verb, parser in sub.choices.items():
        module = commands.COMMANDS[verb]
        assert module.__name__ == f"netsim.commands.{verb}"
        assert parser.get_default("fn") is module.run and module.HELP


def test_a_new_verb_is_one_module_and_no_other_edit(tmp_path):
    """A module dropped into a copy of netsim/commands is a verb of that copy's `netsim --help`, in its ORDER."""
    import functools
    import shutil

    from netsim import commands

    package = Path(commands.__file__).parents[1]
    shutil.copytree(package, tmp_path / "netsim", ignore=shutil.ignore_patterns("__pycache__"), symlinks=True)
    (tmp_path / "netsim" / "commands" / "hello.py").write_text(
        'HELP = "say hello to the new verb"\nORDER = 15\n\n\n'
        "def add_arguments(parser):\n    parser.add_argument('--name', default='world')\n\n\n"
        "def run(args):\n    print(f'hello {args.name}')\n    return 0\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    run = functools.partial(subprocess.run, capture_output=True, text=True, env=env, cwd=tmp_path)
    r = run([sys.executable, "-m", "netsim.cli", "--help"])
    assert r.returncode == 0, r.stderr
    verbs = [line.split()[0] for line in r.stdout.splitlines() if line[:4] == "    " and line[4:5] != " "]
    assert "say hello to the new verb" in r.stdout and verbs[:3] == ["validate", "hello", "run"], r.stdout
    r = run([sys.executable, "-m", "netsim.cli", "hello", "--name", "you"])
    assert r.returncode == 0 and r.stdout == "hello you\n", r.stderr
    assert "hello" not in commands.COMMANDS  # the checkout's table is untouched


def test_a_missing_verb_module_is_an_error_not_a_missing_verb():
    code = "import sys; sys.modules['netsim.commands.sweep'] = None; import netsim.cli"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode != 0 and "ModuleNotFoundError" in r.stderr and "netsim.commands.sweep" in r.stderr


HEAVY = ("numpy", "scipy", "matplotlib", "optuna", "pyarrow", "control", "pandas", "pydantic", "simpy", "dask")


def test_help_imports_nothing_heavy_and_takes_under_a_second_of_cpu():
    """`netsim --help` and every `netsim VERB --help` load none of the simulator's dependencies."""
    import resource

    from netsim import commands

    code = (
        "import contextlib, io, sys\n"
        "from netsim.cli import main\n"
        f"for argv in [['--help'], *[[verb, '--help'] for verb in {list(commands.COMMANDS)!r}]]:\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main(argv)\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]", r.stdout
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run([sys.executable, "-m", "netsim.cli", "--help"], capture_output=True, text=True, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    assert "VERB" in r.stdout and cpu < 1.0, cpu


SCHEMA_CASES = {  # validated by the schema (helper A's part of issue #12)
    "unknown mobility": ("deployment: {mobility: levy}\n", "deployment.mobility", "rrwp"),
    "unknown fading": ("channel: {fading: foo}\n", "channel.fading", "rayleigh_ar1"),
    "decreasing interval": ("deployment: {waypoint_range_m: [28, 2]}\n", "waypoint_range_m", ""),
    "unknown trace kind": ("trace: {kinds: [UL_DAT]}\n", "trace.kinds", "UL_DATA"),
    "trace lane outside the episodes": ("episodes: 4\ntrace: {lanes: [7]}\n", "trace.lanes", ""),
    "negative seed": ("seed: -1\n", "seed", ""),
    "separation that cannot fit": ("deployment: {min_ap_distance_m: 12}\n", "deployment.min_ap_distance_m", ""),
}


@pytest.mark.parametrize("case", sorted(SCHEMA_CASES))
def test_schema_cases_give_one_line(case, tmp_path, capsys):
    text, field, known = SCHEMA_CASES[case]
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    out = tmp_path / "run"
    for argv in (["validate", str(p)], ["run", str(p), "--out", str(out), "--quiet", "--workers", "1"]):
        assert main(argv) == 2
        line = _one_error_line(capsys)
        assert field in line and known in line, line
    assert not out.exists()


# --- report and trace ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def traced_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("traced")
    (d / "s.yaml").write_text(
        "name: t\nepisodes: 2\nframes: 20\nbatch: 2\nprotocols: [fp, sisa]\ndeployment: {n_subnets: 4}\n"
    )
    assert (
        main(
            ["run", str(d / "s.yaml"), "--out", str(d / "run"), "--workers", "1", "--trace", "--quiet", "--no-figures"]
        )
        == 0
    )
    return d / "run"


def test_report_json_and_csv_keep_full_precision(traced_run, capsys):
    import csv
    import io
    import json

    from netsim.analysis import tables

    capsys.readouterr()
    mean = {r["protocol"]: r["mean"] for r in tables.control_table(tables.load_run(traced_run))}
    assert main(["report", str(traced_run), "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"control", "overhead"}
    assert {r["protocol"]: r["mean"] for r in data["control"]} == mean
    assert main(["report", str(traced_run), "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert {r["table"] for r in rows} == {"control", "overhead"} and len(rows) == 4
    assert {r["protocol"]: float(r["mean"]) for r in rows if r["table"] == "control"} == mean
    assert main(["report", str(traced_run), "--format", "csv", "--table", "overhead"]) == 0
    printed = capsys.readouterr().out
    assert printed == (traced_run / "overhead.csv").read_text()
    sisa = [r for r in csv.DictReader(io.StringIO(printed)) if r["protocol"] == "sisa"][0]
    assert float(sisa["signalling_per_period"]) > 0 and "table" not in sisa
    control = list(csv.DictReader(io.StringIO((traced_run / "control.csv").read_text())))
    assert {r["protocol"]: float(r["mean"]) for r in control} == mean


def test_trace_kind_is_case_insensitive_and_checked(traced_run, capsys):
    capsys.readouterr()
    assert main(["trace", str(traced_run), "--kind", "ul_data", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) > 1 and all(",UL_DATA," in line for line in lines[1:])
    assert main(["trace", str(traced_run), "--kind", "UL_DAT"]) == 2
    line = _one_error_line(capsys)
    assert "--kind" in line and "UL_DATA" in line and "DL_CONTROL" in line


def test_trace_filters_that_match_nothing_say_so(traced_run, capsys):
    capsys.readouterr()
    assert main(["trace", str(traced_run), "--subnet", "99", "--format", "csv"]) == 0
    captured = capsys.readouterr()
    assert (
        captured.out.strip()
        == "protocol,tick,frame,lane,event,kind,msg_id,src,dst,subnet,subbands,bits,power_dbm,sinr_db,ok"
    )
    assert "--subnet 99" in captured.err and "nothing" in captured.err
    assert main(["trace", str(traced_run), "--protocol", "fp", "--kind", "CHANNEL_REPORT"]) == 0
    err = capsys.readouterr().err
    assert "--kind CHANNEL_REPORT" in err and "--protocol fp" in err  # FP sends no channel report
    assert main(["trace", str(traced_run), "--lane", "1"]) == 2
    line = _one_error_line(capsys)
    assert "--lane 1" in line and "traced lanes: 0" in line
    assert main(["trace", str(traced_run), "--protocol", "cadic"]) == 2
    assert "fp, sisa" in _one_error_line(capsys)


def test_the_other_verbs_refuse_bad_input_before_writing(scenario, tmp_path, capsys):
    big = tmp_path / "big.yaml"
    big.write_text("deployment: {n_subnets: 100000}\n")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    out = tmp_path / "out"
    cases = [
        (["tune", str(big), "--trials", "1", "--episodes", "1", "--out", str(out)], "n_subnets"),
        (["tune", str(scenario), "--seed", "-1", "--out", str(out)], "--seed"),
        (["tune", str(empty), "--out", str(out)], "empty"),
        (["ablate", str(scenario), str(empty), "--out", str(out)], "empty"),
        (["ablate", str(scenario), str(big), "--protocols", ",", "--out", str(out)], "--protocols"),
        (["reproduce", "--scenarios", str(tmp_path / "nowhere"), "--out", str(out)], "--scenarios"),
        (["report", str(scenario)], "not a finished run"),
        (["trace", str(tmp_path / "nowhere")], "no such run directory"),
    ]
    for argv, needle in cases:
        assert _exit_code(argv) == 2, argv
        assert needle in _one_error_line(capsys), argv
        assert not out.exists(), argv


def test_trace_advice_when_the_run_has_no_trace(tmp_path, capsys):
    p = tmp_path / "s.yaml"
    p.write_text("episodes: 2\nframes: 5\nbatch: 2\nprotocols: [fp]\ndeployment: {n_subnets: 3}\n")
    out = tmp_path / "run"
    assert main(["run", str(p), "--out", str(out), "--workers", "1", "--quiet", "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["trace", str(out)]) == 2
    assert "run with --trace" in _one_error_line(capsys)
    # lanes outside the episodes never get this far: the scenario refuses them
    assert main(["run", str(p), "--out", str(tmp_path / "bad"), "--quiet", "--set", "trace.lanes=[7]"]) == 2
    assert "trace.lanes" in _one_error_line(capsys) and not (tmp_path / "bad").exists()
