"""The netsim command: runs, result files, trace inspection, determinism and bad input."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from netsim import runner
from netsim.cli import main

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
    assert set(plants.column_names) == {"protocol", "episode", "subnet", "plant_type", "cost", "ul_attempts",
                                        "ul_failures", "dl_attempts", "dl_failures", "failed", "tx_frames"}
    costs = pq.read_table(out / "costs.parquet")
    assert set(costs.column_names) == {"protocol", "episode", "kind", "count", "bits"}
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
    assert main(["trace", str(out), "--lane", "0", "--subnet", "1", "--kind", "UL_DATA", "--frames", "0:3",
                 "--format", "csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("protocol,tick")
    assert len(lines) > 1 and all(",UL_DATA," in line for line in lines[1:])
    assert main(["report", str(out), "--format", "markdown"]) == 0
    assert "|" in capsys.readouterr().out


def test_same_numbers_for_any_batch_size(scenario, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", str(scenario), "--out", str(a), "--batch", "1", "--workers", "1", "--quiet"]) == 0
    assert main(["run", str(scenario), "--out", str(b), "--batch", "16", "--workers", "1", "--quiet"]) == 0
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
    assert main(["run", str(scenario), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    full = tmp_path / "full"
    assert main(["run", str(scenario), "--out", str(full), "--workers", "1", "--quiet"]) == 0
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
    proc = subprocess.run([sys.executable, "-m", "netsim.cli", "validate", str(p)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
