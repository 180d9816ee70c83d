"""netsim.analysis.paper.signalling_study: the tables of docs/SIGNALLING.md from a (tiny) air-transport sweep."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from netsim.analysis.paper import signalling_study
from netsim.cli import main

TINY = """\
name: tiny-air
seed: 3
episodes: 3
frames: 30
batch: 3
protocols: [sisa, cadic]
deployment: {n_subnets: 3}
signalling: {transport: air, air: {resource_blocks: 4, frequency_blocks: 2}}
"""


def test_tables_from_an_air_sweep(tmp_path: Path):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    runs = tmp_path / "runs"
    argv = ["sweep", str(scenario), "--grid", "protocol.sisa.period_frames=5,10", "--out", str(runs / "air-tiny")]
    assert main([*argv, "--workers", "1", "--quiet"]) == 0
    out = tmp_path / "tables"
    signalling_study.main(runs, out)
    paired = list(csv.DictReader(open(out / "air-tiny-paired.csv")))
    share = list(csv.DictReader(open(out / "air-tiny-share.csv")))
    assert (out / "air-tiny.csv").is_file() and len(paired) == 2  # one row per point: cadic - sisa
    for row in paired:
        point = runs / "air-tiny" / f"protocol.sisa.period_frames={row['protocol.sisa.period_frames']}"
        plants = pq.read_table(point / "plants.parquet").to_pydict()
        failed = {
            p: np.mean([f for f, q in zip(plants["failed"], plants["protocol"]) if q == p]) for p in ("cadic", "sisa")
        }
        assert float(row["diff_failed"]) == failed["cadic"] - failed["sisa"]
    sisa_all = [r for r in share if r["protocol"] == "sisa" and r["kind"] == "all"]
    assert len(sisa_all) == 2 and all(0 < float(r["share"]) <= 1 for r in sisa_all)
    # a shorter period sends more reports: a larger share of the pool
    by_period = {r["protocol.sisa.period_frames"]: float(r["share"]) for r in sisa_all}
    assert by_period["5"] > by_period["10"]
