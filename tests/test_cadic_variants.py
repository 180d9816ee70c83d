"""netsim/protocols/variants/cadic_variants.py: CADIC under other names and sections in one run equals, bit for bit,
runs of ``cadic`` with each variant's section, because the variants draw ``cadic``'s streams."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest

from netsim.cli import main

ROOT = Path(__file__).parents[1]
SCENARIO = ROOT / "scenarios" / "paper-n15.yaml"
VARIANTS = ROOT / "netsim" / "protocols" / "variants" / "cadic_variants.py"
TINY = ["--episodes", "4", "--batch", "2", "--set", "frames=60", "--set", "deployment.n_subnets=5", "--quiet"]
TINY += ["--no-figures"]


def costs(run: Path, protocol: str) -> dict[str, list]:
    """Every column of ``protocol``'s plant rows but the protocol's name, in the file's order."""
    table = pq.read_table(run / "plants.parquet").to_pydict()
    keep = [i for i, p in enumerate(table["protocol"]) if p == protocol]
    assert keep, protocol
    return {k: [v[i] for i in keep] for k, v in table.items() if k != "protocol"}


def test_variants_equal_cadic_with_their_section(tmp_path, isolated):
    sets = {"cadic_ack": ["chi=predicted_ack"], "cadic_rt": ["chi=true", "k0=0.2", "k1=30"]}
    one = tmp_path / "variants"
    args = ["run", str(SCENARIO), "--plugin", str(VARIANTS), "--protocols", "sisa,cadic,cadic_ack,cadic_rt"]
    args += [f"--set=protocol.{name}.{kv}" for name, kvs in sets.items() for kv in kvs]
    assert main([*args, *TINY, "--out", str(one)]) == 0
    for name, kvs in sets.items():
        alone = tmp_path / name
        single = ["run", str(SCENARIO), "--protocols", "cadic", *[f"--set=protocol.cadic.{kv}" for kv in kvs]]
        assert main([*single, *TINY, "--out", str(alone)]) == 0
        assert costs(one, name) == costs(alone, "cadic"), name
    assert costs(one, "cadic_ack") != costs(one, "cadic")  # the sections do change the result


def test_estimator_summary_counts_what_the_runs_hold(tmp_path, isolated):
    """netsim/analysis/paper/estimators.py: each cell's failure fraction and its paired difference to SISA
    are those of the run's plants; the table, its figure and the CCDF are written."""
    import numpy as np

    from netsim.analysis.paper import estimators

    run = tmp_path / "paper"
    args = ["run", str(SCENARIO), "--plugin", str(VARIANTS), "--protocols", "sisa,cadic,cadic_ack"]
    args += ["--set=protocol.cadic_ack.chi=predicted_ack", "--set=radio.p_max_dbm=-10"]  # weak links: failures
    assert main([*args, *TINY, "--out", str(run)]) == 0
    item = estimators.build({"paper": run}, tmp_path / "out", n_resamples=50)
    rows = {r["protocol"]: r for r in estimators.summary_rows({"paper": estimators.tables.load_run(run)}, 50)}
    assert [c[3] for c in estimators.CELLS if c[0] == "paper" and c[3] in rows] == ["cadic", "cadic_ack"]
    plants = pq.read_table(run / "plants.parquet").to_pydict()
    failed = {p: np.mean([f for f, q in zip(plants["failed"], plants["protocol"]) if q == p]) for p in rows}
    for p, row in rows.items():
        assert row["failed_frac"] == pytest.approx(failed[p])
        if p != "sisa":
            assert row["d_failed"] == pytest.approx(failed[p] - failed["sisa"])
    assert {"summary.csv", "summary.md", "failures.png", "cost_ccdf_paper.png"} <= set(item.files)
