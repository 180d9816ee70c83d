"""The failure timing of docs/VERDICT.md: the pre-registered close-pair and cascade rules on constructed
traces (netsim.analysis.failure_timing), the plant trace's new columns (the AP's interference, power and
position), and the whole path on a tiny run where plants fail: netsim.analysis.paper.verdict timing's commands,
netsim.studies.rerun's exact re-run of those episodes, and timing-table's counts."""

from __future__ import annotations

import math
import shlex

import numpy as np
import pyarrow.parquet as pq
import pytest

from netsim.analysis import failure_timing
from netsim.analysis.paper import verdict
from netsim.cli import main
from netsim.core.errors import UserError
from netsim.physics.control import ControlParams
from netsim.studies import rerun

RULES = {"close_pair_m": 2.0, "cascade_frames": 100, "window_frames": 100}


def _matrices(f1=150, f2=200, distance=1.5, rise=2.0, T=300, N=3):
    """Subnet 0 fails at f1, subnet 1 at f2 (theta beyond 20°), subnet 2 never; AP 1 at ``distance`` m
    from AP 0 from frame f2 on (5 m before); subnet 1's interference ``rise`` x higher after f1."""
    theta = np.zeros((T, N))
    theta[f1:, 0] = theta[f2:, 1] = math.radians(25)
    ap = np.zeros((T, N, 2))
    ap[:, 1, 0] = 5.0
    ap[f2:, 1, 0] = distance
    ap[:, 2, 1] = 10.0
    interference = np.full((T, N), 1e-12)
    interference[f1:, 1] *= rise
    power = np.full((T, N), 1e-3)
    return {"x": np.zeros((T, N)), "theta": theta, "interference_w": interference, "power_w": power, "ap": ap}


def _row(**kw):
    return failure_timing.episode_row(_matrices(**kw), ControlParams(), 2.0, 100, 100)


def test_close_pair_and_cascade_follow_the_preregistered_rules():
    r = _row()
    assert (r["first_subnet"], r["first_frame"], r["second_subnet"], r["second_frame"]) == (0, 150, 1, 200)
    assert r["n_failed"] == 2 and r["gaps_frames"] == "50" and r["distance_m"] == pytest.approx(1.5)
    # window before the first failure: frames 50..149 at 1e-12; before the second: 100..149 at 1e-12, 150..199 at 2e-12
    assert r["interference_before_first_w"] == pytest.approx(1e-12)
    assert r["interference_before_second_w"] == pytest.approx(1.5e-12)
    assert r["interference_rose"] and not r["power_rose"] and r["close_pair"] and r["cascade"]
    assert not _row(distance=2.5)["close_pair"] and _row(distance=2.0)["close_pair"]  # within 2 m
    assert not _row(f2=251)["cascade"] and _row(f2=250)["cascade"]  # within 100 frames
    flat = _row(rise=1.0)
    assert not flat["interference_rose"] and not flat["cascade"] and flat["close_pair"]
    with pytest.raises(ValueError, match="needs two"):
        _row(f2=400)  # subnet 1 never fails within the 300 frames


def test_counts_tally_the_rows():
    rows = [{"protocol": "p", "episode": e, **_row(**kw)} for e, kw in enumerate([{}, {"distance": 3}, {"rise": 1}])]
    c = failure_timing.counts(rows, multi=5)
    assert (c["multi_failure_episodes"], c["traced"], c["close_pair"], c["cascade"]) == (5, 3, 2, 2)
    assert (c["both"], c["neither"], c["interference_rose"], c["power_rose"]) == (1, 0, 2, 0)
    assert c["median_gap_frames"] == 50


TINY = """\
name: tiny
seed: 6200
episodes: 4
frames: 200
batch: 4
protocols: [sisa, cadic]
deployment: {n_subnets: 5}
radio: {p_max_dbm: -10}
control: {fail_angle_deg: 3}
"""


def test_the_plant_trace_records_the_aps_power_interference_and_position(tmp_path):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    out = tmp_path / "run"
    args = ["run", str(scenario), "--trace", "--set", "trace.lanes=[1]", "--set", "trace.kinds=[UL_DATA]"]
    assert main([*args, "--set", "frames=40", "--quiet", "--no-figures", "--workers", "1", "--out", str(out)]) == 0
    pt = pq.read_table(out / "plant_trace.parquet").to_pylist()
    msgs = pq.read_table(out / "trace.parquet").to_pylist()
    tx = {(r["protocol"], r["frame"], r["subnet"]): r["power_dbm"] for r in msgs if r["event"] == "tx"}
    assert tx
    for key, dbm in tx.items():  # the allocation's power is the UL's (sisa, cadic: the GRANT's)
        (row,) = [r for r in pt if (r["protocol"], r["frame"], r["subnet"]) == key]
        assert 10 * math.log10(row["power_w"] * 1e3) == pytest.approx(dbm, abs=1e-9)
    assert all(r["interference_w"] >= 0 and 0 <= r["ap_x"] and 0 <= r["ap_y"] for r in pt)
    assert any(r["interference_w"] > 0 for r in pt)  # 0 only where no other UL shares a held block
    alone = tmp_path / "alone"
    args = ["run", str(scenario), "--trace", "--set", "deployment.n_subnets=1", "--set", "frames=20"]
    assert main([*args, "--quiet", "--no-figures", "--workers", "1", "--out", str(alone)]) == 0
    assert {r["interference_w"] for r in pq.read_table(alone / "plant_trace.parquet").to_pylist()} == {0.0}


