"""A run directory recorded under an older schema is still reported by today's code."""

from __future__ import annotations

import yaml

import netsim
from netsim.analysis.verbs.report import report_rows
from netsim.core import results


def test_a_run_with_the_old_sparse_keys_is_reported(tmp_path):
    run = netsim.run(
        {"frames": 5, "episodes": 1, "batch": 1, "protocols": ["cadic", "sisa"], "deployment": {"n_subnets": 3}},
        out=tmp_path / "run",
    )
    path = run.path / results.SCENARIO_YAML
    data = yaml.safe_load(path.read_text())
    sparse = data["channel"].pop("sparse")  # as the runs before channel.sparse recorded it
    data["radio"] |= {"interference_floor_db": "off", "neighbour_refresh_frames": sparse["refresh_frames"]}
    path.write_text(yaml.safe_dump(data))
    rows = report_rows(run.path)
    assert {r["protocol"] for r in rows["overhead"]} == {"cadic", "sisa"}
