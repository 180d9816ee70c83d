"""Paper scale: identical results for any batch size, worker count or Dask cluster; resume after SIGKILL."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from netsim.cli import main

SCENARIO = """\
name: scale
episodes: 14
frames: 25
batch: 4
protocols: [ideal, fp, random, seq_greedy, sisa, sisa_pc, cadic, cadic_m]
deployment: {n_subnets: 5}
"""


def _rows(out: Path) -> list[tuple]:
    t = pq.read_table(out / "plants.parquet")
    return sorted(tuple(r.values()) for r in t.to_pylist())


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("scale") / "scale.yaml"
    p.write_text(SCENARIO)
    return p


@pytest.fixture(scope="module")
def reference(scenario, tmp_path_factory) -> list[tuple]:
    out = tmp_path_factory.mktemp("ref") / "run"
    assert (
        main(["run", str(scenario), "--out", str(out), "--batch", "64", "--workers", "1", "--quiet", "--no-figures"])
        == 0
    )
    return _rows(out)


@pytest.mark.parametrize(
    "flags",
    [["--batch", "1", "--workers", "1"], ["--batch", "7", "--workers", "1"], ["--batch", "4", "--workers", "2"]],
)
def test_identical_plants_for_any_split(scenario, reference, tmp_path, flags):
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--quiet", "--no-figures", *flags]) == 0
    assert _rows(out) == reference


def test_dask_cluster_gives_the_local_numbers(scenario, reference, dask_cluster, tmp_path):
    address = dask_cluster.scheduler_address.replace("tcp://", "dask://")
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--executor", address, "--quiet", "--no-figures"]) == 0
    assert _rows(out) == reference


def test_sigkill_then_resume_gives_the_uninterrupted_result(scenario, reference, tmp_path):
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "netsim.cli",
        "run",
        str(scenario),
        "--out",
        str(out),
        "--batch",
        "1",
        "--workers",
        "1",
        "--quiet",
        "--no-figures",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parts = out / "parts"
    deadline = time.time() + 120
    while time.time() < deadline:
        done = [p for p in parts.glob("episodes-*") if ".tmp" not in p.name] if parts.exists() else []
        if len(done) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "plants.parquet").exists(), "the run finished before it could be killed"
    assert main(["run", str(scenario), "--out", str(out), "--quiet", "--workers", "1", "--no-figures"]) == 0
    import json

    info = json.loads((out / "run.json").read_text())
    assert info["episodes_resumed"] >= 3
    assert _rows(out) == reference


TRANSPORTS = """\
name: scale-transports
episodes: 9
frames: 40
batch: 4
protocols: [seq_greedy, sisa, cadic]
deployment: {n_subnets: 5}
signalling:
  transport: backhaul
  backhaul: {topology: tree, fanout: 2, latency_us: 700, loss: 0.2}
  kinds: {ALLOCATION: air}
  ref_detection_db: 3.0
"""


def _tables(out: Path) -> dict:
    """plants and costs (transport columns included) as sorted rows; NaN delays made comparable."""
    rows = {}
    for name in ("plants", "costs"):
        t = pq.read_table(out / f"{name}.parquet").to_pylist()
        rows[name] = sorted(tuple("nan" if v != v else v for v in r.values()) for r in t)
    return rows


@pytest.fixture(scope="module")
def transports(tmp_path_factory) -> tuple[Path, dict]:
    p = tmp_path_factory.mktemp("transports") / "transports.yaml"
    p.write_text(TRANSPORTS)
    out = tmp_path_factory.mktemp("transports-ref") / "run"
    assert main(["run", str(p), "--out", str(out), "--batch", "64", "--workers", "1", "--quiet", "--no-figures"]) == 0
    ref = _tables(out)
    lost = [r for r in ref["costs"] if r[2] in ("CHANNEL_REPORT", "ALLOCATION", "REF_SIGNAL")]
    at = pq.read_schema(out / "costs.parquet").names.index("lost")
    assert any(r[at] > 0 for r in lost if r[2] == "CHANNEL_REPORT"), "the backhaul loses reports"
    return p, ref


@pytest.mark.parametrize("flags", [["--batch", "1", "--workers", "1"], ["--batch", "4", "--workers", "2"]])
def test_every_transport_gives_the_same_numbers_for_any_split(transports, tmp_path, flags):
    scenario, reference = transports
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--quiet", "--no-figures", *flags]) == 0
    assert _tables(out) == reference


def test_every_transport_gives_the_local_numbers_on_dask(transports, dask_cluster, tmp_path):
    scenario, reference = transports
    out = tmp_path / "run"
    address = dask_cluster.scheduler_address.replace("tcp://", "dask://")
    assert main(["run", str(scenario), "--out", str(out), "--executor", address, "--quiet", "--no-figures"]) == 0
    assert _tables(out) == reference
