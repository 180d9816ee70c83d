"""Today's numbers do not move: small runs of both profiles against outputs stored on f3283a8, and two
runs with several devices per subnetwork (M = 2 mini-slots with event-triggered traffic, M = 3
sub-bands) stored on c9b51c5 and made again on 2026-12-21 for the fix of the pairs' predictions
(tests/reference/make_reference.py).

tests/reference/make_reference.py made them (says when and on which code). Every integer column and
`failed` must be identical; costs may differ only by floating-point order (1e-9 relative).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from netsim.scenario import config
from netsim.studies import runner, tune

REFERENCE = Path(__file__).parent / "reference"
CASES = sorted(p.name for p in REFERENCE.iterdir() if (p / "case.yaml").is_file())
KEYS = {
    "plants": ["protocol", "episode", "subnet"],
    "costs": ["protocol", "episode", "kind"],
    "usage": ["protocol", "episode", "subband"],
}


def _sorted(table, keys):
    keys = [*keys, "device"] if "device" in table.column_names else keys  # several pairs per subnetwork
    return table.sort_by([(k, "ascending") for k in keys]).to_pydict()


def _assert_same(ref: dict, got: dict, where: str) -> None:
    assert set(ref) <= set(got), f"{where}: columns {sorted(set(ref) - set(got))} missing"
    for col, values in ref.items():
        if col == "cost":
            np.testing.assert_allclose(got[col], values, rtol=1e-9, atol=0, err_msg=f"{where}.{col}")
        else:
            np.testing.assert_array_equal(got[col], values, err_msg=f"{where}.{col} differs")  # NaN equals NaN


@pytest.mark.parametrize("case", CASES)
def test_run_gives_the_stored_numbers(case, tmp_path):
    sc = config.load(REFERENCE / case / "case.yaml")
    runner.run(sc, tmp_path / case, workers=1, progress=False)
    for table, keys in KEYS.items():
        ref = _sorted(pq.read_table(REFERENCE / case / f"{table}.parquet"), keys)
        if table == "costs":  # kinds added later count nothing in these runs
            got_t = pq.read_table(tmp_path / case / f"{table}.parquet")
            got_t = got_t.filter(np.isin(got_t["kind"].to_numpy(zero_copy_only=False), ref["kind"]))
            got = _sorted(got_t, keys)
        else:
            got = _sorted(pq.read_table(tmp_path / case / f"{table}.parquet"), keys)
        _assert_same(ref, got, f"{case}/{table}")


def test_tuner_lanes_give_the_stored_costs():
    trials = json.loads((REFERENCE / "tune_trials.json").read_text())
    sc = config.load(
        Path(__file__).parents[1] / "scenarios/paper-n15.yaml",
        {"deployment.n_subnets": 5, "frames": 150, "protocol.cadic.chi": "predicted"},
    )
    _, cost, failed = tune.evaluate_chunk(sc.model_dump(mode="json"), "cadic", [0, 1, 2], trials)
    ref = np.load(REFERENCE / "tune_lanes.npz")
    np.testing.assert_allclose(cost, ref["cost"], rtol=1e-9, atol=0)
    assert (failed == ref["failed"]).all()