def test_timing_reruns_exactly_the_multi_failure_episodes_and_counts_them(tmp_path, capsys, isolated):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    plan = dict(verdict.load_plan(), arms={"sisa": {"protocol": "sisa"}, "cadic": {"protocol": "cadic"}})
    point = next(p for p in verdict.points(plan) if p.headline and p.profile == "paper" and p.transport == "ideal")
    runs = tmp_path / "runs"
    run = runs / point.id
    assert main(["run", str(scenario), "--quiet", "--no-figures", "--workers", "1", "--out", str(run)]) == 0
    plants = pq.read_table(run / "plants.parquet").to_pydict()
    multi = {p: failure_timing.multi_failure_episodes(plants, p) for p in ("sisa", "cadic")}
    assert multi["sisa"] and multi["cadic"]  # the constructed run has episodes with several failures
    capsys.readouterr()
    assert verdict.main(["timing", str(runs), "--plan", str(_plan_file(tmp_path, plan))]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2
    for line in lines:
        argv = shlex.split(line)
        assert argv[:3] == ["python", "-m", "netsim.studies.rerun"]
        assert [argv[i + 1] for i, a in enumerate(argv) if a == "--plugin"] == list(verdict.PLUGINS)
        assert rerun.main(argv[3:]) == 0
    written = verdict.build_timing(plan, runs, tmp_path / "out")
    assert written == {"timing": len(multi["sisa"]) + len(multi["cadic"]), "timing_counts": 2}
    rows = _csv(tmp_path / "out" / "timing.csv")
    keyed = list(zip(plants["protocol"], plants["episode"], plants["failed"]))
    failed = {(p, e): sum(f for q, x, f in keyed if (q, x) == (p, e)) for p in multi for e in multi[p]}
    for r in rows:  # the failures read from the re-run's trace are the run's failed plants
        assert int(r["n_failed"]) == failed[(r["protocol"], int(r["episode"]))]
        assert int(r["second_frame"]) >= int(r["first_frame"]) >= 0
    counts = {r["arm"]: r for r in _csv(tmp_path / "out" / "timing_counts.csv")}
    for arm in ("sisa", "cadic"):
        mine = [r for r in rows if r["arm"] == arm]
        assert int(counts[arm]["traced"]) == int(counts[arm]["multi_failure_episodes"]) == len(multi[arm])
        assert int(counts[arm]["close_pair"]) == sum(r["close_pair"] == "True" for r in mine)
        assert int(counts[arm]["cascade"]) == sum(r["cascade"] == "True" for r in mine)


def test_a_rerun_that_differs_from_the_run_is_refused(tmp_path):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    run = tmp_path / "run"
    args = ["run", str(scenario), "--set", "frames=30", "--quiet", "--no-figures", "--workers", "1"]
    assert main([*args, "--out", str(run)]) == 0
    yaml_path = run / "scenario.yaml"
    yaml_path.write_text(yaml_path.read_text().replace("fail_angle_deg: 3.0", "fail_angle_deg: 50.0"))
    with pytest.raises(UserError, match="other numbers"):
        rerun.rerun(run, ["sisa"], [0, 2])
    with pytest.raises(UserError, match="--episodes: episode 9"):
        rerun.rerun(run, ["sisa"], [9])


def test_a_rerun_loads_the_given_plugin_files_instead_of_those_of_run_json(tmp_path, isolated):
    import json

    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    run = tmp_path / "run"
    args = ["run", str(scenario), "--set", "frames=30", "--quiet", "--no-figures", "--workers", "1"]
    assert main([*args, "--out", str(run)]) == 0
    info = json.loads((run / "run.json").read_text())
    info["plugins"] = {"files": [str(tmp_path / "moved" / "arms.py")]}  # the checkout that ran is gone
    (run / "run.json").write_text(json.dumps(info))
    with pytest.raises(UserError, match="moved"):
        rerun.rerun(run, ["sisa"], [0, 2])
    assert rerun.rerun(run, ["sisa"], [0, 2], plugin_files=[])["plants"].num_rows == 2 * 5


def _plan_file(tmp_path, plan):
    import yaml

    p = tmp_path / "plan.yaml"
    p.write_text(yaml.safe_dump(plan))
    return p


def _csv(path):
    import csv

    with open(path) as fh:
        return list(csv.DictReader(fh))
