"""netsim.analysis.paper.verdict: the pre-registered plan's points and commands, and the endpoint's paired
differences on synthetic plants tables and on two tiny real runs (pairing across run directories)."""

from __future__ import annotations

import shlex

import numpy as np
import pytest

from netsim.analysis.paper import verdict
from netsim.cli import main
from test_failure_timing import _csv

PLAN = verdict.load_plan()


def test_plan_has_the_registered_points_and_sizes():
    pts = verdict.points(PLAN)
    assert len(pts) == 2 * 6 * 2 * 2 == 48
    head = [p for p in pts if p.headline]
    assert {(p.profile, p.transport) for p in head} == {
        (prof, t) for prof in ("paper", "authors") for t in ("ideal", "backhaul-1ms", "air")
    }
    assert all(p.episodes == 9000 and p.n_subnets == 15 and p.min_ap_distance_m == 0 for p in head)
    assert all(p.episodes == 2000 for p in pts if not p.headline)
    assert len({p.id for p in pts}) == 48
    assert verdict.headline_family(PLAN) == 6 * 4
    # the evaluation seed is none of the tuning's
    assert PLAN["seed"] not in (PLAN["tuning"]["train_seed"], PLAN["tuning"]["validate_seed"])


def test_commands_name_the_point_and_its_overrides(tmp_path):
    point = next(p for p in verdict.points(PLAN) if p.transport == "backhaul-10ms" and p.min_ap_distance_m == 4)
    argv = verdict.command(PLAN, point, tmp_path, tuned="docs/verdict/tuned-{profile}.yaml")
    line = shlex.join(argv)
    assert f"--out {tmp_path / point.id}" in line and "--seed 6200" in line
    assert "signalling.backhaul.latency_us=10000" in line and "deployment.min_ap_distance_m=4.0" in line
    assert f"tuned-{point.profile}.yaml" in line and "--episodes 2000" in line
    assert (
        "--plugin netsim/protocols/variants/cadic_variants.py --plugin netsim/protocols/variants/verdict_arms.py"
        in line
    )
    assert "sisa,sisa_pc_rt," in line  # SISA+PC under its own section, beside SISA


def test_the_commands_plugins_register_every_arm(isolated):
    from netsim.protocols import PROTOCOLS
    from netsim.scenario import plugins

    plugins.load([verdict.ROOT / p for p in verdict.PLUGINS])
    arms = PLAN["arms"]
    assert all(arm["protocol"] in PROTOCOLS for arm in arms.values())
    pc = PROTOCOLS.get(arms["sisa_pc"]["protocol"])
    assert pc.section != PROTOCOLS.get(arms["sisa"]["protocol"]).section and pc.stream_name == "sisa_pc"


def _synthetic(rng, p_sisa: float, p_arm: float, episodes: int = 400, n: int = 5) -> dict[str, np.ndarray]:
    rows = {"protocol": [], "episode": [], "subnet": [], "failed": [], "cost": []}
    for proto, p in (("sisa", p_sisa), ("cadic_rt", p_arm), ("ideal", 0.0)):
        for e in range(episodes):
            for s in range(n):
                failed = bool(rng.random() < p)
                rows["protocol"].append(proto)
                rows["episode"].append(e)
                rows["subnet"].append(s)
                rows["failed"].append(failed)
                rows["cost"].append(1e6 if failed else 10.0 + rng.random())
    return {k: np.asarray(v) for k, v in rows.items()}


def test_arm_rows_give_the_paired_difference_in_points():
    point = next(p for p in verdict.points(PLAN) if p.headline)
    plants = _synthetic(np.random.default_rng(0), p_sisa=0.10, p_arm=0.01)
    rows = {r["arm"]: r for r in verdict.arm_rows(PLAN, point, plants, n_resamples=500)}
    assert set(rows) == {"ideal", "sisa", "cadic_true"}  # arms absent from the run are left out
    r = rows["cadic_true"]
    mean = lambda proto: plants["failed"][plants["protocol"] == proto].mean()
    assert r["d_failed_pts"] == pytest.approx(100 * (mean("cadic_rt") - mean("sisa")))
    assert r["d_failed_lo"] <= r["d_failed_pts"] <= r["d_failed_hi"] < 0
    assert r["verdict"] == "cadic_true lower"
    assert "d_p99" not in r  # SISA fails 10%: the 99% cost is not compared
    assert "verdict_adjusted" not in r  # χ true is not a deployable arm


def test_adjusted_interval_is_wider_and_secondary_only_below_one_percent():
    plan = dict(PLAN, arms=dict(PLAN["arms"], cadic_true=dict(PLAN["arms"]["cadic_true"], deployable=True)))
    point = next(p for p in verdict.points(plan) if p.headline)
    plants = _synthetic(np.random.default_rng(1), p_sisa=0.004, p_arm=0.002, episodes=600)
    r = next(r for r in verdict.arm_rows(plan, point, plants, n_resamples=500) if r["arm"] == "cadic_true")
    assert r["d_failed_adj_lo"] <= r["d_failed_lo"] and r["d_failed_hi"] <= r["d_failed_adj_hi"]
    assert r["d_p99_lo"] <= r["d_p99"] <= r["d_p99_hi"]
    win = verdict.winner_row(plan, point, plants, n_resamples=500)
    assert win["fewest_failed"] in ("cadic_true", "sisa")
    rows = verdict.arm_rows(plan, point, plants, n_resamples=500)
    table = verdict.headline_markdown(plan, rows, [win]).splitlines()
    level = 100 * (1 - 0.05 / verdict.headline_family(plan))
    assert f"{level:.2f} %" in table[0]
    head = table[: table.index("")]  # the headline family's rows; the fewest-failing arms follow
    (line,) = [t for t in head if t.startswith(f"| {point.id} | ")]  # only the deployable arm
    assert f"[{r['d_failed_adj_lo']:+.3f}, {r['d_failed_adj_hi']:+.3f}] | {r['verdict_adjusted']} |" in line
    assert f"| {100 * np.mean(plants['failed'][plants['protocol'] == 'sisa']):.3f} |" in line
    assert any(t.startswith(f"| {point.id} | {win['fewest_failed']} |") for t in table)


TINY = """\
name: tiny
seed: 6200
episodes: 3
frames: 30
batch: 3
protocols: [sisa, cadic]
deployment: {n_subnets: 3}
"""


def test_contrasts_pair_episodes_across_point_runs(tmp_path):
    """Two points of one profile, N and separation: the ideal one and a 1 ms backhaul; the same
    scenario in both (latency 0), so every within-arm contrast is exactly zero."""
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    plan = dict(
        PLAN,
        arms={"sisa": {"protocol": "sisa", "deployable": False}, "cadic": {"protocol": "cadic", "deployable": True}},
    )
    ideal, backhaul = (
        next(p for p in verdict.points(plan) if p.headline and p.profile == "paper" and p.transport == t)
        for t in ("ideal", "backhaul-1ms")
    )
    for point, extra in ((ideal, []), (backhaul, ["--set", "signalling.transport=backhaul"])):
        assert (
            main(["run", str(scenario), "--out", str(tmp_path / "runs" / point.id), "--quiet", "--no-figures", *extra])
            == 0
        )
    written = verdict.build(plan, tmp_path / "runs", tmp_path / "out", n_resamples=200)
    assert written == {"arms": 4, "winners": 2, "contrasts": 2}
    assert f"| {ideal.id} | cadic |" in (tmp_path / "out" / "headline.md").read_text()
    assert (tmp_path / "out" / "differences.png").read_bytes()[:4] == b"\x89PNG"
    arms = {r["arm"]: r for r in _csv(tmp_path / "out" / "arms.csv") if r["point"] == ideal.id}
    cadic = {k: float(v) for k, v in arms["cadic"].items() if k.startswith("d_failed_")}
    cell = f"{cadic['d_failed_pts']:+.3f} [{cadic['d_failed_lo']:+.3f}, {cadic['d_failed_hi']:+.3f}]"
    points_md = (tmp_path / "out" / "points.md").read_text().splitlines()
    assert points_md[0] == "| point | sisa failed % | cadic − sisa |"
    assert any(line.startswith(f"| {ideal.id} | ") and cell in line for line in points_md)
    contrasts_md = (tmp_path / "out" / "contrasts.md").read_text().splitlines()
    assert contrasts_md[0] == "| point − its ideal point | sisa | cadic |"
    assert contrasts_md[2:] == [f"| {backhaul.id} | +0.000 [+0.000, +0.000] | +0.000 [+0.000, +0.000] |"]
    rows = (tmp_path / "out" / "contrasts.csv").read_text().splitlines()
    head = rows[0].split(",")
    for line in rows[1:]:
        cells = dict(zip(head, line.split(",")))
        assert cells["episodes"] == "3"
        assert float(cells["d_failed_pts"]) == 0.0 == float(cells["d_failed_lo"]) == float(cells["d_failed_hi"])
